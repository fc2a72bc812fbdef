#include "io/atomic_file.hpp"

#include <fcntl.h>
#include <sys/stat.h>
#include <unistd.h>

#include <cerrno>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <stdexcept>
#include <system_error>

#include "io/safe_files.hpp"

namespace depaint::io {

namespace {

[[noreturn]] void fail(const std::string& what, const std::string& path, int err) {
  throw FileError(what + " " + path + ": " + std::strerror(err));
}

// Write all bytes, retrying short writes and EINTR (write(2) may do either).
bool write_all(int fd, const char* data, std::size_t size) {
  while (size > 0) {
    ssize_t n = ::write(fd, data, size);
    if (n < 0) {
      if (errno == EINTR) continue;
      return false;
    }
    data += n;
    size -= static_cast<std::size_t>(n);
  }
  return true;
}

}  // namespace

void write_file_atomic(const std::string& path, std::string_view contents) {
  // The pid in the name keeps two processes writing the same file from sharing a tmp.
  const std::string tmp = path + ".tmp." + std::to_string(::getpid());
  remove_dead_writers_tmp_files(path);  // a killed earlier writer's tmp
  int fd = create_tmp_file(tmp);        // O_EXCL, never through a symbolic link
  auto abandon = [&](const char* what) {
    const int err = errno;
    ::close(fd);
    ::unlink(tmp.c_str());
    fail(what, path, err);
  };
  if (!write_all(fd, contents.data(), contents.size())) abandon("cannot write");
  // fsync before rename: otherwise a crash can leave the new name pointing at empty data.
  if (::fsync(fd) != 0) abandon("cannot fsync");
  if (::close(fd) != 0) {
    const int err = errno;
    ::unlink(tmp.c_str());
    fail("cannot close", path, err);
  }
  if (std::rename(tmp.c_str(), path.c_str()) != 0) {
    const int err = errno;
    ::unlink(tmp.c_str());
    fail("cannot rename " + tmp + " to", path, err);
  }
}

std::string read_file(const std::string& path) {
  // Regular files only, bounded: /dev/zero or a FIFO would never end.
  return read_regular_file(path);
}

void ensure_writable_dir(const std::string& dir) {
  namespace fs = std::filesystem;
  if (dir.empty()) throw FileError("output directory: empty path");
  std::error_code ec;
  fs::create_directories(dir, ec);
  if (ec) throw FileError("cannot create directory " + dir + ": " + ec.message());
  if (!fs::is_directory(dir, ec)) throw FileError("not a directory: " + dir);
  // access(W_OK) can be wrong (root, read-only mounts, ACLs); creating a file is the real test.
  const std::string probe = (fs::path(dir) / (".write-probe." + std::to_string(::getpid()))).string();
  int fd = ::open(probe.c_str(), O_WRONLY | O_CREAT | O_EXCL | O_CLOEXEC, 0644);
  if (fd < 0) fail("directory is not writable:", dir, errno);
  ::close(fd);
  ::unlink(probe.c_str());
}

}  // namespace depaint::io
