#pragma once
/// @file `organbem report`: entry point implemented in report.cpp (its contact-rate section in report_contact.cpp).
#include <string>
#include <vector>

namespace organbem::cli {

/// Runs `organbem report` with the arguments after the word `report`; returns the process exit code.
int report_command(const std::vector<std::string>& args);

}  // namespace organbem::cli
