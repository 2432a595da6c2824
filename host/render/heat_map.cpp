#include "host/render/heat_map.h"

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdio>

namespace keysmith {

Eigen::VectorXd vertex_distance_percent(const Eigen::MatrixXd& X, const Eigen::MatrixXd& R, double diagonal) {
  return (X - R).rowwise().norm() * (100.0 / diagonal);
}

Eigen::VectorXd signed_distance_percent(const Eigen::MatrixXd& X, const Eigen::MatrixXd& X0, const Eigen::MatrixXd& R,
                                        const Eigen::MatrixXd& R0, double diagonal) {
  Eigen::VectorXd d = vertex_distance_percent(X, R, diagonal);
  const Eigen::VectorXd moved = (X - X0).rowwise().norm(), moved_reference = (R - R0).rowwise().norm();
  for (Eigen::Index v = 0; v < d.size(); ++v)
    if (moved(v) < moved_reference(v)) d(v) = -d(v);
  return d;
}

namespace {

struct Stop {
  double t;
  std::array<float, 3> rgb;
};

// Piecewise-linear colour ramp through `stops` (t ascending from 0 to 1).
template <size_t N>
Rgba ramp(const Stop (&stops)[N], double t) {
  t = std::clamp(t, 0.0, 1.0);
  size_t k = 1;
  while (k + 1 < std::size(stops) && stops[k].t < t) ++k;
  const Stop &a = stops[k - 1], &b = stops[k];
  const float s = static_cast<float>((t - a.t) / (b.t - a.t));
  Rgba c{0, 0, 0, 1};
  for (size_t i = 0; i < 3; ++i) c[i] = (1 - s) * a.rgb[i] + s * b.rgb[i];
  return c;
}

// Both ramps start at the renderer's clay (RenderOptions::albedo) and keep
// their stops apart in lightness, so that shading does not mix them up.
constexpr Stop kWarm[] = {{0.00, {0.72f, 0.69f, 0.65f}},
                          {0.20, {0.98f, 0.88f, 0.42f}},
                          {0.45, {0.98f, 0.58f, 0.16f}},
                          {0.72, {0.84f, 0.18f, 0.13f}},
                          {1.00, {0.48f, 0.04f, 0.36f}}};
constexpr Stop kCool[] = {{0.00, {0.72f, 0.69f, 0.65f}},
                          {0.20, {0.56f, 0.86f, 0.90f}},
                          {0.45, {0.22f, 0.62f, 0.92f}},
                          {0.72, {0.13f, 0.27f, 0.80f}},
                          {1.00, {0.16f, 0.05f, 0.42f}}};

}  // namespace

Rgba heat_color(double t) { return ramp(kWarm, t); }

Rgba cool_color(double t) { return ramp(kCool, t); }

namespace {

// A split map's colour: t in [-1, 1], the cool ramp below 0 (short), the
// warm one above (beyond); a plain map only has t >= 0.
Rgba signed_heat_color(double t) { return t < 0 ? cool_color(-t) : heat_color(t); }

}  // namespace

Eigen::MatrixXf heat_colors(const Eigen::VectorXd& percent, double max_percent) {
  Eigen::MatrixXf C(percent.size(), 3);
  for (Eigen::Index v = 0; v < percent.size(); ++v) {
    const double t = max_percent > 0 ? percent(v) / max_percent : 0.0;
    const Rgba c = signed_heat_color(t);
    C.row(v) << c[0], c[1], c[2];
  }
  return C;
}

double nice_ceiling(double x) {
  if (!(x > 0)) return 0;
  const double decade = std::pow(10.0, std::floor(std::log10(x)));
  for (double m : {1.0, 2.0, 2.5, 5.0, 10.0})
    if (m * decade >= x * (1 - 1e-12)) return m * decade;
  return 10 * decade;
}

namespace {

std::string percent_label(double value) {
  char buffer[32];
  std::snprintf(buffer, sizeof buffer, "%g%%", std::round(value * 1e4) / 1e4);
  return buffer;
}

// How many intervals to divide 0..max into so that every tick is a short
// number: 4 for 1 or 2 (0.25, 0.5), 5 for 0.25 or 5 (0.05, 1), 3 for 0.3.
int tick_intervals(double max_percent) {
  for (int n : {4, 5, 3, 2}) {
    const double step = max_percent / n;
    const double mantissa = step / std::pow(10.0, std::floor(std::log10(step)));
    for (double nice : {1.0, 1.5, 2.0, 2.5, 5.0})
      if (std::abs(mantissa - nice) < 1e-9) return n;
  }
  return 4;
}

}  // namespace

Image color_bar(int width, double max_percent, const std::string& what, const Rgba& background, HeatMode mode) {
  const TextStyle label{12, false, {0.85f, 0.85f, 0.85f, 1.0f}, TextAlign::center};
  const int height = 54, bar_top = 8, bar_height = 12;
  const int margin = std::max(24, text_width(percent_label(max_percent), label) / 2 + 6);
  const int x0 = margin, x1 = width - margin;
  const bool split = mode == HeatMode::split;
  Image bar(width, height, background);
  for (int x = x0; x < x1; ++x) {
    // t from 0 to 1 along the bar; split: from -1 (short) to 1 (beyond).
    double t = static_cast<double>(x - x0) / std::max(1, x1 - x0 - 1);
    if (split) t = 2 * t - 1;
    const Rgba c = signed_heat_color(t);
    for (int y = bar_top; y < bar_top + bar_height; ++y) std::copy_n(c.data(), 4, bar.pixel(x, y));
  }
  // Ticks at short numbers: 0..max, or max..0..max for a split bar.
  const int ticks = tick_intervals(max_percent);
  const int marks = split ? 2 * ticks : ticks;
  for (int k = 0; k <= marks; ++k) {
    const int x = x0 + (x1 - 1 - x0) * k / marks;
    for (int y = bar_top + bar_height; y < bar_top + bar_height + 4; ++y)
      std::copy_n(label.color.data(), 4, bar.pixel(x, y));
    const int step = split ? std::abs(k - ticks) : k;
    // A split bar has twice the marks in the same width: labels at its ends,
    // its middle and (when they fall on a mark) halfway, so that they do not
    // run together.
    if (split && step != 0 && step != ticks && !(ticks % 2 == 0 && 2 * step == ticks)) continue;
    draw_text(bar, x, bar_top + bar_height + 16, percent_label(max_percent * step / ticks), label);
  }
  TextStyle caption = label;
  caption.color = {0.65f, 0.65f, 0.65f, 1.0f};
  draw_text(bar, width / 2, height - 4,
            split ? "short of " + what + " | beyond it: distance, % of bounding-box diagonal"
                  : "distance to " + what + ", % of bounding-box diagonal",
            caption);
  return bar;
}

}  // namespace keysmith
