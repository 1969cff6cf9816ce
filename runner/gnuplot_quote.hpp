// runner/gnuplot_quote.hpp: the one way a string enters a gnuplot script (the study figure of the
// export room, the run figures of runner/figures/, the convergence figure of `shpb convergence`).
// A single-quoted gnuplot string expands nothing (no backquotes, no macros, no escapes): the only
// special character is the quote itself, written twice; control characters become spaces so a
// string cannot end the line and start a command. Titles also need `noenhanced` where set, so that
// ^ _ @ & { } are not markup.
#pragma once

#include <stdexcept>
#include <string>

namespace shpb::runner {

inline std::string gp_quote(const std::string& s) {
  std::string out = "'";
  for (char c : s) {
    if (c == '\'') out += "''";
    else if (static_cast<unsigned char>(c) < 0x20 || c == 0x7f) out += ' ';
    else out += c;
  }
  return out + "'";
}

// A figure with nothing to draw yet (a state of the data, not a fault: HTTP answers it with 409).
struct NothingToPlot : std::runtime_error {
  using std::runtime_error::runtime_error;
};

}  // namespace shpb::runner
