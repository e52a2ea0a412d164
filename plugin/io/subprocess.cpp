// External programs without a shell (include/organbem/subprocess.hpp).
#include "organbem/subprocess.hpp"

#include <fcntl.h>
#include <spawn.h>
#include <sys/wait.h>
#include <unistd.h>

#include <cerrno>
#include <cstring>
#include <fstream>

extern char** environ;

namespace organbem {

namespace fs = std::filesystem;

namespace {

// Opens a file for the child's output (truncated) or /dev/null; -1 on failure.
int open_output(const fs::path& file) {
  const std::string p = file.empty() ? std::string("/dev/null") : file.string();
  return ::open(p.c_str(), O_WRONLY | O_CREAT | O_TRUNC | O_CLOEXEC, 0644);
}

}  // namespace

ProgramResult run_program(const std::vector<std::string>& argv, const fs::path& cwd, const fs::path& stdout_file,
                          const fs::path& stderr_file) {
  ProgramResult r;
  if (argv.empty() || argv[0].empty()) {
    r.error = "no program given";
    return r;
  }
  // Relative output files are opened here, relative to the caller's working folder (not the child's).
  const int in = ::open("/dev/null", O_RDONLY | O_CLOEXEC);
  const int out = open_output(stdout_file);
  const int err = open_output(stderr_file);
  auto close_all = [&] {
    for (int fd : {in, out, err})
      if (fd >= 0) ::close(fd);
  };
  if (in < 0 || out < 0 || err < 0) {
    r.error = std::string("cannot open an output file: ") + std::strerror(errno);
    close_all();
    return r;
  }
  posix_spawn_file_actions_t actions;
  posix_spawn_file_actions_init(&actions);
  posix_spawn_file_actions_adddup2(&actions, in, STDIN_FILENO);
  posix_spawn_file_actions_adddup2(&actions, out, STDOUT_FILENO);
  posix_spawn_file_actions_adddup2(&actions, err, STDERR_FILENO);
  if (!cwd.empty()) posix_spawn_file_actions_addchdir_np(&actions, cwd.c_str());  // glibc >= 2.29
  std::vector<char*> args;
  args.reserve(argv.size() + 1);
  for (const std::string& a : argv) args.push_back(const_cast<char*>(a.c_str()));
  args.push_back(nullptr);
  pid_t pid = -1;
  const int rc = posix_spawnp(&pid, args[0], &actions, nullptr, args.data(), environ);
  posix_spawn_file_actions_destroy(&actions);
  close_all();
  if (rc != 0) {
    r.error = argv[0] + " could not be started: " + std::strerror(rc);
    return r;
  }
  r.started = true;
  int status = 0;
  while (::waitpid(pid, &status, 0) < 0) {
    if (errno != EINTR) {
      r.error = std::string("waitpid failed: ") + std::strerror(errno);
      return r;
    }
  }
  if (WIFEXITED(status)) {
    r.exit_status = WEXITSTATUS(status);
    // posix_spawnp reports a failed chdir / exec in the child as exit status 127.
    if (r.exit_status != 0) r.error = argv[0] + " failed (exit status " + std::to_string(r.exit_status) + ")";
  } else if (WIFSIGNALED(status)) {
    r.error = argv[0] + " was killed by signal " + std::to_string(WTERMSIG(status));
  }
  return r;
}

bool plain_file_name(const std::string& name) {
  if (name.empty() || name.size() > 128 || name[0] == '.') return false;
  for (char c : name) {
    const bool ok = (c >= 'a' && c <= 'z') || (c >= 'A' && c <= 'Z') || (c >= '0' && c <= '9') || c == '.' ||
                    c == '_' || c == '-';
    if (!ok) return false;
  }
  return true;
}

std::string run_gnuplot(const fs::path& folder, const std::string& script_name) {
  if (!plain_file_name(script_name)) return "gnuplot script name '" + script_name + "' is not a plain file name";
  const fs::path log = folder / (script_name + ".log");
  const ProgramResult r = run_program({"gnuplot", script_name}, folder, {}, log);
  if (r.ok()) {
    std::error_code ec;
    fs::remove(log, ec);  // nothing to read on success
    return {};
  }
  std::string first;  // gnuplot echoes the bad line and a caret first; its message is the last non-empty line
  {
    std::ifstream in(log);
    for (std::string line; std::getline(in, line);)
      if (line.find_first_not_of(" \t\r^") != std::string::npos) first = line;
  }
  if (!r.started) return "gnuplot could not be started: " + r.error;
  if (r.exit_status < 0) return "gnuplot " + r.error.substr(r.error.find(' ') + 1);
  return "gnuplot failed (exit status " + std::to_string(r.exit_status) + ")" + (first.empty() ? "" : ": " + first);
}

}  // namespace organbem
