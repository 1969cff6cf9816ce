// Flag parsing shared by the solver-facing subcommands (pack, run, calibrate, convergence):
// "--name value" flags, "--name" switches and positionals; an unknown flag, a missing value or a
// malformed number throws UsageError naming the flag and the value (exit code 2).
#pragma once

#include <algorithm>
#include <cmath>
#include <map>
#include <stdexcept>
#include <string>
#include <vector>

#include "api/cli.hpp"

namespace shpb::api {

class UsageError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

// Flags "--name value" or "--name" (switches), plus positionals; unknown flags throw UsageError.
struct Parsed {
  std::vector<std::string> positional;
  std::map<std::string, std::string> values;
  bool help = false;
};

inline Parsed parse_flags(const Args& args, const std::vector<std::string>& with_value,
                   const std::vector<std::string>& switches) {
  Parsed p;
  for (std::size_t k = 0; k < args.size(); ++k) {
    const std::string& a = args[k];
    if (a == "--help" || a == "-h") {
      p.help = true;
    } else if (a.rfind("--", 0) == 0) {
      if (std::find(switches.begin(), switches.end(), a) != switches.end()) {
        p.values[a] = "1";
      } else if (std::find(with_value.begin(), with_value.end(), a) != with_value.end()) {
        if (k + 1 >= args.size()) throw UsageError("flag " + a + " needs a value");
        p.values[a] = args[++k];
      } else {
        std::string known;
        for (const auto& f : with_value) known += " " + f;
        for (const auto& f : switches) known += " " + f;
        throw UsageError("unknown flag " + a + " (expected one of:" + known + ")");
      }
    } else {
      p.positional.push_back(a);
    }
  }
  return p;
}

inline double number_flag(const Parsed& p, const std::string& flag, double fallback) {
  const auto it = p.values.find(flag);
  if (it == p.values.end()) return fallback;
  std::size_t used = 0;
  double v = 0.0;
  try {
    v = std::stod(it->second, &used);
  } catch (...) {
    used = 0;
  }
  if (used != it->second.size() || !std::isfinite(v))
    throw UsageError("flag " + flag + ": '" + it->second + "' is not a number");
  return v;
}

}  // namespace shpb::api
