#include "io/gnuplot.hpp"

#include <fcntl.h>
#include <spawn.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <cctype>
#include <cerrno>
#include <cstring>
#include <filesystem>
#include <stdexcept>

#include "io/atomic_file.hpp"

extern char** environ;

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
  throw std::invalid_argument(path + ": unknown picture format \"" + (ext.empty() ? std::string("(no extension)") : ext) +
                           "\": choose .png, .pdf or .svg");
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
  posix_spawn_file_actions_t fa;
  posix_spawn_file_actions_init(&fa);
  posix_spawn_file_actions_addopen(&fa, 0, "/dev/null", O_RDONLY, 0);
  posix_spawn_file_actions_addopen(&fa, 1, "/dev/null", O_WRONLY, 0);
  posix_spawn_file_actions_addopen(&fa, 2, err_path.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0644);
  std::string prog = "gnuplot", arg = script_path;
  char* argv[] = {prog.data(), arg.data(), nullptr};
  pid_t pid = 0;
  const int rc = posix_spawnp(&pid, "gnuplot", &fa, nullptr, argv, environ);
  posix_spawn_file_actions_destroy(&fa);
  if (rc == ENOENT) throw std::runtime_error("gnuplot not found: apt-get install gnuplot-nox");
  if (rc != 0) throw std::runtime_error(std::string("cannot start gnuplot: ") + std::strerror(rc));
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
