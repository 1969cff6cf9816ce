// runner/figures/figure_util: small helpers shared by the figure files (internal to runner/figures).
#pragma once

#include <algorithm>
#include <cmath>
#include <initializer_list>
#include <cstdio>
#include <optional>
#include <string>
#include <vector>

#include "runner/figures/gnuplot.hpp"
#include "runner/figures/run_data.hpp"

namespace shpb::runner::figures {

// printf into a std::string, for numbers inside quoted labels.
template <class... A>
std::string text(const char* fmt, A... a) {
  char buf[256];
  std::snprintf(buf, sizeof buf, fmt, a...);
  return buf;
}

// Rows "x y\n" of x*sx, y*sy, skipping non-finite pairs.
inline std::string xy_rows(const std::vector<double>& x, const std::vector<double>& y, double sx, double sy) {
  std::string out;
  for (size_t i = 0; i < x.size() && i < y.size(); ++i) {
    const double a = x[i] * sx, b = y[i] * sy;
    if (std::isfinite(a) && std::isfinite(b)) out += gp_number(a) + " " + gp_number(b) + "\n";
  }
  return out;
}

inline double scene_number(const RunData& run, const char* pointer, double fallback) {
  const nlohmann::json::json_pointer p(pointer);
  if (!run.scene.contains(p) || !run.scene.at(p).is_number()) return fallback;
  const double v = run.scene.at(p).get<double>();
  return std::isfinite(v) && v > 0 ? v : fallback;  // lengths and gauge distances: positive
}

// "shpb_brazilian, wave2, beta' = (318000, 318000)": what run a figure shows, for its title.
inline std::string run_title(const RunData& run) {
  std::string t = run.scene_type;
  const nlohmann::json::json_pointer wave("/wave/preset");
  if (run.scene.contains(wave) && run.scene.at(wave).is_string()) t += ", " + run.scene.at(wave).get<std::string>();
  const nlohmann::json::json_pointer bn("/contact/beta_n"), bs("/contact/beta_s");
  if (run.scene.contains(bn) && run.scene.contains(bs) && run.scene.at(bn).is_number() && run.scene.at(bs).is_number())
    t += text(", beta' = (%g, %g) x1e4", run.scene.at(bn).get<double>() / 1e4, run.scene.at(bs).get<double>() / 1e4);
  return t;
}

// The span of some series (times `scale`), for explicit axis ranges with room for labels.
struct Range {
  double lo = INFINITY, hi = -INFINITY;
  bool valid() const { return lo < hi; }
  Range padded(double fraction) const {  // widened by `fraction` of the span on both sides
    const double pad = fraction * (hi - lo);
    return valid() ? Range{lo - pad, hi + pad} : *this;
  }
};
inline Range range_of(std::initializer_list<const std::vector<double>*> series, double scale) {
  Range r;
  for (const auto* v : series)
    for (double x : *v)
      if (std::isfinite(x * scale)) r.lo = std::min(r.lo, x * scale), r.hi = std::max(r.hi, x * scale);
  return r;
}
// A label's alignment and horizontal offset at x: left of the point in the right quarter of the range,
// right of it elsewhere, so that it stays inside the axes. Ends with the x offset (the caller adds ",dy").
inline std::string inside(const Range& x, double at) {
  return x.valid() && at > x.lo + 0.75 * (x.hi - x.lo) ? " right offset -1" : " left offset 1";
}

// Least-squares slope and intercept of y(x) over the points with x in [x0, x1]; nullopt below 2 points.
inline std::optional<std::pair<double, double>> fit_line(const std::vector<double>& x, const std::vector<double>& y,
                                                         double x0, double x1) {
  double n = 0, sx = 0, sy = 0, sxx = 0, sxy = 0;
  for (size_t i = 0; i < x.size() && i < y.size(); ++i)
    if (x[i] >= x0 && x[i] <= x1 && std::isfinite(y[i])) {
      n += 1, sx += x[i], sy += y[i], sxx += x[i] * x[i], sxy += x[i] * y[i];
    }
  const double d = n * sxx - sx * sx;
  if (n < 2 || !(std::fabs(d) > 0)) return std::nullopt;
  const double slope = (n * sxy - sx * sy) / d;
  return std::make_pair(slope, (sy - slope * sx) / n);
}

// Index of the largest value (0 for an empty vector).
inline size_t argmax(const std::vector<double>& v) {
  size_t k = 0;
  for (size_t i = 1; i < v.size(); ++i)
    if (v[i] > v[k]) k = i;
  return k;
}

}  // namespace shpb::runner::figures
