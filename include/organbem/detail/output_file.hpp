#pragma once
/// @file Opening and finishing an output file of the io writers (internal): one place for their error messages.
#include <filesystem>
#include <fstream>

namespace organbem {

/// Creates the parent folders (as far as possible) and opens `path` for binary writing, truncated. Throws Error
/// "PATH: cannot open for writing" if it cannot be opened.
std::ofstream open_output(const std::filesystem::path& path);

/// Flushes `out`; throws Error "PATH: write failed" if anything written to it failed.
void finish_output(std::ofstream& out, const std::filesystem::path& path);

}  // namespace organbem
