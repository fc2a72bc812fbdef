// Pictures of a recorded rollout, drawn with Cairo: one PNG frame per step
// (assembled into an animated PNG) and a summary PNG of the whole episode.
#pragma once

#include <array>
#include <cstdint>
#include <string>
#include <string_view>
#include <vector>

#include "viz/rollout.hpp"

namespace depaint::viz {

using Rgb = std::array<std::uint8_t, 3>;

// Colours (tests read them back from the pixels).
inline constexpr Rgb kCollisionColour{0, 0, 0};      // ring around bodies that overlap another
inline constexpr Rgb kPeakViolationColour{230, 0, 230};  // ring around bodies outside the box

// Fill colour of body `body`: by index, or by type in predator-prey (reds for
// predators, greens for prey, shaded by index within the type).
Rgb body_colour(const RolloutHeader& header, int body);

// World -> pixel mapping of one episode's pictures: a square centred on the
// origin, just large enough for the box and everything the episode visits; y up.
struct View {
  double half_extent = 1;  // world units from the centre to an image edge
  int size = 0;            // pixels per side
  std::array<double, 2> to_pixel(const Vec2& p) const;
  double to_pixels(double length) const { return length / (2 * half_extent) * size; }
};
View episode_view(const Rollout& rollout, int episode, int size);

// Frame `frame` of an episode (0: the initial state, t: after step t), as PNG bytes.
std::string render_frame_png(const Rollout& rollout, int episode, int frame, int size);
// The same frame as raw pixels: size x size x 3 bytes, row-major RGB, top row first.
std::vector<std::uint8_t> render_frame_rgb(const Rollout& rollout, int episode, int frame, int size);
// Every trail of an episode on one picture, as PNG bytes.
std::string render_summary_png(const Rollout& rollout, int episode, int size);
// All frames of an episode as one animated PNG (APNG), `delay_ms` per frame
// (the last frame holds one second longer).
std::string render_animation_apng(const Rollout& rollout, int episode, int size, int delay_ms);

// APNG container from same-sized PNGs: frame 0 is also the default image, so a
// viewer without APNG support shows the first frame.
std::string assemble_apng(const std::vector<std::string>& pngs, const std::vector<int>& delays_ms);
std::uint32_t crc32(std::string_view bytes);  // PNG's CRC-32 (ISO-HDLC)

// The two files `depaint render` writes for --out FILE: FILE (summary) and, with
// FILE's ".png" dropped, FILE_anim.png (animation). Returns the animation path.
std::string animation_path(const std::string& summary_path);

}  // namespace depaint::viz
