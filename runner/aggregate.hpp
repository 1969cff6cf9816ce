// runner/aggregate: the DIF table of a study and its exports (CSV, Markdown, LaTeX, JSON, SVG figure).
//
// One row per study run (static references are not rows; they give the static strength column):
//   run, wave, beta_n, beta_s (dimensionless beta'), seed, dynamic_strength_MPa, static_strength_MPa,
//   strain_rate_1_per_s, strain_rate_2_per_s, strain_rate_3_per_s, loading_rate_GPa_per_s,
//   DIF = dynamic_strength_MPa / static_strength_MPa (computed here, empty while either is missing),
//   equilibrium_error, equilibrium_ok, run_time_s, energy_error, state.
// Summary (per (wave, beta_n, beta_s), over the done runs, i.e. over seeds): n, then mean and sample
// standard deviation (n - 1; empty for n = 1) of the strengths, rates and DIF.
// The SVG figure is drawn by gnuplot (svg terminal): DIF against strain rate (method 1, 2 or 3) on a
// log x axis, one series per (wave, beta') group.
#pragma once

#include <optional>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "runner/store.hpp"

namespace shpb::runner {

enum class Format { csv, md, tex, json, svg };
std::optional<Format> parse_format(const std::string& name);

struct Stat {
  int n = 0;
  std::optional<double> mean, std;
};

struct SummaryRow {
  nlohmann::json wave, beta_n, beta_s;
  int n = 0;  // done runs in the group
  Stat dynamic_strength, static_strength, rate1, rate2, rate3, loading_rate, dif;
};

std::optional<double> dif_of(const TableRow& r);
std::vector<SummaryRow> summarize(const std::vector<TableRow>& rows);
bool has_repeats(const std::vector<SummaryRow>& summary);  // some group has n > 1

// Text formats; summary=true renders the per-point mean/std table instead of the per-run one
// (JSON always has both).
std::string render_table(const std::vector<TableRow>& rows, Format format, bool summary = false,
                         int64_t study_id = 0);
// Runs gnuplot; throws std::runtime_error with a clear message if it is missing or fails.
std::string render_svg(const std::vector<TableRow>& rows, int rate_method = 2, const std::string& title = "");

}  // namespace shpb::runner
