// Finished frames into files: an animation's frames as APNG, GIF or MP4, and
// the names `depaint render --out FILE` writes. Knows nothing of rollouts or
// drawing (render.hpp makes the frames).
#pragma once

#include <cstdint>
#include <string>
#include <string_view>
#include <vector>

namespace depaint::viz {

// The frames of one or more episodes played one after another, at one scale:
// each frame as PNG and as RGB, `delay_ms` each, each episode's last frame one
// second longer.
struct Animation {
  int width = 0, height = 0;
  std::vector<std::string> png;                // per frame: PNG bytes
  std::vector<std::vector<std::uint8_t>> rgb;  // per frame: width x height x 3, row-major, top row first
  std::vector<int> delays_ms;                  // per frame
};

// APNG container from same-sized PNGs: frame 0 is also the default image, so a
// viewer without APNG support shows the first frame.
std::string assemble_apng(const std::vector<std::string>& pngs, const std::vector<int>& delays_ms);
std::uint32_t crc32(std::string_view bytes);  // PNG's CRC-32 (ISO-HDLC)
// An animation as an animated GIF (giflib): a palette of the 256 commonest
// colours, the others mapped to the nearest; loops forever.
std::string encode_gif(const Animation& animation);
// An animation as MP4 (H.264) at `path` by piping frames to ffmpeg; throws
// "MP4 needs ffmpeg ..." when ffmpeg is not on PATH.
void write_mp4(const Animation& animation, const std::string& path);

// What `depaint render --out FILE` writes, by FILE's extension:
//   .png               FILE = summary PNG, STEM_anim.png = animated PNG
//   .apng, .gif, .mp4  FILE = the animation in that format, STEM_summary.png = summary
// Anything else throws (a RolloutError) naming the extension and these choices.
struct RenderOutputs {
  std::string summary, animation;
  std::string format;  // "apng", "gif" or "mp4"
};
RenderOutputs render_outputs(const std::string& out_path);
// The .png case: FILE with ".png" dropped, plus "_anim.png".
std::string animation_path(const std::string& summary_path);

}  // namespace depaint::viz
