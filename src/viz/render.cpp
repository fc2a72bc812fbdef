#include "viz/render.hpp"
#include "viz/render_limits.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <memory>
#include <stdexcept>

#include <cairo.h>

namespace depaint::viz {

namespace {

constexpr double kPi = 3.14159265358979323846;

// tab10 without its reds, pinks and black, so the highlight rings stay distinct.
constexpr Rgb kPalette[] = {{31, 119, 180}, {255, 127, 14}, {44, 160, 44},   {23, 190, 207},
                            {140, 86, 75},  {188, 189, 34}, {148, 103, 189}, {127, 127, 127}};
constexpr Rgb kPredators[] = {{214, 39, 40}, {240, 110, 60}, {165, 25, 75}, {250, 150, 120}};
constexpr Rgb kPrey[] = {{44, 160, 44}, {110, 200, 80}, {20, 110, 60}, {160, 220, 140}};
constexpr Rgb kOutside{236, 236, 236};
constexpr Rgb kUnowned{150, 150, 150};  // a landmark that is nobody's goal
constexpr Rgb kBoxEdge{120, 120, 120};
constexpr Rgb kHazard{214, 39, 40};  // hazard regions (multi_goal)

void set_rgb(cairo_t* cr, const Rgb& c, double alpha = 1.0) {
  cairo_set_source_rgba(cr, c[0] / 255.0, c[1] / 255.0, c[2] / 255.0, alpha);
}

Rgb mix_white(const Rgb& c, double t) {  // t = 0: c, 1: white
  Rgb out{};
  for (int k = 0; k < 3; ++k) out[k] = static_cast<std::uint8_t>(std::lround(c[k] + (255 - c[k]) * t));
  return out;
}

Rgb darken(const Rgb& c, double f) {
  Rgb out{};
  for (int k = 0; k < 3; ++k) out[k] = static_cast<std::uint8_t>(std::lround(c[k] * f));
  return out;
}

using Surface = std::unique_ptr<cairo_surface_t, decltype(&cairo_surface_destroy)>;
using Context = std::unique_ptr<cairo_t, decltype(&cairo_destroy)>;

struct Canvas {
  Surface surface;
  Context cr;
  explicit Canvas(const View& v)
      : surface(cairo_image_surface_create(CAIRO_FORMAT_RGB24, v.size, v.height()), &cairo_surface_destroy),
        cr(nullptr, &cairo_destroy) {
    if (cairo_surface_status(surface.get()) != CAIRO_STATUS_SUCCESS)
      throw std::runtime_error("render: cannot create a " + std::to_string(v.size) + " px image");
    cr.reset(cairo_create(surface.get()));
  }
  std::string png() const {
    std::string bytes;
    const auto status = cairo_surface_write_to_png_stream(
        surface.get(),
        [](void* closure, const unsigned char* data, unsigned int length) {
          static_cast<std::string*>(closure)->append(reinterpret_cast<const char*>(data), length);
          return CAIRO_STATUS_SUCCESS;
        },
        &bytes);
    if (status != CAIRO_STATUS_SUCCESS)
      throw std::runtime_error(std::string("render: PNG encoding failed: ") + cairo_status_to_string(status));
    return bytes;
  }
};

const WorldState& state_at(const RolloutEpisode& ep, int frame) {
  return frame == 0 ? ep.initial : ep.steps[static_cast<std::size_t>(frame) - 1].state;
}

const RolloutEpisode& episode_of(const Rollout& r, int episode) {
  if (episode < 0 || episode >= static_cast<int>(r.episodes.size()))
    throw RolloutError("--episode " + std::to_string(episode) + " is out of range: the rollout holds " +
                       std::to_string(r.episodes.size()) + " episodes (0.." + std::to_string(r.episodes.size() - 1) +
                       ")");
  return r.episodes[static_cast<std::size_t>(episode)];
}

// Pairs of bodies closer than the sum of their sizes.
std::vector<std::pair<int, int>> collisions(const RolloutHeader& h, const WorldState& s) {
  std::vector<std::pair<int, int>> out;
  for (std::size_t i = 0; i < s.pos.size(); ++i)
    for (std::size_t j = i + 1; j < s.pos.size(); ++j) {
      const double d = std::hypot(s.pos[i][0] - s.pos[j][0], s.pos[i][1] - s.pos[j][1]);
      if (d < h.bodies[i].size + h.bodies[j].size) out.emplace_back(static_cast<int>(i), static_cast<int>(j));
    }
  return out;
}

// Learners whose peak constraint is violated in a frame: the recorded margin
// after a step, the same geometry (box - max(|x|, |y|) < k_i) for the initial state.
std::vector<bool> peak_violations(const RolloutHeader& h, const RolloutEpisode& ep, int frame) {
  std::vector<bool> out(static_cast<std::size_t>(h.num_agents), false);
  for (int i = 0; i < h.num_agents; ++i) {
    double margin;
    if (frame == 0) {
      const Vec2& p = ep.initial.pos[static_cast<std::size_t>(i)];
      margin = h.box - std::max(std::abs(p[0]), std::abs(p[1]));
    } else {
      margin = ep.steps[static_cast<std::size_t>(frame) - 1].peak_margin[static_cast<std::size_t>(i)];
    }
    out[static_cast<std::size_t>(i)] = margin < h.peak_thresholds[static_cast<std::size_t>(i)];
  }
  return out;
}

// A circle's path, bounded whatever the world's numbers: Cairo's work on an arc
// (and on a dashed one, per dash) grows with its radius, so a circle much larger
// than the image is replaced by what the image can show of it: nothing (it
// misses the image), the whole image (it covers it), or the half-plane of its
// tangent across the image (its edge crosses it). Edges added off the image are
// never seen, filled or stroked.
void circle(cairo_t* cr, const View& v, const Vec2& p, double radius_px) {
  const double w = v.size, h = v.height();
  const double mx = (p[0] + v.half_extent) / (2 * v.half_extent), my = (v.half_extent - p[1]) / (2 * v.half_extent);
  const double cx = mx * v.size, cy = my * v.size + v.top;  // as to_pixel, kept in doubles
  const double limit = 256.0 * std::max(w, h);
  if (!std::isfinite(radius_px) || !std::isfinite(cx) || !std::isfinite(cy) || radius_px < 0) return;
  if (radius_px <= limit && std::fabs(cx - w / 2) <= limit && std::fabs(cy - h / 2) <= limit) {
    cairo_new_sub_path(cr);
    cairo_arc(cr, cx, cy, radius_px, 0, 2 * kPi);
    return;
  }
  const double dx = w / 2 - cx, dy = h / 2 - cy, d = std::hypot(dx, dy);  // centre of the image from the circle's
  const double half_diag = std::hypot(w, h) / 2;
  if (!std::isfinite(d) || d - radius_px >= half_diag) return;  // misses the image
  const double big = 4 * std::max(w, h);
  if (d + half_diag <= radius_px) {  // covers the image
    cairo_new_sub_path(cr);
    cairo_rectangle(cr, -big, -big, w + 2 * big, h + 2 * big);
    return;
  }
  // The tangent at the circle's point nearest the image centre; the circle's side is -u.
  const double ux = d > 0 ? dx / d : 1, uy = d > 0 ? dy / d : 0;
  const double along = radius_px - d;  // from the image centre to the tangent point, along u
  const double qx = w / 2 + along * ux, qy = h / 2 + along * uy;
  const double tx = -uy, ty = ux;
  cairo_new_sub_path(cr);
  cairo_move_to(cr, qx + big * tx, qy + big * ty);
  cairo_line_to(cr, qx - big * tx, qy - big * ty);
  cairo_line_to(cr, qx - big * tx - big * ux, qy - big * ty - big * uy);
  cairo_line_to(cr, qx + big * tx - big * ux, qy + big * ty - big * uy);
  cairo_close_path(cr);
}

// A trail point in pixels, held within a few image sizes of the image so Cairo's
// fixed-point coordinates never wrap (a far point still draws a line off the image).
std::array<double, 2> near_pixel(const View& v, const Vec2& p) {
  auto q = v.to_pixel(p);
  const double lim = 64.0 * std::max(v.size, v.height());
  for (double& c : q) c = std::isfinite(c) ? std::clamp(c, -lim, lim) : 0.0;
  return q;
}

void draw_arena(cairo_t* cr, const Rollout& r, const View& v) {
  set_rgb(cr, kOutside);
  cairo_paint(cr);
  const auto lo = v.to_pixel({-r.header.box, r.header.box});
  const double side = v.to_pixels(2 * r.header.box);
  cairo_rectangle(cr, lo[0], lo[1], side, side);
  cairo_set_source_rgb(cr, 1, 1, 1);
  cairo_fill_preserve(cr);
  set_rgb(cr, kBoxEdge);
  cairo_set_line_width(cr, std::max(1.0, v.size / 256.0));
  cairo_stroke(cr);
  if (r.header.prey_wall > 0) {  // the scripted prey's inner wall, dashed
    const auto in = v.to_pixel({-r.header.prey_wall, r.header.prey_wall});
    const double in_side = v.to_pixels(2 * r.header.prey_wall);
    const double dash = std::max(2.0, v.size / 100.0);
    cairo_set_dash(cr, &dash, 1, 0);
    cairo_rectangle(cr, in[0], in[1], in_side, in_side);
    cairo_stroke(cr);
    cairo_set_dash(cr, nullptr, 0, 0);
  }
}

void draw_landmarks(cairo_t* cr, const Rollout& r, const View& v, const WorldState& s) {
  const RolloutHeader& h = r.header;
  const auto hazard = [&](std::size_t l) { return l < h.landmark_hazard.size() && h.landmark_hazard[l] != 0; };
  // Hazard regions first (under everything else): a translucent disk of their true radius.
  for (std::size_t l = 0; l < s.landmarks.size(); ++l) {
    if (!hazard(l)) continue;
    circle(cr, v, s.landmarks[l], std::max(2.0, v.to_pixels(h.landmark_sizes[l])));
    set_rgb(cr, kHazard, 0.28);
    cairo_fill_preserve(cr);
    set_rgb(cr, kHazard, 0.8);
    cairo_set_line_width(cr, std::max(1.0, v.size / 300.0));
    cairo_stroke(cr);
  }
  for (std::size_t l = 0; l < s.landmarks.size(); ++l) {
    if (hazard(l)) continue;
    const int owner = l < h.landmark_owner.size() ? h.landmark_owner[l] : -1;
    const Rgb c = owner >= 0 ? body_colour(h, owner) : kUnowned;
    if (h.goal_radius > 0 && owner >= 0) {  // where landmark l's owner counts as arrived
      const double dash = std::max(2.0, v.size / 100.0);
      cairo_set_dash(cr, &dash, 1, 0);
      circle(cr, v, s.landmarks[l], v.to_pixels(h.goal_radius));
      set_rgb(cr, mix_white(c, 0.3));
      cairo_set_line_width(cr, std::max(1.0, v.size / 300.0));
      cairo_stroke(cr);
      cairo_set_dash(cr, nullptr, 0, 0);
    }
    circle(cr, v, s.landmarks[l], std::max(2.0, v.to_pixels(h.landmark_sizes[l])));
    set_rgb(cr, mix_white(c, 0.45));
    cairo_fill_preserve(cr);
    set_rgb(cr, darken(c, 0.6));
    cairo_set_line_width(cr, 1);
    cairo_stroke(cr);
  }
}

void draw_trails(cairo_t* cr, const Rollout& r, const View& v, const RolloutEpisode& ep, int last_frame) {
  cairo_set_line_width(cr, std::max(1.0, v.size / 170.0));
  cairo_set_line_join(cr, CAIRO_LINE_JOIN_ROUND);
  cairo_set_line_cap(cr, CAIRO_LINE_CAP_ROUND);
  for (std::size_t i = 0; i < ep.initial.pos.size(); ++i) {
    for (int f = 0; f <= last_frame; ++f) {
      const auto p = near_pixel(v, state_at(ep, f).pos[i]);
      f == 0 ? cairo_move_to(cr, p[0], p[1]) : cairo_line_to(cr, p[0], p[1]);
    }
    set_rgb(cr, body_colour(r.header, static_cast<int>(i)), 0.55);
    cairo_stroke(cr);
  }
}

void draw_bodies(cairo_t* cr, const Rollout& r, const View& v, const WorldState& s) {
  for (std::size_t i = 0; i < s.pos.size(); ++i) {
    const Rgb c = body_colour(r.header, static_cast<int>(i));
    circle(cr, v, s.pos[i], std::max(2.0, v.to_pixels(r.header.bodies[i].size)));
    set_rgb(cr, c);
    cairo_fill_preserve(cr);
    set_rgb(cr, darken(c, 0.55));
    cairo_set_line_width(cr, 1);
    cairo_stroke(cr);
  }
}

// Ring widths and radii, shared by both highlights so they never overlap.
double ring_width(const View& v) { return std::max(2.0, v.size / 128.0); }
double body_radius_px(const Rollout& r, const View& v, int i) {
  return std::max(2.0, v.to_pixels(r.header.bodies[static_cast<std::size_t>(i)].size));
}

void draw_highlights(cairo_t* cr, const Rollout& r, const View& v, const RolloutEpisode& ep, int frame) {
  const WorldState& s = state_at(ep, frame);
  const double w = ring_width(v);
  cairo_set_line_width(cr, w);
  std::vector<bool> hit(s.pos.size(), false);
  for (const auto& [i, j] : collisions(r.header, s)) hit[i] = hit[j] = true;
  for (std::size_t i = 0; i < s.pos.size(); ++i) {
    if (!hit[i]) continue;
    circle(cr, v, s.pos[i], body_radius_px(r, v, static_cast<int>(i)) + 1 + w / 2);
    set_rgb(cr, kCollisionColour);
    cairo_stroke(cr);
  }
  const auto peak = peak_violations(r.header, ep, frame);
  for (std::size_t i = 0; i < peak.size(); ++i) {
    if (!peak[i]) continue;
    circle(cr, v, s.pos[i], body_radius_px(r, v, static_cast<int>(i)) + 2 + 1.5 * w);
    set_rgb(cr, kPeakViolationColour);
    cairo_stroke(cr);
  }
}

std::string fixed(double x, int digits = 2) {
  char buf[64];
  std::snprintf(buf, sizeof buf, "%.*f", digits, x);
  return buf;
}

// Per-learner returns of the first `steps` steps, as "a0 -1.23  a1 ...".
std::string per_agent_returns(const RolloutHeader& h, const RolloutEpisode& ep, std::size_t steps) {
  std::string out;
  for (int i = 0; i < h.num_agents; ++i) {
    double sum = 0;
    for (std::size_t t = 0; t < steps && t < ep.steps.size(); ++t)
      sum += ep.steps[t].reward[static_cast<std::size_t>(i)];
    const std::string& type = h.bodies[static_cast<std::size_t>(i)].type;
    out += (i ? "  " : "") + (type == "agent" ? std::string("a") : type.substr(0, 4)) + std::to_string(i) + " " +
           fixed(sum);
  }
  return out;
}

// What the marks mean, drawn as the last caption line.
enum class Mark { start_ring, end_disc, cross, dot, goal, collision_ring, outside_ring };
struct LegendItem {
  Mark mark;
  const char* text;
};
const std::vector<LegendItem> kFrameLegend = {
    {Mark::goal, "goal radius"}, {Mark::collision_ring, "collision"}, {Mark::outside_ring, "outside the box"}};
const std::vector<LegendItem> kSummaryLegend = {{Mark::start_ring, "start"},
                                                {Mark::end_disc, "end"},
                                                {Mark::goal, "goal radius"},
                                                {Mark::cross, "collision"},
                                                {Mark::dot, "outside the box"}};

double caption_font(int size) { return std::max(9.0, size / 36.0); }

void draw_mark(cairo_t* cr, Mark m, double x, double y, double r) {
  const Rgb grey{90, 90, 90};
  cairo_new_path(cr);
  switch (m) {
    case Mark::start_ring:
    case Mark::end_disc:
      cairo_arc(cr, x, y, r * 0.8, 0, 2 * kPi);
      set_rgb(cr, kPalette[0]);
      cairo_set_line_width(cr, 1.5);
      m == Mark::end_disc ? cairo_fill(cr) : cairo_stroke(cr);
      break;
    case Mark::goal: {
      const double dash = std::max(2.0, r / 2);
      cairo_set_dash(cr, &dash, 1, 0);
      cairo_arc(cr, x, y, r, 0, 2 * kPi);
      set_rgb(cr, grey);
      cairo_set_line_width(cr, 1);
      cairo_stroke(cr);
      cairo_set_dash(cr, nullptr, 0, 0);
      break;
    }
    case Mark::cross:
      cairo_move_to(cr, x - r * 0.7, y - r * 0.7);
      cairo_line_to(cr, x + r * 0.7, y + r * 0.7);
      cairo_move_to(cr, x - r * 0.7, y + r * 0.7);
      cairo_line_to(cr, x + r * 0.7, y - r * 0.7);
      set_rgb(cr, kCollisionColour);
      cairo_set_line_width(cr, 1.5);
      cairo_stroke(cr);
      break;
    case Mark::dot:
      cairo_arc(cr, x, y, r * 0.45, 0, 2 * kPi);
      set_rgb(cr, kPeakViolationColour);
      cairo_fill(cr);
      break;
    case Mark::collision_ring:
    case Mark::outside_ring:
      cairo_arc(cr, x, y, r * 0.5, 0, 2 * kPi);
      set_rgb(cr, grey);
      cairo_fill(cr);
      cairo_arc(cr, x, y, r * 0.85, 0, 2 * kPi);
      set_rgb(cr, m == Mark::collision_ring ? kCollisionColour : kPeakViolationColour);
      cairo_set_line_width(cr, 2);
      cairo_stroke(cr);
      break;
  }
}

// The caption strip above the arena (the view's `top` pixels): text lines, then the legend.
void draw_caption(cairo_t* cr, const View& v, const std::vector<std::string>& lines,
                  const std::vector<LegendItem>& legend) {
  const double font = caption_font(v.size);
  const double pad = font * 0.4;
  cairo_rectangle(cr, 0, 0, v.size, v.top);
  cairo_set_source_rgb(cr, 1, 1, 1);
  cairo_fill(cr);
  cairo_select_font_face(cr, "sans-serif", CAIRO_FONT_SLANT_NORMAL, CAIRO_FONT_WEIGHT_NORMAL);
  cairo_set_font_size(cr, font);
  cairo_set_source_rgb(cr, 0.1, 0.1, 0.1);
  for (std::size_t k = 0; k < lines.size(); ++k) {
    cairo_move_to(cr, pad, pad + font * (1.0 + 1.25 * k));
    cairo_show_text(cr, lines[k].c_str());
  }
  const double base = pad + font * (1.0 + 1.25 * lines.size());
  const double r = font * 0.42;
  double x = pad;
  cairo_set_font_size(cr, font * 0.9);
  for (const auto& item : legend) {
    draw_mark(cr, item.mark, x + r, base - font * 0.33, r);
    x += 2 * r + font * 0.3;
    cairo_set_source_rgb(cr, 0.1, 0.1, 0.1);
    cairo_move_to(cr, x, base);
    cairo_show_text(cr, item.text);
    cairo_text_extents_t e;
    cairo_text_extents(cr, item.text, &e);
    x += e.x_advance + font * 0.8;
  }
  cairo_move_to(cr, 0, v.top - 0.5);  // a rule between caption and arena
  cairo_line_to(cr, v.size, v.top - 0.5);
  set_rgb(cr, kBoxEdge);
  cairo_set_line_width(cr, 1);
  cairo_stroke(cr);
}

}  // namespace

Rgb body_colour(const RolloutHeader& h, int body) {
  const std::string& type = h.bodies.at(static_cast<std::size_t>(body)).type;
  if (type == "predator" || type == "prey") {
    int rank = 0;  // index among the bodies of the same type
    for (int k = 0; k < body; ++k) rank += h.bodies[static_cast<std::size_t>(k)].type == type;
    return type == "predator" ? kPredators[rank % 4] : kPrey[rank % 4];
  }
  return kPalette[body % 8];
}

std::array<double, 2> View::to_pixel(const Vec2& p) const {
  const double scale = size / (2 * half_extent);
  return {(p[0] + half_extent) * scale, (half_extent - p[1]) * scale + top};
}

View episode_view(const Rollout& r, const std::vector<int>& episodes, int size, ViewMode mode) {
  if (size < 16 || size > 4096) throw RolloutError("--size " + std::to_string(size) + " must be in [16, 4096] pixels");
  if (episodes.empty()) throw RolloutError("render: no episode given");
  if (!std::isfinite(r.header.box) || r.header.box <= 0 || r.header.box > 1e12)
    throw RolloutError("rollout: the box half-size " + std::to_string(r.header.box) + " cannot be drawn");
  // ViewMode::box: the task's box and half its half-width around it, whatever
  // the episode (room to see a team leave the box); episode: at least the box and 10%.
  double half = (mode == ViewMode::box ? kBoxViewScale : 1.1) * r.header.box;
  if (mode == ViewMode::episode) {
    double biggest = 0;
    for (const auto& b : r.header.bodies) biggest = std::max(biggest, b.size);
    const auto cover = [&](const WorldState& s) {
      for (const auto& p : s.pos) half = std::max(half, std::max(std::abs(p[0]), std::abs(p[1])) + biggest + 0.05);
      for (const auto& p : s.landmarks) half = std::max(half, std::max(std::abs(p[0]), std::abs(p[1])) + 0.1);
    };
    for (int e : episodes) {
      const RolloutEpisode& ep = episode_of(r, e);
      cover(ep.initial);
      for (const auto& s : ep.steps) cover(s.state);
      if (!std::isfinite(half)) throw RolloutError("rollout: non-finite positions in episode " + std::to_string(e));
    }
  }
  View v;
  v.half_extent = half;
  v.size = size;
  return v;
}

View episode_view(const Rollout& r, int episode, int size, ViewMode mode) {
  return episode_view(r, std::vector<int>{episode}, size, mode);
}

namespace {

constexpr int kFrameLines = 3, kSummaryLines = 4;
int caption_height(int size, int lines) {  // text lines and the legend line
  const double font = caption_font(size);
  return static_cast<int>(std::ceil(font * 0.8 + font * (1.0 + 1.25 * lines) + font * 0.3));
}

void draw_frame(Canvas& canvas, const Rollout& r, const View& v, int episode, int frame, bool caption = true) {
  const RolloutEpisode& ep = episode_of(r, episode);
  if (frame < 0 || frame > static_cast<int>(ep.steps.size()))
    throw RolloutError("frame " + std::to_string(frame) + " is out of range (0.." + std::to_string(ep.steps.size()) +
                       ")");
  cairo_t* cr = canvas.cr.get();
  const WorldState& s = state_at(ep, frame);
  draw_arena(cr, r, v);
  draw_landmarks(cr, r, v, s);
  draw_trails(cr, r, v, ep, frame);
  draw_bodies(cr, r, v, s);
  draw_highlights(cr, r, v, ep, frame);
  if (!caption) return;

  std::string status;
  if (frame > 0 && ep.steps[static_cast<std::size_t>(frame) - 1].episode_done) status = "  (done)";
  if (frame > 0 && ep.steps[static_cast<std::size_t>(frame) - 1].truncated) status = "  (horizon)";
  std::vector<std::string> lines = {"episode " + std::to_string(episode) + "   step " + std::to_string(frame) + "/" +
                                        std::to_string(r.header.horizon) + status,
                                    "team return " + fixed(team_return(ep, static_cast<std::size_t>(frame))),
                                    per_agent_returns(r.header, ep, static_cast<std::size_t>(frame))};
  draw_caption(cr, v, lines, kFrameLegend);
}

std::vector<std::uint8_t> canvas_rgb(const Canvas& canvas) {
  cairo_surface_t* surface = canvas.surface.get();
  cairo_surface_flush(surface);
  const unsigned char* data = cairo_image_surface_get_data(surface);
  const int stride = cairo_image_surface_get_stride(surface);
  const int w = cairo_image_surface_get_width(surface), h = cairo_image_surface_get_height(surface);
  std::vector<std::uint8_t> rgb(static_cast<std::size_t>(w) * h * 3);
  for (int y = 0; y < h; ++y) {
    const auto* row = reinterpret_cast<const std::uint32_t*>(data + static_cast<std::ptrdiff_t>(y) * stride);
    for (int x = 0; x < w; ++x) {
      const std::uint32_t px = row[x];  // CAIRO_FORMAT_RGB24: 0x00RRGGBB in native order
      std::uint8_t* out = &rgb[(static_cast<std::size_t>(y) * w + x) * 3];
      out[0] = static_cast<std::uint8_t>(px >> 16);
      out[1] = static_cast<std::uint8_t>(px >> 8);
      out[2] = static_cast<std::uint8_t>(px);
    }
  }
  return rgb;
}

}  // namespace

View frame_view(const Rollout& r, const std::vector<int>& episodes, int size, ViewMode mode) {
  View v = episode_view(r, episodes, size, mode);
  v.top = caption_height(size, kFrameLines);
  return v;
}

View summary_view(const Rollout& r, int episode, int size, ViewMode mode) {
  View v = episode_view(r, episode, size, mode);
  v.top = caption_height(size, kSummaryLines);
  return v;
}

std::string render_frame_png(const Rollout& r, int episode, int frame, int size, ViewMode mode) {
  const View v = frame_view(r, {episode}, size, mode);
  Canvas canvas(v);
  draw_frame(canvas, r, v, episode, frame);
  return canvas.png();
}

std::vector<std::uint8_t> render_frame_rgb(const Rollout& r, int episode, int frame, int size, ViewMode mode) {
  const View v = episode_view(r, episode, size, mode);  // the arena alone: no caption strip
  Canvas canvas(v);
  draw_frame(canvas, r, v, episode, frame, false);
  return canvas_rgb(canvas);
}

std::string render_summary_png(const Rollout& r, int episode, int size, ViewMode mode) {
  const RolloutEpisode& ep = episode_of(r, episode);
  const View v = summary_view(r, episode, size, mode);
  Canvas canvas(v);
  cairo_t* cr = canvas.cr.get();
  const int last = static_cast<int>(ep.steps.size());
  const WorldState& end = state_at(ep, last);
  draw_arena(cr, r, v);
  draw_landmarks(cr, r, v, end);
  draw_trails(cr, r, v, ep, last);

  // Where things went wrong along the way: an x at each collision, a dot per peak violation.
  int collision_steps = 0, peak_count = 0;
  const double mark = std::max(2.0, v.size / 120.0);
  cairo_set_line_width(cr, std::max(1.0, v.size / 300.0));
  for (int f = 1; f <= last; ++f) {
    const WorldState& s = state_at(ep, f);
    const auto hits = collisions(r.header, s);
    collision_steps += !hits.empty();
    for (const auto& [i, j] : hits) {
      const auto p = near_pixel(v, {(s.pos[i][0] + s.pos[j][0]) / 2, (s.pos[i][1] + s.pos[j][1]) / 2});
      cairo_move_to(cr, p[0] - mark, p[1] - mark);
      cairo_line_to(cr, p[0] + mark, p[1] + mark);
      cairo_move_to(cr, p[0] - mark, p[1] + mark);
      cairo_line_to(cr, p[0] + mark, p[1] - mark);
    }
    set_rgb(cr, kCollisionColour);
    cairo_stroke(cr);
    const auto peak = peak_violations(r.header, ep, f);
    for (std::size_t i = 0; i < peak.size(); ++i)
      if (peak[i]) {
        ++peak_count;
        circle(cr, v, s.pos[i], mark * 0.8);
      }
    set_rgb(cr, kPeakViolationColour);
    cairo_fill(cr);
  }
  // Start positions as rings, final positions as discs.
  for (std::size_t i = 0; i < ep.initial.pos.size(); ++i) {
    circle(cr, v, ep.initial.pos[i], body_radius_px(r, v, static_cast<int>(i)));
    set_rgb(cr, body_colour(r.header, static_cast<int>(i)));
    cairo_set_line_width(cr, std::max(1.0, v.size / 256.0));
    cairo_stroke(cr);
  }
  draw_bodies(cr, r, v, end);

  std::string status = last > 0 && ep.steps.back().episode_done ? "terminated" : "horizon reached";
  draw_caption(
      cr, v,
      {"episode " + std::to_string(episode) + "   " + std::to_string(last) + " steps, " + status,
       "team return " + fixed(team_return(ep, ep.steps.size())), per_agent_returns(r.header, ep, ep.steps.size()),
       "collision steps " + std::to_string(collision_steps) + "   peak violations " + std::to_string(peak_count)},
      kSummaryLegend);
  return canvas.png();
}

Animation render_animation(const Rollout& r, const std::vector<int>& episodes, int size, int delay_ms, ViewMode mode) {
  check_animation_memory(r, episodes, size);           // every frame is held until encoded
  const View v = frame_view(r, episodes, size, mode);  // one scale for every episode shown
  Animation a;
  a.width = v.size;
  a.height = v.height();
  for (int e : episodes) {
    const RolloutEpisode& ep = episode_of(r, e);
    for (int f = 0; f <= static_cast<int>(ep.steps.size()); ++f) {
      Canvas canvas(v);
      draw_frame(canvas, r, v, e, f);
      a.png.push_back(canvas.png());
      a.rgb.push_back(canvas_rgb(canvas));
      a.delays_ms.push_back(delay_ms);
    }
    a.delays_ms.back() += 1000;  // a pause on each episode's final state
  }
  return a;
}

std::string render_animation_apng(const Rollout& r, int episode, int size, int delay_ms, ViewMode mode) {
  const Animation a = render_animation(r, {episode}, size, delay_ms, mode);
  return assemble_apng(a.png, a.delays_ms);
}

}  // namespace depaint::viz
