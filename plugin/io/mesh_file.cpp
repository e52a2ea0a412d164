// Safe file access for mesh loading: only regular files are read (a FIFO would block, a device never end), at most
// their size is read, assimp gets the checked bytes through its IO system, and the counts that drive assimp's
// allocations (binary STL triangle count, glTF accessor counts) are checked against the file size first.
#include <algorithm>
#include <cctype>
#include <cerrno>
#include <cstring>
#include <filesystem>
#include <memory>
#include <string>
#include <string_view>
#include <system_error>

#include <fcntl.h>
#include <sys/stat.h>
#include <unistd.h>

#include <assimp/IOStream.hpp>
#include <assimp/IOSystem.hpp>

#include "mesh_readers.hpp"
#include "organbem/error.hpp"

namespace organbem::mesh_detail {
namespace {

namespace fs = std::filesystem;

std::string what_it_is(mode_t mode) {
  if (S_ISDIR(mode)) return "is a directory, not a mesh file";
  if (S_ISFIFO(mode)) return "is a named pipe (FIFO), not a mesh file";
  if (S_ISCHR(mode)) return "is a character device, not a mesh file";
  if (S_ISBLK(mode)) return "is a block device, not a mesh file";
  if (S_ISSOCK(mode)) return "is a socket, not a mesh file";
  return "is not a regular file";
}

enum class ReadStatus { kOk, kMissing, kNotRegular, kError };

/// Opens without blocking (O_NONBLOCK: a FIFO swapped in after stat() does not hang), checks with fstat that it is
/// a regular file, and reads at most its size.
ReadStatus read_regular(const char* path, std::string& out, mode_t& mode, int& err) {
  const int fd = ::open(path, O_RDONLY | O_NONBLOCK | O_CLOEXEC | O_NOCTTY);
  if (fd < 0) {
    err = errno;
    return err == ENOENT || err == ENOTDIR ? ReadStatus::kMissing : ReadStatus::kError;
  }
  struct stat st {};
  if (::fstat(fd, &st) != 0) {
    err = errno;
    ::close(fd);
    return ReadStatus::kError;
  }
  mode = st.st_mode;
  if (!S_ISREG(st.st_mode)) {
    ::close(fd);
    return ReadStatus::kNotRegular;
  }
  out.assign(static_cast<std::size_t>(st.st_size), '\0');
  std::size_t got = 0;
  while (got < out.size()) {
    const ssize_t r = ::read(fd, out.data() + got, out.size() - got);
    if (r < 0 && errno == EINTR) continue;
    if (r < 0) {
      err = errno;
      ::close(fd);
      return ReadStatus::kError;
    }
    if (r == 0) break;  // the file shrank
    got += static_cast<std::size_t>(r);
  }
  out.resize(got);
  ::close(fd);
  return ReadStatus::kOk;
}

/// An assimp stream over bytes held in memory (the checked main file, or a regular file read whole).
class BufferStream final : public Assimp::IOStream {
 public:
  explicit BufferStream(const std::string& data) : data_(&data) {}
  explicit BufferStream(std::string&& owned) : owned_(std::move(owned)), data_(&owned_) {}
  size_t Read(void* buffer, size_t size, size_t count) override {
    if (size == 0 || count == 0) return 0;
    const size_t n = std::min(count, (data_->size() - pos_) / size);
    if (n) std::memcpy(buffer, data_->data() + pos_, n * size);
    pos_ += n * size;
    return n;
  }
  size_t Write(const void*, size_t, size_t) override { return 0; }
  aiReturn Seek(size_t offset, aiOrigin origin) override {
    size_t target;
    if (origin == aiOrigin_SET)
      target = offset;
    else if (origin == aiOrigin_CUR)
      target = pos_ + offset;
    else
      target = data_->size() + offset;
    if (target > data_->size()) return aiReturn_FAILURE;
    pos_ = target;
    return aiReturn_SUCCESS;
  }
  size_t Tell() const override { return pos_; }
  size_t FileSize() const override { return data_->size(); }
  void Flush() override {}

