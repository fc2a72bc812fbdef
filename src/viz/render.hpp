// Pictures of a recorded rollout, drawn with Cairo: one PNG frame per step
// (assembled into an animated PNG) and a summary PNG of the whole episode.
// Encoding frames into files (APNG, GIF, MP4) is encode.hpp's job.
#pragma once

#include <array>
#include <cstdint>
#include <string>
#include <string_view>
#include <vector>

#include "viz/encode.hpp"
#include "viz/rollout.hpp"

namespace depaint::viz {

using Rgb = std::array<std::uint8_t, 3>;

// Colours (tests read them back from the pixels).
inline constexpr Rgb kCollisionColour{0, 0, 0};          // ring around bodies that overlap another
inline constexpr Rgb kPeakViolationColour{230, 0, 230};  // ring around bodies outside the box

// Fill colour of body `body`: by index, or by type in predator-prey (reds for
// predators, greens for prey, shaded by index within the type).
Rgb body_colour(const RolloutHeader& header, int body);

// How far a picture reaches: `episode` zooms to the box and everything the
// episode(s) visit; `box` is the task's box plus a margin of half its
// half-width (half_extent = kBoxViewScale * box) whatever happens,
// so pictures of different teams on one task share one scale (--view box).
enum class ViewMode { episode, box };

// World -> pixel mapping: a square arena of `size` pixels centred on the
// origin, y up, below a caption strip of `top` pixels (text and the legend).
inline constexpr double kBoxViewScale = 1.5;

struct View {
  double half_extent = 1;  // world units from the centre to an arena edge
  int size = 0;            // pixels per side of the arena (= the image width)
  int top = 0;             // caption strip above the arena
  int height() const { return size + top; }
  std::array<double, 2> to_pixel(const Vec2& p) const;
  double to_pixels(double length) const { return length / (2 * half_extent) * size; }
};
// The arena alone (top = 0), covering the given episodes.
View episode_view(const Rollout& rollout, int episode, int size, ViewMode mode = ViewMode::episode);
View episode_view(const Rollout& rollout, const std::vector<int>& episodes, int size, ViewMode mode);
// The views of the pictures: a frame (animations) and a summary, with their caption strips.
View frame_view(const Rollout& rollout, const std::vector<int>& episodes, int size, ViewMode mode = ViewMode::episode);
View summary_view(const Rollout& rollout, int episode, int size, ViewMode mode = ViewMode::episode);

// Frame `frame` of an episode (0: the initial state, t: after step t), as PNG bytes.
std::string render_frame_png(const Rollout& rollout, int episode, int frame, int size,
                             ViewMode mode = ViewMode::episode);
// The same frame's arena alone (no caption strip: what an environment's
// render() returns) as raw pixels: size x size x 3 bytes, row-major RGB, top row first.
std::vector<std::uint8_t> render_frame_rgb(const Rollout& rollout, int episode, int frame, int size,
                                           ViewMode mode = ViewMode::episode);
// Every trail of an episode on one picture, as PNG bytes.
std::string render_summary_png(const Rollout& rollout, int episode, int size, ViewMode mode = ViewMode::episode);

// The frames of one or more episodes played one after another, at one scale
// (the Animation of encode.hpp: GIF, MP4 and APNG are made from it there).
Animation render_animation(const Rollout& rollout, const std::vector<int>& episodes, int size, int delay_ms,
                           ViewMode mode = ViewMode::episode);
// One episode's animation as an animated PNG (APNG).
std::string render_animation_apng(const Rollout& rollout, int episode, int size, int delay_ms,
                                  ViewMode mode = ViewMode::episode);

}  // namespace depaint::viz
