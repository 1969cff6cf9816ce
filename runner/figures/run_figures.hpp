// runner/figures/run_figures: the figures of one run, drawn from its run.h5 (runner/figures/run_data.hpp)
// by gnuplot (runner/figures/gnuplot.hpp), and the registry that `shpb figures` and the web page read.
//
// Adding a figure: a new runner/figures/figure_NAME.cpp defining `const RunFigure& NAME_figure()`, one
// line in run_figures() (run_figures.cpp) and one in runner/figures/CMakeLists.txt. A figure says which
// runs it applies to; it appends `set` and `plot` lines to Plot::script and quotes every string with
// gp_quote(). Units on every axis; a legend whenever there is more than one series.
#pragma once

#include <filesystem>
#include <functional>
#include <string>
#include <vector>

#include "runner/figures/gnuplot.hpp"
#include "runner/figures/run_data.hpp"

namespace shpb::runner::figures {

struct RunFigure {
  std::string name;     // file stem and URL name: "gauges"
  std::string caption;  // what it shows, one sentence
  std::function<bool(const RunData&)> applies;
  std::function<void(const RunData&, Plot&)> draw;
  bool wide = false;  // page width instead of column width
};

// Every run figure, in the order they are listed and written.
const std::vector<const RunFigure*>& run_figures();
const RunFigure* find_run_figure(const std::string& name);  // nullptr when unknown
std::vector<const RunFigure*> figures_for(const RunData& run);

std::string render_run_figure(const RunFigure& figure, const RunData& run, Format format);
// Writes `bytes` to `path` whole; false (and no file left) when it cannot (a folder in its place, a full
// disk, no permission).
bool write_file_whole(const std::filesystem::path& path, const std::string& bytes);
// Writes OUT/NAME.FORMAT for every figure that applies; returns the paths written. Every figure is drawn
// before the first file is written: a figure that fails leaves no file; a failed write removes the files
// this call wrote. Throws std::runtime_error naming the file.
std::vector<std::filesystem::path> write_run_figures(const RunData& run, Format format,
                                                     const std::filesystem::path& out_dir);

}  // namespace shpb::runner::figures