 private:
  std::string owned_;
  const std::string* data_;
  size_t pos_ = 0;
};

class GuardedIoSystem final : public Assimp::IOSystem {
 public:
  GuardedIoSystem(std::string main_name, const std::string& main_data)
      : main_name_(std::move(main_name)), main_data_(main_data) {}
  using Assimp::IOSystem::Exists;
  bool Exists(const char* file) const override {
    if (main_name_ == file) return true;
    struct stat st {};
    return ::stat(file, &st) == 0 && S_ISREG(st.st_mode);
  }
  char getOsSeparator() const override { return '/'; }
  using Assimp::IOSystem::Open;
  Assimp::IOStream* Open(const char* file, const char* mode) override {
    if (std::strpbrk(mode, "wa+")) return nullptr;  // reading only
    if (main_name_ == file) return new BufferStream(main_data_);
    std::string data;
    mode_t m = 0;
    int err = 0;
    if (read_regular(file, data, m, err) != ReadStatus::kOk) return nullptr;
    return new BufferStream(std::move(data));
  }
  void Close(Assimp::IOStream* stream) override { delete stream; }

 private:
  std::string main_name_;
  const std::string& main_data_;
};

[[noreturn]] void fail(const std::string& name, const std::string& what) { throw Error(name + ": " + what); }

bool starts_with_solid(const std::string& data) {
  std::size_t p = 0;
  while (p < data.size() && std::isspace(static_cast<unsigned char>(data[p]))) ++p;
  return data.compare(p, 5, "solid") == 0;
}

/// Sum of the sizes of the regular files named by the glTF's non-data "uri"s, resolved next to the file.
std::uint64_t external_bytes(const fs::path& file, std::string_view json) {
  std::uint64_t total = 0;
  std::size_t p = 0;
  while ((p = json.find("\"uri\"", p)) != std::string_view::npos) {
    p += 5;
    while (p < json.size() && (json[p] == ' ' || json[p] == '\t' || json[p] == '\n' || json[p] == '\r' || json[p] == ':'))
      ++p;
    if (p >= json.size() || json[p] != '"') continue;
    const std::size_t q = json.find('"', p + 1);
    if (q == std::string_view::npos) break;
    std::string uri(json.substr(p + 1, q - p - 1));
    p = q + 1;
    if (uri.rfind("data:", 0) == 0) continue;
    std::string decoded;  // %XX escapes
    for (std::size_t i = 0; i < uri.size(); ++i) {
      if (uri[i] == '%' && i + 2 < uri.size() && std::isxdigit(static_cast<unsigned char>(uri[i + 1])) &&
          std::isxdigit(static_cast<unsigned char>(uri[i + 2]))) {
        decoded += static_cast<char>(std::stoi(uri.substr(i + 1, 2), nullptr, 16));
        i += 2;
      } else {
        decoded += uri[i];
      }
    }
    struct stat st {};
    const fs::path ref = file.parent_path() / decoded;
    if (::stat(ref.c_str(), &st) == 0 && S_ISREG(st.st_mode)) total += static_cast<std::uint64_t>(st.st_size);
  }
  return total;
}

}  // namespace

std::string read_mesh_file(const fs::path& file) {
  const std::string name = file.string();
  // stat() first, so that a FIFO or device is never opened; read_regular() checks again on the open descriptor.
  struct stat st {};
  if (::stat(file.c_str(), &st) != 0) {
    const int e = errno;
    if (e == ENOENT || e == ENOTDIR) fail(name, "file not found");
    fail(name, std::string("cannot access: ") + std::strerror(e));
  }
  if (!S_ISREG(st.st_mode)) fail(name, what_it_is(st.st_mode));
  std::string data;
  mode_t mode = 0;
  int err = 0;
  switch (read_regular(file.c_str(), data, mode, err)) {
    case ReadStatus::kOk: break;
    case ReadStatus::kMissing: fail(name, "file not found");
    case ReadStatus::kNotRegular: fail(name, what_it_is(mode));
    case ReadStatus::kError: fail(name, std::string("cannot read: ") + std::strerror(err));
  }
  if (data.empty()) fail(name, "the file is empty");
  return data;
}

std::uint64_t check_before_assimp(const fs::path& file, const std::string& ext, const std::string& data) {
  const std::string name = file.string();
  const std::uint64_t size = data.size();
  if (ext == ".stl") {
    // assimp reads an STL as binary only if its size is exactly 84 + 50 n; a file that is not ASCII (no "solid",
    // or NUL bytes) but has another size would be rejected with an unhelpful message or parsed as text.
    const bool text = starts_with_solid(data) && data.find('\0') == std::string::npos;
    if (!text && size >= 84) {
      std::uint32_t n = 0;
      std::memcpy(&n, data.data() + 80, 4);
      const std::uint64_t need = 84 + 50 * static_cast<std::uint64_t>(n);
      if (need != size)
        fail(name, "binary STL: the header says " + std::to_string(n) + " triangles, which need 84 + 50 * " +
                       std::to_string(n) + " = " + std::to_string(need) + " bytes, but the file has " +
                       std::to_string(size));
    }
    return size;
  }
  if (ext == ".gltf" || ext == ".glb") {
    // Only a real glTF goes to assimp: for anything else it sniffs the content and may pick another importer (a
    // .gltf holding "3ds" bytes went to the 3DS reader, which allocated without bound: fuzz regression 3ds_content_oom).
    if (ext == ".glb" && data.compare(0, 4, "glTF") != 0)
      fail(name, "glTF: not a binary glTF file (a .glb starts with the bytes \"glTF\")");
    if (data.compare(0, 4, "glTF") == 0) {
      // GLB header: total length, then the JSON chunk's length; assimp allocates what they claim (fuzz regression
      // json_chunk_length_2gb: 2.4 GB for a 660-byte file), so both must fit the file.
      if (size < 20) fail(name, "glTF: a binary glTF file needs a 20-byte header, the file has " + std::to_string(size));
      std::uint32_t total = 0, chunk = 0;
      std::memcpy(&total, data.data() + 8, 4);
      std::memcpy(&chunk, data.data() + 12, 4);
      if (total != size)
        fail(name, "glTF: the binary header says " + std::to_string(total) + " bytes, the file has " +
                       std::to_string(size));
      if (chunk > size - 20)
        fail(name, "glTF: the JSON chunk claims " + std::to_string(chunk) + " bytes, the file has " +
                       std::to_string(size - 20) + " after the header");
    }
    if (ext == ".gltf") {
      std::size_t first = data.compare(0, 3, "\xEF\xBB\xBF") == 0 ? 3 : 0;  // UTF-8 byte order mark
      while (first < data.size() && (data[first] == ' ' || data[first] == '\t' || data[first] == '\n' || data[first] == '\r'))
        ++first;
      if (first >= data.size() || data[first] != '{')
        fail(name, "glTF: not a glTF file (a .gltf file is JSON and starts with '{')");
    }
    std::string_view json(data);
    if (data.compare(0, 4, "glTF") == 0 && data.size() >= 20) {  // GLB: 12-byte header, then the JSON chunk
      std::uint32_t len = 0;
      std::memcpy(&len, data.data() + 12, 4);
      json = json.substr(20, std::min<std::uint64_t>(len, data.size() - 20));
    }
    const std::uint64_t budget = size + external_bytes(file, json);
    // An accessor's count drives assimp's allocation; one without a buffer view is all zeros of any length.
    // Every real accessor needs at least a byte per element, so no count can exceed the bytes available.
    std::size_t p = 0;
    while ((p = json.find("\"count\"", p)) != std::string_view::npos) {
      p += 7;
      while (p < json.size() && (json[p] == ' ' || json[p] == '\t' || json[p] == '\n' || json[p] == '\r' || json[p] == ':'))
        ++p;
      std::size_t q = p;
      while (q < json.size() && json[q] >= '0' && json[q] <= '9') ++q;
      std::uint64_t count = 0;
      const bool huge = q > p && !parse_u64(json.substr(p, q - p), count);
      if (huge || count > budget)
        fail(name, "glTF: an accessor count of " + std::string(json.substr(p, std::min<std::size_t>(q - p, 30))) +
                       " is more than the " + std::to_string(budget) + " bytes of the file and its buffers can hold");
      p = q;
    }
    // PreTransformVertices copies a mesh once per node that shows it: allow one file's worth per mesh reference.
    std::uint64_t refs = 0;
    for (std::size_t r = 0; (r = json.find("\"mesh\"", r)) != std::string_view::npos; r += 6) ++refs;
    return budget * std::max<std::uint64_t>(1, refs);
  }
  return size;
}

Assimp::IOSystem* new_guarded_io_system(const std::string& main_name, const std::string& main_data) {
  return new GuardedIoSystem(main_name, main_data);
}

}  // namespace organbem::mesh_detail
