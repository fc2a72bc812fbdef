#include "viz/render_limits.hpp"

#include <unistd.h>

#include <cerrno>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <filesystem>

#include "io/atomic_file.hpp"
#include "io/footprint.hpp"
#include "io/safe_files.hpp"

namespace depaint::viz {

namespace fs = std::filesystem;

void check_animation_memory(const Rollout& r, const std::vector<int>& episodes, int size) {
  double frames = 0;
  for (int e : episodes)
    if (e >= 0 && e < static_cast<int>(r.episodes.size())) frames += double(r.episodes[e].steps.size()) + 1;
  // The caption strip adds at most about a third of the arena; RGB (3 bytes a
  // pixel) plus the PNG of each frame (at most about as big), plus the canvas.
  const double pixels = double(size) * (size * 4.0 / 3.0);
  const double need = frames * pixels * 3 * 2;
  const double limit = io::memory_limit_bytes();
  if (need <= limit) return;
  char text[256];
  std::snprintf(text, sizeof text,
                "render: %.0f frames at --size %d need about %.1f GB of memory, more than the %.1f GB "
                "this machine has; lower --size or draw fewer --episodes",
                frames, size, need / 1073741824.0, limit / 1073741824.0);  // GB as io/footprint counts them
  throw RolloutError(text);
}

Mp4Target mp4_target(const std::string& path) {
  Mp4Target t;
  t.tmp = path + ".tmp." + std::to_string(::getpid()) + ".mp4";
  std::error_code ec;
  const fs::path abs = fs::absolute(t.tmp, ec);
  t.ffmpeg_arg = "file:" + (ec ? t.tmp : abs.string());
  io::remove_dead_writers_tmp_files(path);  // a killed render's tmp
  ::unlink(t.tmp.c_str());                  // ours from a reused pid; never follows a link
  return t;
}

void commit_mp4(const Mp4Target& t, const std::string& path) {
  if (std::rename(t.tmp.c_str(), path.c_str()) != 0) {
    const int err = errno;
    ::unlink(t.tmp.c_str());
    throw io::FileError("cannot rename " + t.tmp + " to " + path + ": " + std::strerror(err));
  }
}

void abandon_mp4(const Mp4Target& t) { ::unlink(t.tmp.c_str()); }

}  // namespace depaint::viz
