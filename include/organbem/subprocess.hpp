#pragma once
/// @file Running an external program (gnuplot for PNG plots) without a shell: an argument vector, a working folder,
/// and files for its output. No user text is ever parsed by /bin/sh, so no path can inject a command.
#include <filesystem>
#include <string>
#include <vector>

namespace organbem {

/// Outcome of run_program.
struct ProgramResult {
  bool started = false;  ///< False if the program could not be spawned (not installed, not executable).
  int exit_status = -1;  ///< Exit status when it exited normally, else -1 (killed by a signal or not started).
  std::string error;     ///< Why it did not start or did not exit with 0 (empty on success).
  bool ok() const { return started && exit_status == 0; }  ///< Started and exited with status 0.
};

/// Spawns argv[0] (searched in PATH when it has no '/') with the arguments argv[1..] verbatim (posix_spawnp, no
/// shell), in the folder `cwd` (empty = the current one), stdin from /dev/null, stdout to `stdout_file` and stderr to
/// `stderr_file` (each created or truncated; empty = /dev/null), and waits for it. Never throws: an empty argv, a
/// missing program, an unopenable output file or a folder that cannot be entered are reported in `error`.
ProgramResult run_program(const std::vector<std::string>& argv, const std::filesystem::path& cwd = {},
                          const std::filesystem::path& stdout_file = {},
                          const std::filesystem::path& stderr_file = {});

/// Renders a gnuplot script that lies in `folder` under the file name `script_name` (gnuplot runs with `folder` as
/// its working directory, so the script names its data and output files relatively and never contains a user's path);
/// its stderr goes to `script_name` + ".log" there (removed on success). Returns an empty string on success, else what went wrong, e.g.
/// "gnuplot failed (exit status 1): <its error line>" or "gnuplot could not be started: ...". Never throws.
std::string run_gnuplot(const std::filesystem::path& folder, const std::string& script_name);

/// True if `name` is a plain file name safe to write into a gnuplot string: 1-128 characters of [A-Za-z0-9._-],
/// not starting with '.'.
bool plain_file_name(const std::string& name);

}  // namespace organbem
