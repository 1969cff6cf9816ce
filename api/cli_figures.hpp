// api/cli_figures: `shpb figures`: the figures of one run (from its run.h5: a run folder, a run.h5, or a
// run id of the study database) or of a study (its DIF against strain rate, and with --runs the figures
// of each of its done runs), written as OUT/NAME.FORMAT (runner/figures/). Prints
// {"figures": [{"name", "file", "caption"}...]} on stdout.
#pragma once

#include <cstdint>
#include <iosfwd>
#include <string>

#include "runner/scene_ops.hpp"

namespace CLI {
class App;
}

namespace shpb::api {

struct FiguresFlags {
  std::string run;             // RUN_DIR | RUN.h5 | RUN_ID
  std::int64_t study = 0;      // --study ID (instead of RUN)
  std::string format = "svg";  // svg, pdf, png
  std::string out;             // "" = RUN_DIR/figures, ./figures-run-ID or ./figures-study-ID
  std::string data;            // --data DIR (run ids and studies)
  int rate = 2;                // study: strain rate method of the x axis
  std::string paper = "auto";  // study: the Table 7 overlay: auto, on, off
  bool literature = false;     // study: CEB-FIP 1990 and fib MC2010 tension curves
  double fcm_MPa = 125.0;      // study: f_cm of the CEB-FIP curve
  bool runs = false;           // study: also every done run's figures, in OUT/run-ID/
};
void declare_figures(CLI::App& app, FiguresFlags& f);
int cmd_figures(const FiguresFlags& f, std::ostream& out, std::ostream& err, const runner::SceneOps& ops);

}  // namespace shpb::api
