// runner/fit_util: small helpers the fit's files share (numbers as the reports print them, the
// 4-digit rounding of candidates); internal to runner/fit*.cpp.
#pragma once

#include <cmath>
#include <cstdio>
#include <string>

namespace shpb::runner::fit::detail {

inline std::string num(double v, int digits = 6) {
  if (!std::isfinite(v)) return "";
  char buf[64];
  std::snprintf(buf, sizeof buf, "%.*g", digits, v);
  return buf;
}

// Candidates are written with 4 significant digits: readable studies, and a replayed fit submits
// exactly the same JSON.
inline double round4(double v) {
  if (v == 0 || !std::isfinite(v)) return v;
  const double e = std::floor(std::log10(std::abs(v))) - 3;
  const double m = std::pow(10.0, e);
  return std::round(v / m) * m;
}

}  // namespace shpb::runner::fit::detail
