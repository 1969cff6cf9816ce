// runner/figures/dif_figure: a study's DIF against strain rate (gnuplot): the strain rate of method 1, 2
// or 3 on a log x axis, one series per (wave, beta'_n, beta'_s) group of done runs with a DIF: its colour
// says the wave, its marker the beta' pair (dif_series_style); the key lists the waves (colours) and
// the beta' pairs (markers, in units of 1e4 as the paper prints them) once each, not every combination.
// On request
//   - the paper's Table 7 points (studies/reference/paper_table7_dif.csv, embedded in the binary), at the
//     same rate method, one series per wave, each point labelled with its beta' pair (x1e4, as the paper
//     prints them); `auto` draws them when some row of the study is a Table 7 point (a shpb_brazilian run
//     at wave1-3 with a Table 7 beta' pair);
//   - the CEB-FIP 1990 and fib Model Code 2010 tension DIF curves (runner/figures/literature_dif.hpp).
// Every string (the title: the study's name; the series names: the study's labels) is gp_quote()d.
#pragma once

#include <string>
#include <vector>

#include "runner/figures/gnuplot.hpp"
#include "runner/table.hpp"

namespace shpb::runner::figures {

enum class PaperOverlay { automatic, on, off };

struct DifFigureOptions {
  int rate_method = 2;  // 1, 2 or 3
  PaperOverlay paper = PaperOverlay::automatic;
  bool literature = false;
  double fcm_MPa = 125.0;  // f_cm of the CEB-FIP curve (the rock's UCS, Table 4)
};

struct Table7Point {
  int wave = 0;
  double beta_n = 0, beta_s = 0, strength_MPa = 0, rate[3] = {0, 0, 0}, dif = 0;
};
const std::vector<Table7Point>& paper_table7();
bool is_paper_study(const Table& table);  // some row is a Table 7 point

// How a series of the DIF figure is drawn: the colour of its wave (by the figure's order of waves: wave1,
// wave2, wave3 first), the marker of its beta' pair (by numeric order); (colour, marker, size) differ for
// any two series while the figure has at most 8 waves and 42 beta' pairs. A marker variant for a DIF
// that is only a bound belongs here too.
struct SeriesStyle {
  const char* colour;  // "#1f77b4"
  int point_type;      // gnuplot pt
  double point_size;   // gnuplot ps
};
SeriesStyle dif_series_style(size_t wave_index, size_t beta_index);

// Throws NothingToPlot when there is nothing to plot (no run with a DIF and a positive rate, and no
// overlay), or gnuplot fails.
std::string render_dif_figure(const Table& table, const DifFigureOptions& options, Format format);

}  // namespace shpb::runner::figures
