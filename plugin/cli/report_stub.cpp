/// @file Placeholder for `organbem report` until report.cpp lands (weak: a real definition replaces it).
#include <iostream>

#include "report_command.hpp"

namespace organbem::cli {

__attribute__((weak)) int report_command(const std::vector<std::string>& /*args*/) {
  std::cerr << "organbem report: not built\n";
  return 2;
}

}  // namespace organbem::cli
