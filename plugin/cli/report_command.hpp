#pragma once
/// @file `organbem report`: entry point implemented in report.cpp (report_stub.cpp is the placeholder).
#include <string>
#include <vector>

namespace organbem::cli {

/// Runs `organbem report` with the arguments after the word `report`; returns the process exit code.
int report_command(const std::vector<std::string>& args);

}  // namespace organbem::cli
