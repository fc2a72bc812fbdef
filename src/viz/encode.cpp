// Encoding finished frames: the APNG container, GIF (giflib), MP4 (an ffmpeg
// child process), and the names of `depaint render`'s output files. Drawing
// the frames is render.cpp's job.
#include "viz/encode.hpp"
#include "viz/render_limits.hpp"

#include <algorithm>
#include <cctype>
#include <cerrno>
#include <csignal>
#include <cstring>
#include <filesystem>
#include <stdexcept>
#include <unordered_map>

#include <fcntl.h>
#include <gif_lib.h>
#include <spawn.h>
#include <sys/wait.h>
#include <unistd.h>

#include <zlib.h>

#include "viz/rollout.hpp"

extern char** environ;

namespace depaint::viz {

namespace {

void put_u32(std::string& s, std::uint32_t v) {
  for (int k = 3; k >= 0; --k) s.push_back(static_cast<char>((v >> (8 * k)) & 0xff));
}
void put_u16(std::string& s, std::uint16_t v) {
  s.push_back(static_cast<char>(v >> 8));
  s.push_back(static_cast<char>(v & 0xff));
}
std::uint32_t get_u32(std::string_view s, std::size_t at) {
  std::uint32_t v = 0;
  for (int k = 0; k < 4; ++k) v = (v << 8) | static_cast<unsigned char>(s[at + k]);
  return v;
}

void put_chunk(std::string& out, const char* type, std::string_view data) {
  put_u32(out, static_cast<std::uint32_t>(data.size()));
  std::string body(type, 4);
  body.append(data);
  out += body;
  put_u32(out, crc32(body));  // over type and data, not the length
}

constexpr std::string_view kPngSignature{"\x89PNG\r\n\x1a\n", 8};

}  // namespace

std::uint32_t crc32(std::string_view bytes) {
  uLong c = ::crc32(0L, Z_NULL, 0);
  // zlib takes at most uInt bytes at a time.
  for (std::size_t at = 0; at < bytes.size();) {
    const auto n = static_cast<uInt>(std::min<std::size_t>(bytes.size() - at, 1u << 30));
    c = ::crc32(c, reinterpret_cast<const Bytef*>(bytes.data() + at), n);
    at += n;
  }
  return static_cast<std::uint32_t>(c);
}

std::string assemble_apng(const std::vector<std::string>& pngs, const std::vector<int>& delays_ms) {
  if (pngs.empty() || pngs.size() != delays_ms.size())
    throw std::invalid_argument("assemble_apng: need one delay per frame and at least one frame");
  std::string ihdr;
  std::vector<std::string> image_data;  // per frame: its IDAT payloads joined (one zlib stream)
  for (const std::string& png : pngs) {
    if (png.compare(0, kPngSignature.size(), kPngSignature) != 0)
      throw std::invalid_argument("assemble_apng: a frame is not a PNG");
    std::string frame_ihdr, data;
    for (std::size_t at = kPngSignature.size(); at + 12 <= png.size();) {
      const std::uint32_t len = get_u32(png, at);
      if (at + 12 + len > png.size()) throw std::invalid_argument("assemble_apng: truncated PNG chunk");
      const std::string type = png.substr(at + 4, 4);
      if (type == "IHDR") frame_ihdr = png.substr(at + 8, len);
      if (type == "IDAT") data += png.substr(at + 8, len);
      at += 12 + len;
    }
    if (ihdr.empty()) ihdr = frame_ihdr;
    if (frame_ihdr != ihdr) throw std::invalid_argument("assemble_apng: frames differ in size or pixel format");
    image_data.push_back(std::move(data));
  }
  const std::uint32_t width = get_u32(ihdr, 0), height = get_u32(ihdr, 4);

  std::string out(kPngSignature);
  put_chunk(out, "IHDR", ihdr);
  std::string actl;
  put_u32(actl, static_cast<std::uint32_t>(pngs.size()));  // num_frames
  put_u32(actl, 0);                                        // num_plays: loop forever
  put_chunk(out, "acTL", actl);
  std::uint32_t sequence = 0;  // shared by fcTL and fdAT, in file order
  for (std::size_t f = 0; f < pngs.size(); ++f) {
    std::string fctl;
    put_u32(fctl, sequence++);
    put_u32(fctl, width);
    put_u32(fctl, height);
    put_u32(fctl, 0);  // x offset
    put_u32(fctl, 0);  // y offset
    put_u16(fctl, static_cast<std::uint16_t>(std::clamp(delays_ms[f], 0, 65535)));
    put_u16(fctl, 1000);  // delay in milliseconds
    fctl.push_back(0);    // dispose_op: none (every frame is full-size and opaque)
    fctl.push_back(0);    // blend_op: source
    put_chunk(out, "fcTL", fctl);
    if (f == 0) {
      put_chunk(out, "IDAT", image_data[f]);  // frame 0 doubles as the still image
    } else {
      std::string fdat;
      put_u32(fdat, sequence++);
      fdat += image_data[f];
      put_chunk(out, "fdAT", fdat);
    }
  }
  put_chunk(out, "IEND", "");
  return out;
}

std::string encode_gif(const Animation& a) {
  if (a.rgb.empty() || a.rgb.size() != a.delays_ms.size()) throw std::invalid_argument("encode_gif: no frames");
  const std::size_t pixels = static_cast<std::size_t>(a.width) * a.height;
  // Palette: the 256 commonest colours of all frames; every other colour maps to its nearest.
  std::unordered_map<std::uint32_t, std::size_t> count;
  for (const auto& f : a.rgb) {
    if (f.size() != pixels * 3) throw std::invalid_argument("encode_gif: frames differ in size");
    for (std::size_t k = 0; k < pixels; ++k) ++count[(f[3 * k] << 16) | (f[3 * k + 1] << 8) | f[3 * k + 2]];
  }
  std::vector<std::pair<std::size_t, std::uint32_t>> by_count;
  for (const auto& [c, n] : count) by_count.emplace_back(n, c);
  std::sort(by_count.begin(), by_count.end(),
            [](const auto& x, const auto& y) { return x.first != y.first ? x.first > y.first : x.second < y.second; });
  by_count.resize(std::min<std::size_t>(256, by_count.size()));
  std::vector<GifColorType> colours(256, GifColorType{0, 0, 0});
  for (std::size_t k = 0; k < by_count.size(); ++k)
    colours[k] = {static_cast<GifByteType>(by_count[k].second >> 16), static_cast<GifByteType>(by_count[k].second >> 8),
                  static_cast<GifByteType>(by_count[k].second)};
  std::unordered_map<std::uint32_t, GifByteType> index;
  for (const auto& [c, n] : count) {
    int best = 0;
    long best_d = -1;
    for (std::size_t k = 0; k < by_count.size(); ++k) {
      const long dr = static_cast<long>(c >> 16 & 0xff) - colours[k].Red,
                 dg = static_cast<long>(c >> 8 & 0xff) - colours[k].Green,
                 db = static_cast<long>(c & 0xff) - colours[k].Blue;
      const long d = 3 * dr * dr + 4 * dg * dg + 2 * db * db;
      if (best_d < 0 || d < best_d) {
        best_d = d;
        best = static_cast<int>(k);
      }
    }
    index[c] = static_cast<GifByteType>(best);
  }

  std::string out;
  int err = 0;
  GifFileType* gif = EGifOpen(
      &out,
      [](GifFileType* g, const GifByteType* data, int n) {
        static_cast<std::string*>(g->UserData)->append(reinterpret_cast<const char*>(data), n);
        return n;
      },
      &err);
  if (gif == nullptr) throw std::runtime_error(std::string("render: GIF encoder: ") + GifErrorString(err));
  EGifSetGifVersion(gif, true);
  ColorMapObject* map = GifMakeMapObject(256, colours.data());
  auto fail = [&](const char* what) {
    const std::string msg = std::string("render: GIF encoder: ") + what + ": " + GifErrorString(gif->Error);
    GifFreeMapObject(map);
    EGifCloseFile(gif, &err);
    throw std::runtime_error(msg);
  };
  if (map == nullptr || EGifPutScreenDesc(gif, a.width, a.height, 8, 0, map) == GIF_ERROR) fail("screen");
  // NETSCAPE2.0 application block: loop forever.
  const GifByteType loop[3] = {1, 0, 0};
  if (EGifPutExtensionLeader(gif, APPLICATION_EXT_FUNC_CODE) == GIF_ERROR ||
      EGifPutExtensionBlock(gif, 11, "NETSCAPE2.0") == GIF_ERROR || EGifPutExtensionBlock(gif, 3, loop) == GIF_ERROR ||
      EGifPutExtensionTrailer(gif) == GIF_ERROR)
    fail("loop block");
  std::vector<GifByteType> line(static_cast<std::size_t>(a.width));
  for (std::size_t f = 0; f < a.rgb.size(); ++f) {
    GraphicsControlBlock gcb{};
    gcb.DisposalMode = DISPOSE_DO_NOT;
    gcb.UserInputFlag = false;
    gcb.DelayTime = std::clamp((a.delays_ms[f] + 5) / 10, 1, 65535);  // centiseconds
    gcb.TransparentColor = NO_TRANSPARENT_COLOR;
    GifByteType ext[4];
    EGifGCBToExtension(&gcb, ext);
    if (EGifPutExtension(gif, GRAPHICS_EXT_FUNC_CODE, 4, ext) == GIF_ERROR) fail("frame delay");
    if (EGifPutImageDesc(gif, 0, 0, a.width, a.height, false, nullptr) == GIF_ERROR) fail("frame");
    const auto& px = a.rgb[f];
    for (int y = 0; y < a.height; ++y) {
      for (int x = 0; x < a.width; ++x) {
        const std::size_t k = (static_cast<std::size_t>(y) * a.width + x) * 3;
        line[static_cast<std::size_t>(x)] = index.at((px[k] << 16) | (px[k + 1] << 8) | px[k + 2]);
      }
      if (EGifPutLine(gif, line.data(), a.width) == GIF_ERROR) fail("pixels");
    }
  }
  GifFreeMapObject(map);
  if (EGifCloseFile(gif, &err) == GIF_ERROR)
    throw std::runtime_error(std::string("render: GIF encoder: ") + GifErrorString(err));
  return out;
}

void write_mp4(const Animation& a, const std::string& path) {
  if (a.rgb.empty()) throw std::invalid_argument("write_mp4: no frames");
  const Mp4Target target = mp4_target(path);  // a tmp beside path, renamed when complete
  int fds[2];
  if (::pipe(fds) != 0) throw std::runtime_error(std::string("render: pipe: ") + std::strerror(errno));
  posix_spawn_file_actions_t fa;
  posix_spawn_file_actions_init(&fa);
  posix_spawn_file_actions_adddup2(&fa, fds[0], 0);
  posix_spawn_file_actions_addclose(&fa, fds[1]);
  posix_spawn_file_actions_addopen(&fa, 1, "/dev/null", O_WRONLY, 0);
  posix_spawn_file_actions_addopen(&fa, 2, "/dev/null", O_WRONLY, 0);
  // A constant frame rate from the frame delay; each episode's pause is repeated frames.
  const int delay = std::max(1, a.delays_ms.front());
  const std::string fps = std::to_string(1000.0 / delay);
  std::vector<std::string> args = {"ffmpeg",
                                   "-y",
                                   "-loglevel",
                                   "error",
                                   "-f",
                                   "rawvideo",
                                   "-pix_fmt",
                                   "rgb24",
                                   "-s",
                                   std::to_string(a.width) + "x" + std::to_string(a.height),
                                   "-r",
                                   fps,
                                   "-i",
                                   "-",
                                   "-vf",
                                   "pad=ceil(iw/2)*2:ceil(ih/2)*2",
                                   "-pix_fmt",
                                   "yuv420p",
                                   "-movflags",
                                   "+faststart",
                                   "-f",
                                   "mp4",
                                   target.ffmpeg_arg};
  std::vector<char*> argv;
  for (auto& s : args) argv.push_back(s.data());
  argv.push_back(nullptr);
  pid_t pid = 0;
  const int rc = posix_spawnp(&pid, "ffmpeg", &fa, nullptr, argv.data(), environ);
  posix_spawn_file_actions_destroy(&fa);
  ::close(fds[0]);
  if (rc != 0) {
    ::close(fds[1]);
    if (rc == ENOENT)
      throw std::runtime_error(
          "render: MP4 needs ffmpeg, which is not on PATH (apt-get install ffmpeg), or use .gif / .apng / .png");
    throw std::runtime_error(std::string("render: cannot start ffmpeg: ") + std::strerror(rc));
  }
  const auto old = std::signal(SIGPIPE, SIG_IGN);
  bool written = true;
  for (std::size_t f = 0; f < a.rgb.size() && written; ++f) {
    const int repeat = std::max(1, (a.delays_ms[f] + delay / 2) / delay);
    for (int k = 0; k < repeat && written; ++k)
      for (std::size_t at = 0; at < a.rgb[f].size();) {
        const ssize_t n = ::write(fds[1], a.rgb[f].data() + at, a.rgb[f].size() - at);
        if (n < 0 && errno == EINTR) continue;
        if (n <= 0) {
          written = false;
          break;
        }
        at += static_cast<std::size_t>(n);
      }
  }
  ::close(fds[1]);
  std::signal(SIGPIPE, old);
  int status = 0;
  while (::waitpid(pid, &status, 0) < 0)
    if (errno != EINTR) break;
  if (WIFEXITED(status) && WEXITSTATUS(status) == 127) {
    abandon_mp4(target);
    throw std::runtime_error(
        "render: MP4 needs ffmpeg, which is not on PATH (apt-get install ffmpeg), or use .gif / .apng / .png");
  }
  if (!written || !WIFEXITED(status) || WEXITSTATUS(status) != 0) {
    abandon_mp4(target);
    throw std::runtime_error("render: ffmpeg failed writing " + path);
  }
  commit_mp4(target, path);
}

RenderOutputs render_outputs(const std::string& out) {
  const std::filesystem::path p(out);
  std::string ext = p.extension().string();
  std::transform(ext.begin(), ext.end(), ext.begin(), [](unsigned char c) { return std::tolower(c); });
  const std::string stem = out.substr(0, out.size() - ext.size());
  if (ext == ".png") return {out, stem + "_anim.png", "apng"};  // T.PNG too
  if (ext == ".apng" || ext == ".gif" || ext == ".mp4") return {stem + "_summary.png", out, ext.substr(1)};
  throw RolloutError("render --out " + out + ": unknown picture format \"" +
                     (ext.empty() ? std::string("(no extension)") : ext) +
                     "\": choose .png (summary + _anim.png), .apng, .gif or .mp4 (needs ffmpeg)");
}

std::string animation_path(const std::string& summary_path) {
  std::string stem = summary_path;
  if (stem.size() >= 4 && stem.compare(stem.size() - 4, 4, ".png") == 0) stem.resize(stem.size() - 4);
  return stem + "_anim.png";
}

}  // namespace depaint::viz
