#include "io/safe_files.hpp"

#include <fcntl.h>
#include <signal.h>
#include <sys/file.h>
#include <sys/stat.h>
#include <unistd.h>

#include <cerrno>
#include <cstring>
#include <filesystem>
#include <system_error>

#include "io/atomic_file.hpp"

namespace depaint::io {

namespace fs = std::filesystem;

namespace {

[[noreturn]] void fail(const std::string& what, const std::string& path, int err) {
  throw FileError(what + " " + path + ": " + std::strerror(err));
}

const char* kind_of(mode_t mode) {
  if (S_ISDIR(mode)) return "a directory";
  if (S_ISFIFO(mode)) return "a FIFO";
  if (S_ISCHR(mode)) return "a character device";
  if (S_ISBLK(mode)) return "a block device";
  if (S_ISSOCK(mode)) return "a socket";
  if (S_ISLNK(mode)) return "a symbolic link";
  return "not a regular file";
}

std::string digits_after_tmp(const std::string& name, std::string* rest) {
  const auto at = name.rfind(".tmp.");
  if (at == std::string::npos) return "";
  std::size_t end = at + 5;
  while (end < name.size() && name[end] >= '0' && name[end] <= '9') ++end;
  if (end == at + 5) return "";
  if (end < name.size() &&
      (name[end] != '.' || end + 1 == name.size() || name.find_first_of("./", end + 1) != std::string::npos))
    return "";
  if (rest) *rest = name.substr(0, at);
  return name.substr(at + 5, end - at - 5);
}

}  // namespace

std::string read_regular_file(const std::string& path, std::size_t max_bytes) {
  // O_NONBLOCK: opening a FIFO with no writer would otherwise wait for ever.
  const int fd = ::open(path.c_str(), O_RDONLY | O_CLOEXEC | O_NONBLOCK);
  if (fd < 0) fail("cannot open", path, errno);
  struct stat st {};
  if (::fstat(fd, &st) != 0) {
    const int err = errno;
    ::close(fd);
    fail("cannot stat", path, err);
  }
  if (!S_ISREG(st.st_mode)) {
    ::close(fd);
    throw FileError("cannot read " + path + ": is " + kind_of(st.st_mode) + ", not a regular file");
  }
  if (static_cast<unsigned long long>(st.st_size) > max_bytes) {
    ::close(fd);
    throw FileError("cannot read " + path + ": it has " + std::to_string(st.st_size) + " bytes, more than the " +
                    std::to_string(max_bytes) + " an input file may have");
  }
  std::string out;
  out.reserve(static_cast<std::size_t>(st.st_size));
  char buffer[1 << 16];
  while (true) {
    const ssize_t n = ::read(fd, buffer, sizeof buffer);
    if (n < 0) {
      if (errno == EINTR) continue;
      const int err = errno;
      ::close(fd);
      fail("cannot read", path, err);
    }
    if (n == 0) break;
    out.append(buffer, static_cast<std::size_t>(n));
    if (out.size() > max_bytes) {  // a file that grows while we read
      ::close(fd);
      throw FileError("cannot read " + path + ": it grew past the " + std::to_string(max_bytes) +
                      " bytes an input file may have");
    }
  }
  ::close(fd);
  return out;
}

int open_lock_file(const std::string& path) {
  const int fd = ::open(path.c_str(), O_RDWR | O_CREAT | O_CLOEXEC | O_NOFOLLOW | O_NONBLOCK, 0644);
  if (fd < 0) {
    if (errno == ELOOP)
      throw FileError("refusing the lock file " + path +
                      ": it is a symbolic link (remove it; depaint never follows one)");
    fail("cannot create the lock file", path, errno);
  }
  struct stat st {};
  if (::fstat(fd, &st) != 0 || !S_ISREG(st.st_mode)) {
    const mode_t mode = st.st_mode;
    ::close(fd);
    throw FileError("refusing the lock file " + path + ": it is " + kind_of(mode) + " (remove it)");
  }
  return fd;
}

int create_tmp_file(const std::string& path) {
  for (int attempt = 0; attempt < 2; ++attempt) {
    const int fd = ::open(path.c_str(), O_WRONLY | O_CREAT | O_EXCL | O_CLOEXEC | O_NOFOLLOW, 0644);
    if (fd >= 0) return fd;
    // Our pid in the name: a leftover is a dead process's (pids are reused); unlink never follows a link.
    if (errno != EEXIST || attempt > 0 || ::unlink(path.c_str()) != 0) break;
  }
  fail("cannot create", path, errno);
}

std::optional<std::string> folder_lock_holder(const std::string& dir) {
  const std::string path = (fs::path(dir) / ".depaint.lock").string();
  const int fd = ::open(path.c_str(), O_RDONLY | O_CLOEXEC | O_NOFOLLOW | O_NONBLOCK);
  if (fd < 0) return std::nullopt;
  std::optional<std::string> holder;
  if (::flock(fd, LOCK_EX | LOCK_NB) != 0 && errno == EWOULDBLOCK) {
    char text[32] = {0};
    const ssize_t got = ::pread(fd, text, sizeof text - 1, 0);
    holder = got > 0 ? std::string(text, std::strcspn(text, "\n")) : std::string("?");
  }
  ::close(fd);  // releases the lock if we took it
  return holder;
}

bool is_tmp_file_name(const std::string& name) { return !digits_after_tmp(name, nullptr).empty(); }

void remove_dead_writers_tmp_files(const std::string& path) {
  const fs::path target(path);
  const fs::path dir = target.has_parent_path() ? target.parent_path() : fs::path(".");
  const std::string base = target.filename().string();
  std::error_code ec;
  for (const auto& entry : fs::directory_iterator(dir, ec)) {
    const std::string name = entry.path().filename().string();
    std::string stem;
    const std::string pid = digits_after_tmp(name, &stem);
    if (pid.empty() || stem != base || pid.size() > 9) continue;
    const pid_t p = static_cast<pid_t>(std::stol(pid));
    if (p == ::getpid() || (::kill(p, 0) != 0 && errno == ESRCH)) {
      std::error_code rm;
      fs::remove(entry.path(), rm);
    }
  }
}

}  // namespace depaint::io
