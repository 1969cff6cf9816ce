// runner/figures/gnuplot: how every figure of shpb is drawn: a gnuplot script and its data files in a
// temporary folder, gnuplot run on it (posix_spawnp, no shell), the output file's bytes returned.
//
// Escaping: every string a figure puts in a script goes through gp_quote(): a single-quoted gnuplot
// string, in which only the quote is special (written twice); gnuplot does no backslash, backquote
// (shell) or macro substitution inside single quotes. Control characters (a newline would end the
// command) become spaces. Titles and labels are also set `noenhanced`, so ^ _ @ & { } stay literal.
// Numbers go into scripts and data files through gp_number() (%.10g; never a NaN or infinity: a figure
// skips those points).
// Formats: svg (gnuplot's svg terminal), pdf (pdfcairo), png (pngcairo, 300 dpi at the size asked). A
// figure is sized for a paper's column (3.5 in wide) or, `wide`, for the page (7 in).
// Debugging: with SHPB_FIGURE_SCRIPT=FILE set, the last script drawn is copied to FILE and its data files
// to FILE.NAME.
#pragma once

#include <filesystem>
#include <string>

#include "runner/gnuplot_quote.hpp"
#include "runner/scratch_dir.hpp"
#include <vector>

namespace shpb::runner::figures {

enum class Format { svg, pdf, png };

// "svg", "pdf", "png"; throws std::invalid_argument naming the value and the choices otherwise.
Format parse_format(const std::string& name);
std::string format_name(Format f);
std::string format_content_type(Format f);

using runner::gp_quote;  // runner/gnuplot_quote.hpp
using runner::NothingToPlot;
std::string gp_number(double v);

// A script being written: its data files live in the same temporary folder (removed on destruction).
class Plot {
 public:
  Plot() = default;
  Plot(const Plot&) = delete;
  Plot& operator=(const Plot&) = delete;

  // A data file in the folder (name without path); its quoted path for the script.
  std::string data_file(const std::string& name, const std::string& text);
  std::string script;  // what the figure appends: "set ...\nplot ...\n"

  // Runs gnuplot on `script` behind the terminal line for `format`; returns the output's bytes. Throws
  // std::runtime_error with gnuplot's message (or "gnuplot not found on PATH").
  // `height_in` (inches) overrides the default height (2.6 in; wide: 3.4 in).
  std::string render(Format format, bool wide = false, double height_in = 0) const;

 private:
  const std::filesystem::path& dir() const { return scratch_.path(); }
  ScratchDir scratch_{"shpb-figure"};
};

}  // namespace shpb::runner::figures
