/// @file Output files of the io writers: open (with parent folders) and finish, with one pair of error messages.
#include "organbem/detail/output_file.hpp"

#include <system_error>

#include "organbem/error.hpp"

namespace organbem {
namespace fs = std::filesystem;

std::ofstream open_output(const fs::path& path) {
  std::error_code ec;
  if (path.has_parent_path()) fs::create_directories(path.parent_path(), ec);
  std::ofstream out(path, std::ios::binary | std::ios::trunc);
  if (!out) throw Error(path.string() + ": cannot open for writing");
  return out;
}

void finish_output(std::ofstream& out, const fs::path& path) {
  out.flush();
  if (!out) throw Error(path.string() + ": write failed");
}

}  // namespace organbem
