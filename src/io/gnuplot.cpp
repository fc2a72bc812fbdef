#include "io/gnuplot.hpp"

#include <fcntl.h>
#include <sys/prctl.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <cctype>
#include <cerrno>
#include <csignal>
#include <cstring>
#include <filesystem>
#include <stdexcept>

#include "io/atomic_file.hpp"

namespace depaint::io {

std::string one_line(const std::string& text) {
  std::string out = text;
  for (char& c : out)
    if (static_cast<unsigned char>(c) < 0x20 || c == 0x7f) c = ' ';
  return out;
}

std::string gp_quote(const std::string& text) {
  std::string out = "'";
  for (char c : one_line(text)) out += c == '\'' ? std::string("''") : std::string(1, c);
  return out + "'";
}

std::string plot_extension(const std::string& path) {
  std::string ext = std::filesystem::path(path).extension().string();
  std::transform(ext.begin(), ext.end(), ext.begin(), [](unsigned char c) { return std::tolower(c); });
  if (ext == ".png" || ext == ".pdf" || ext == ".svg") return ext;
  throw std::invalid_argument(path + ": unknown picture format \"" +
                              (ext.empty() ? std::string("(no extension)") : ext) + "\": choose .png, .pdf or .svg");
}

std::string gnuplot_terminal(const std::string& path, int width, int height, const std::string& font) {
  const std::string ext = plot_extension(path);
  const std::string size = std::to_string(width) + "," + std::to_string(height);
  // noenhanced: labels such as predator_return must not turn into subscripts.
  const std::string tail = " noenhanced font " + gp_quote(font) + "\n";
  if (ext == ".png") return "set terminal pngcairo size " + size + tail;
  if (ext == ".pdf")
    return "set terminal pdfcairo size " + std::to_string(width / 100.0) + "in," + std::to_string(height / 100.0) +
           "in" + tail;
  return "set terminal svg size " + size + tail;
}

void run_gnuplot(const std::string& script_path, const std::string& err_path) {
  // fork + exec rather than posix_spawn: the child asks the kernel to kill it
  // when its parent dies (PR_SET_PDEATHSIG), so a killed run leaves no gnuplot
  // writing its tmp picture on. Only async-signal-safe calls in the child.
  const int err_fd = ::open(err_path.c_str(), O_WRONLY | O_CREAT | O_TRUNC | O_CLOEXEC, 0644);
  if (err_fd < 0) throw std::runtime_error("cannot create " + err_path + ": " + std::strerror(errno));
  std::string prog = "gnuplot", arg = script_path;
  char* argv[] = {prog.data(), arg.data(), nullptr};
  const pid_t parent = ::getpid();
  const pid_t pid = ::fork();
  if (pid < 0) {
    const int err = errno;
    ::close(err_fd);
    throw std::runtime_error(std::string("cannot start gnuplot: ") + std::strerror(err));
  }
  if (pid == 0) {
    ::prctl(PR_SET_PDEATHSIG, SIGKILL);
    if (::getppid() != parent) ::_exit(1);  // the parent died before prctl
    const int in = ::open("/dev/null", O_RDONLY), out = ::open("/dev/null", O_WRONLY);
    if (in < 0 || out < 0 || ::dup2(in, 0) < 0 || ::dup2(out, 1) < 0 || ::dup2(err_fd, 2) < 0) ::_exit(126);
    ::execvp("gnuplot", argv);
    ::_exit(127);  // not found (or not runnable)
  }
  ::close(err_fd);
  int status = 0;
  while (::waitpid(pid, &status, 0) < 0)
    if (errno != EINTR) throw std::runtime_error("waiting for gnuplot failed");
  if (!WIFEXITED(status) || WEXITSTATUS(status) != 0) {
    std::string err;
    try {
      err = read_file(err_path);
    } catch (const std::exception&) {
    }
    // posix_spawnp may report a missing program only through the child's exit code 127.
    if (WIFEXITED(status) && WEXITSTATUS(status) == 127 && err.empty())
      throw std::runtime_error("gnuplot not found: apt-get install gnuplot-nox");
    throw std::runtime_error("gnuplot failed" + (err.empty() ? std::string() : ":\n" + err));
  }
}

}  // namespace depaint::io
