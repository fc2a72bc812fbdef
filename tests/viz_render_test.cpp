// Pictures of a rollout: the PNGs have the asked size, bodies are drawn where
// their positions say in their colours, collisions and peak violations are
// ringed, and the animated PNG is a well-formed APNG whose first frame any PNG
// reader decodes.
#include <gtest/gtest.h>

#include <chrono>

#include <unistd.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <memory>
#include <string>

#include <cairo.h>

#include "viz/render.hpp"
#include "viz/rollout.hpp"

namespace {

using namespace depaint;
namespace fs = std::filesystem;

// Two agents (or a predator and a prey), one step from `start` to `end`.
viz::Rollout tiny(const std::vector<viz::Vec2>& start, const std::vector<viz::Vec2>& end, bool predator_prey = false) {
  viz::Rollout r;
  auto& h = r.header;
  h.task = predator_prey ? "predator_prey" : "cooperative_navigation";
  h.num_agents = static_cast<int>(start.size());
  for (std::size_t i = 0; i < start.size(); ++i)
    h.bodies.push_back({predator_prey ? (i == 0 ? "predator" : "prey") : "agent", 0.15, true});
  if (!predator_prey) {
    h.landmark_sizes.assign(start.size(), 0.05);
    for (std::size_t i = 0; i < start.size(); ++i) h.landmark_owner.push_back(static_cast<int>(i));
    h.goal_radius = 0.15;
  }
  h.box = 1.0;
  h.peak_thresholds.assign(start.size(), 0.0);
  h.horizon = 1;
  h.episodes = 1;
  viz::RolloutEpisode ep;
  ep.initial.pos = start;
  ep.initial.vel.assign(start.size(), {0, 0});
  viz::RolloutStep s;
  s.state.pos = end;
  s.state.vel.assign(end.size(), {0, 0});
  for (std::size_t i = 0; i < start.size(); ++i) {
    if (!predator_prey) {
      // Landmarks far up, away from the agents and under the caption's reach only at the top edge.
      ep.initial.landmarks.push_back({-0.6 + 1.2 * static_cast<double>(i), 0.3});
    }
    s.action.push_back(4);
    s.prob.push_back({0.2, 0.2, 0.2, 0.2, 0.2});
    s.reward.push_back(-1.0);
    s.utility.push_back(0.5);
    s.peak_margin.push_back(1.0 - std::max(std::abs(end[i][0]), std::abs(end[i][1])));
    s.agent_done.push_back(0);
  }
  s.state.landmarks = ep.initial.landmarks;
  s.truncated = true;
  ep.steps.push_back(s);
  r.episodes.push_back(ep);
  return r;
}

struct Image {
  std::unique_ptr<cairo_surface_t, decltype(&cairo_surface_destroy)> surface{nullptr, &cairo_surface_destroy};
  int width() const { return cairo_image_surface_get_width(surface.get()); }
  int height() const { return cairo_image_surface_get_height(surface.get()); }
  viz::Rgb at(double x, double y) const {
    const unsigned char* data = cairo_image_surface_get_data(surface.get());
    const int stride = cairo_image_surface_get_stride(surface.get());
    const auto px =
        *reinterpret_cast<const std::uint32_t*>(data + static_cast<int>(y) * stride + static_cast<int>(x) * 4);
    return {static_cast<std::uint8_t>(px >> 16), static_cast<std::uint8_t>(px >> 8), static_cast<std::uint8_t>(px)};
  }
};

// Decode through a file with cairo's own PNG reader, as any viewer would.
Image decode(const std::string& png) {
  const fs::path path = fs::temp_directory_path() / ("depaint_viz_" + std::to_string(getpid()) + ".png");
  std::ofstream(path, std::ios::binary) << png;
  Image img;
  img.surface.reset(cairo_image_surface_create_from_png(path.c_str()));
  fs::remove(path);
  EXPECT_EQ(cairo_surface_status(img.surface.get()), CAIRO_STATUS_SUCCESS);
  cairo_surface_flush(img.surface.get());
  return img;
}

void expect_colour(const Image& img, const std::array<double, 2>& p, const viz::Rgb& want, const std::string& what) {
  ASSERT_GE(p[0], 0);
  ASSERT_GE(p[1], 0);
  ASSERT_LT(p[0], img.width());
  ASSERT_LT(p[1], img.height());
  const viz::Rgb got = img.at(p[0], p[1]);
  for (int k = 0; k < 3; ++k)
    EXPECT_NEAR(got[k], want[k], 2) << what << " at (" << p[0] << ", " << p[1] << "): got " << int(got[0]) << ","
                                    << int(got[1]) << "," << int(got[2]) << " want " << int(want[0]) << ","
                                    << int(want[1]) << "," << int(want[2]);
}

TEST(VizRender, FrameAndSummaryHaveTheSizeAndTheAgentsWhereTheirPositionsSay) {
  const viz::Rollout r = tiny({{-0.5, -0.2}, {0.5, -0.4}}, {{-0.4, -0.5}, {0.6, -0.6}});
  for (int size : {96, 200}) {
    const viz::View arena = viz::episode_view(r, 0, size);
    // The mapping itself: origin at the centre, x to the right, y up, the box inside.
    EXPECT_EQ(arena.to_pixel({0, 0}), (std::array<double, 2>{size / 2.0, size / 2.0}));
    EXPECT_EQ(arena.to_pixel({arena.half_extent, arena.half_extent}), (std::array<double, 2>{double(size), 0.0}));
    EXPECT_GE(arena.half_extent, r.header.box);
    // Frames: the caption strip sits above the arena, not on it.
    const viz::View v = viz::frame_view(r, {0}, size);
    EXPECT_GT(v.top, 0);
    EXPECT_EQ(v.half_extent, arena.half_extent);
    EXPECT_EQ(v.to_pixel({0, arena.half_extent})[1], v.top);
    for (int frame : {0, 1}) {
      const Image img = decode(viz::render_frame_png(r, 0, frame, size));
      ASSERT_EQ(img.width(), size);
      ASSERT_EQ(img.height(), size + v.top);
      const auto& s = frame == 0 ? r.episodes[0].initial : r.episodes[0].steps[0].state;
      for (int i = 0; i < 2; ++i)
        expect_colour(img, v.to_pixel(s.pos[i]), viz::body_colour(r.header, i),
                      "frame " + std::to_string(frame) + " agent " + std::to_string(i));
    }
    const Image summary = decode(viz::render_summary_png(r, 0, size));
    const viz::View sv = viz::summary_view(r, 0, size);
    ASSERT_EQ(summary.width(), size);
    ASSERT_EQ(summary.height(), size + sv.top);
    // The box's top-left corner is inside the image below the caption: nothing covers the arena.
    for (int i = 0; i < 2; ++i)
      expect_colour(summary, sv.to_pixel(r.episodes[0].steps[0].state.pos[i]), viz::body_colour(r.header, i),
                    "summary agent " + std::to_string(i));
  }
  // The raw pixels (Python's render()) are the arena alone, size x size.
  EXPECT_EQ(viz::render_frame_rgb(r, 0, 1, 96).size(), 96u * 96u * 3u);
  // Distinct agents get distinct colours.
  EXPECT_NE(viz::body_colour(r.header, 0), viz::body_colour(r.header, 1));
}

// The renderer colours a landmark by its owner (the task's view), not by its index.
TEST(VizRender, LandmarksTakeTheirOwnersColourAndNobodysAreGrey) {
  viz::Rollout r = tiny({{-0.5, -0.2}, {0.5, -0.4}}, {{-0.4, -0.5}, {0.6, -0.6}});
  r.header.landmark_owner = {1, -1};  // landmark 0 is agent 1's goal, landmark 1 nobody's
  const int size = 200;
  const viz::View v = viz::frame_view(r, {0}, size);
  const Image img = decode(viz::render_frame_png(r, 0, 0, size));
  const auto fill = [](viz::Rgb c) {  // a landmark's disc: its colour mixed 45% with white
    for (auto& x : c) x = static_cast<std::uint8_t>(std::lround(x + (255 - x) * 0.45));
    return c;
  };
  expect_colour(img, v.to_pixel(r.episodes[0].initial.landmarks[0]), fill(viz::body_colour(r.header, 1)),
                "agent 1's landmark");
  expect_colour(img, v.to_pixel(r.episodes[0].initial.landmarks[1]), fill({150, 150, 150}), "nobody's landmark");
}

// A hazard landmark (multi_goal) is a translucent red region of its true radius, not a goal disc.
TEST(VizRender, HazardsAreDrawnAsRegions) {
  viz::Rollout r = tiny({{-0.5, -0.2}, {0.5, -0.4}}, {{-0.4, -0.5}, {0.6, -0.6}});
  r.header.landmark_owner = {0, -1};
  r.header.landmark_sizes = {0.05, 0.3};
  r.header.landmark_hazard = {0, 1};
  const int size = 200;
  const viz::View v = viz::frame_view(r, {0}, size);
  const Image img = decode(viz::render_frame_png(r, 0, 0, size));
  const auto over_white = [](double alpha) {  // kHazard (214, 39, 40) at `alpha` over white
    viz::Rgb c{214, 39, 40};
    for (auto& x : c) x = static_cast<std::uint8_t>(std::lround(255 * (1 - alpha) + x * alpha));
    return c;
  };
  const auto centre = r.episodes[0].initial.landmarks[1];
  expect_colour(img, v.to_pixel(centre), over_white(0.28), "hazard centre");
  // 0.2 from the centre: still inside the 0.3 radius (a goal disc would be 0.05).
  expect_colour(img, v.to_pixel({centre[0] - 0.2, centre[1]}), over_white(0.28), "inside the hazard");
  expect_colour(img, v.to_pixel({centre[0] - 0.4, centre[1]}), {255, 255, 255}, "outside the hazard");
}

TEST(VizRender, CollisionsAndPeakViolationsAreRinged) {
  const int size = 256;
  // Apart and inside the box: no rings.
  const viz::Rollout calm = tiny({{-0.5, -0.3}, {0.5, -0.3}}, {{-0.5, -0.3}, {0.5, -0.3}});
  // Overlapping (0.2 apart < 0.15 + 0.15), and the second one outside the box.
  const viz::Rollout bad = tiny({{-0.5, -0.3}, {0.5, -0.3}}, {{-0.1, -0.5}, {0.1, -0.5}});
  const viz::Rollout out = tiny({{-0.5, -0.3}, {0.5, -0.3}}, {{-0.5, -0.3}, {1.2, -0.3}});
  const auto ring_point = [&](const viz::Rollout& r, int i, double extra) {
    const viz::View v = viz::frame_view(r, {0}, size);
    const double w = std::max(2.0, size / 128.0);
    const double radius = v.to_pixels(0.15) + extra * w + (extra > 1 ? 2 : 1);
    const auto c = v.to_pixel(r.episodes[0].steps[0].state.pos[i]);
    return std::array<double, 2>{c[0], c[1] + radius};  // straight below the centre
  };
  // Collision ring: stroke centred at radius + 1 + w/2.
  expect_colour(decode(viz::render_frame_png(bad, 0, 1, size)), ring_point(bad, 0, 0.5), viz::kCollisionColour,
                "collision ring");
  const Image calm_img = decode(viz::render_frame_png(calm, 0, 1, size));
  EXPECT_NE(calm_img.at(ring_point(calm, 0, 0.5)[0], ring_point(calm, 0, 0.5)[1]), viz::kCollisionColour);
  // Peak ring: stroke centred at radius + 2 + 1.5 w.
  expect_colour(decode(viz::render_frame_png(out, 0, 1, size)), ring_point(out, 1, 1.5), viz::kPeakViolationColour,
                "peak-violation ring");
  EXPECT_NE(calm_img.at(ring_point(calm, 1, 1.5)[0], ring_point(calm, 1, 1.5)[1]), viz::kPeakViolationColour);
  // The view grows to show the body outside the box.
  EXPECT_GT(viz::episode_view(out, 0, size).half_extent, 1.2 + 0.15);
}

TEST(VizRender, PredatorPreyBodiesAreColouredByType) {
  const viz::Rollout r = tiny({{-0.5, -0.3}, {0.5, -0.3}}, {{-0.5, -0.4}, {0.5, -0.4}}, true);
  const viz::Rgb predator = viz::body_colour(r.header, 0), prey = viz::body_colour(r.header, 1);
  EXPECT_GT(predator[0], predator[1]);  // reddish
  EXPECT_GT(prey[1], prey[0]);          // greenish
  const viz::View v = viz::frame_view(r, {0}, 128);
  const Image img = decode(viz::render_frame_png(r, 0, 1, 128));
  expect_colour(img, v.to_pixel(r.episodes[0].steps[0].state.pos[0]), predator, "predator");
  expect_colour(img, v.to_pixel(r.episodes[0].steps[0].state.pos[1]), prey, "prey");
}

std::uint32_t be32(const std::string& s, std::size_t at) {
  return (std::uint32_t(static_cast<unsigned char>(s[at])) << 24) |
         (std::uint32_t(static_cast<unsigned char>(s[at + 1])) << 16) |
         (std::uint32_t(static_cast<unsigned char>(s[at + 2])) << 8) |
         std::uint32_t(static_cast<unsigned char>(s[at + 3]));
}

TEST(VizRender, AnimationIsAWellFormedApngWithOneFramePerState) {
  viz::Rollout r = tiny({{-0.5, -0.2}, {0.5, -0.4}}, {{-0.4, -0.5}, {0.6, -0.6}});
  r.episodes[0].steps.push_back(r.episodes[0].steps[0]);  // 2 steps: 3 frames
  r.episodes[0].steps[0].truncated = false;
  r.header.horizon = 2;
  const std::string apng = viz::render_animation_apng(r, 0, 64, 80);
  const int height = viz::frame_view(r, {0}, 64).height();
  ASSERT_EQ(apng.substr(0, 8), std::string("\x89PNG\r\n\x1a\n", 8));
  std::vector<std::string> types;
  std::vector<std::uint32_t> sequence;
  std::uint32_t frames = 0;
  for (std::size_t at = 8; at < apng.size();) {
    const std::uint32_t len = be32(apng, at);
    ASSERT_LE(at + 12 + len, apng.size());
    const std::string type = apng.substr(at + 4, 4);
    EXPECT_EQ(be32(apng, at + 8 + len), viz::crc32(std::string_view(apng).substr(at + 4, 4 + len))) << type;
    types.push_back(type);
    if (type == "acTL") frames = be32(apng, at + 8);
    if (type == "fcTL" || type == "fdAT") sequence.push_back(be32(apng, at + 8));
    if (type == "fcTL") {
      EXPECT_EQ(be32(apng, at + 12), 64u);  // width
      EXPECT_EQ(be32(apng, at + 16), static_cast<std::uint32_t>(height));
    }
    at += 12 + len;
  }
  EXPECT_EQ(frames, 3u);
  EXPECT_EQ(types.front(), "IHDR");
  EXPECT_EQ(types[1], "acTL");
  EXPECT_EQ(types.back(), "IEND");
  EXPECT_EQ(std::count(types.begin(), types.end(), "fcTL"), 3);
  EXPECT_EQ(std::count(types.begin(), types.end(), "fdAT"), 2);
  for (std::size_t k = 0; k < sequence.size(); ++k) EXPECT_EQ(sequence[k], k);
  // A reader without APNG support still sees frame 0 at the full size.
  const Image first = decode(apng);
  EXPECT_EQ(first.width(), 64);
  EXPECT_EQ(first.height(), height);
}

TEST(VizRender, SeveralEpisodesPlayOneAfterAnotherAtOneScale) {
  viz::Rollout r = tiny({{-0.5, -0.2}, {0.5, -0.4}}, {{-0.4, -0.5}, {0.6, -0.6}});
  viz::RolloutEpisode far = r.episodes[0];
  far.steps[0].state.pos[0] = {2.5, 2.5};  // leaves the box: a wider view
  r.episodes.push_back(far);
  const viz::Animation both = viz::render_animation(r, {0, 1}, 64, 50);
  EXPECT_EQ(both.png.size(), 4u);  // 2 states per episode
  EXPECT_EQ(both.delays_ms, (std::vector<int>{50, 1050, 50, 1050}));
  EXPECT_EQ(viz::frame_view(r, {0, 1}, 64).half_extent, viz::episode_view(r, 1, 64).half_extent);
  EXPECT_GT(viz::episode_view(r, 1, 64).half_extent, viz::episode_view(r, 0, 64).half_extent);
  // --view box: the same scale for both, whatever they visit.
  EXPECT_EQ(viz::episode_view(r, 1, 64, viz::ViewMode::box).half_extent, viz::kBoxViewScale * r.header.box);
  EXPECT_EQ(viz::episode_view(r, 0, 64, viz::ViewMode::box).half_extent, viz::kBoxViewScale * r.header.box);
  EXPECT_THROW(viz::render_animation(r, {0, 2}, 64, 50), viz::RolloutError);
}

TEST(VizRender, GifIsAnAnimatedGifWithTheFramesColours) {
  viz::Rollout r = tiny({{-0.5, -0.2}, {0.5, -0.4}}, {{-0.4, -0.5}, {0.6, -0.6}});
  const viz::Animation a = viz::render_animation(r, {0}, 96, 100);
  const std::string gif = viz::encode_gif(a);
  ASSERT_EQ(gif.substr(0, 6), "GIF89a");
  EXPECT_EQ(static_cast<unsigned char>(gif[6]) | static_cast<unsigned char>(gif[7]) << 8, 96);
  EXPECT_EQ(static_cast<unsigned char>(gif[8]) | static_cast<unsigned char>(gif[9]) << 8, a.height);
  EXPECT_NE(gif.find("NETSCAPE2.0"), std::string::npos);  // loops
  EXPECT_EQ(gif.back(), ';');                             // trailer
  std::size_t frames = 0;
  for (std::size_t at = gif.find("\x21\xf9\x04"); at != std::string::npos; at = gif.find("\x21\xf9\x04", at + 1))
    ++frames;
  EXPECT_EQ(frames, a.rgb.size());
}

// A huge goal radius or landmark size used to make Cairo work per
// pixel of circumference (1e6 took 41 s); drawing is bounded by the image now.
TEST(VizRender, HugeWorldSizesDrawInBoundedTime) {
  for (double huge : {1e6, 1e12, 1e300}) {
    viz::Rollout r = tiny({{-0.5, -0.2}, {0.5, -0.4}}, {{-0.4, -0.5}, {0.6, -0.6}});
    r.header.goal_radius = huge;
    r.header.landmark_sizes.assign(r.header.landmark_sizes.size(), huge);
    const auto start = std::chrono::steady_clock::now();
    const Image img = decode(viz::render_summary_png(r, 0, 256));
    viz::render_animation(r, {0}, 256, 100, viz::ViewMode::box);
    const double seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
    EXPECT_LT(seconds, 5.0) << huge;
    EXPECT_EQ(img.width(), 256);
  }
  // A far landmark whose huge disc reaches into the image: still bounded, still drawn.
  viz::Rollout r = tiny({{-0.5, -0.2}, {0.5, -0.4}}, {{-0.4, -0.5}, {0.6, -0.6}});
  r.header.landmark_sizes.assign(r.header.landmark_sizes.size(), 1e7);
  r.episodes[0].initial.landmarks[0] = {1e7 + 0.5, 0};
  r.episodes[0].steps[0].state.landmarks[0] = {1e7 + 0.5, 0};
  const auto start = std::chrono::steady_clock::now();
  viz::render_frame_png(r, 0, 1, 256, viz::ViewMode::box);
  EXPECT_LT(std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count(), 5.0);
}

TEST(VizRender, Crc32AndOutputNamesAndBadArguments) {
  EXPECT_EQ(viz::crc32("123456789"), 0xcbf43926u);  // the CRC-32 check value
  EXPECT_EQ(viz::animation_path("out/team.png"), "out/team_anim.png");
  EXPECT_EQ(viz::animation_path("team"), "team_anim.png");
  EXPECT_EQ(viz::render_outputs("out/t.png").animation, "out/t_anim.png");
  EXPECT_EQ(viz::render_outputs("out/t.png").summary, "out/t.png");
  EXPECT_EQ(viz::render_outputs("out/t.gif").animation, "out/t.gif");
  EXPECT_EQ(viz::render_outputs("out/t.gif").summary, "out/t_summary.png");
  EXPECT_EQ(viz::render_outputs("out/t.gif").format, "gif");
  EXPECT_EQ(viz::render_outputs("t.MP4").format, "mp4");
  EXPECT_EQ(viz::render_outputs("T.PNG").animation, "T_anim.png");
  EXPECT_EQ(viz::render_outputs("t.apng").format, "apng");
  try {
    viz::render_outputs("t.jpg");
    ADD_FAILURE() << "t.jpg accepted";
  } catch (const viz::RolloutError& e) {
    EXPECT_NE(std::string(e.what()).find("\".jpg\""), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find(".gif"), std::string::npos) << e.what();
  }
  const viz::Rollout r = tiny({{-0.5, -0.2}, {0.5, -0.4}}, {{-0.4, -0.5}, {0.6, -0.6}});
  EXPECT_THROW(viz::render_summary_png(r, 1, 64), viz::RolloutError);
  EXPECT_THROW(viz::render_summary_png(r, 0, 4), viz::RolloutError);
}

}  // namespace
