// runner/table: the DIF table of a study, as data: its rows, its named columns and the per-point
// summary over seeds. The export formats (runner/table_writer.hpp, one file each) render it.
//
// One row per study run (static references are not rows; they give the static strength column):
//   run, wave, beta_n, beta_s (dimensionless beta'), seed, dynamic_strength_MPa, static_strength_MPa,
//   strain_rate_1_per_s, strain_rate_2_per_s, strain_rate_3_per_s, loading_rate_GPa_per_s,
//   DIF = dynamic_strength_MPa / static_strength_MPa (computed here, empty while either is missing),
//   dif_is_lower_bound (the run's stress peak was set by the incident pulse or the particle window, so
//   its strength and DIF are only lower bounds; empty while not done),
//   equilibrium_error, equilibrium_ok, run_time_s, energy_error, state.
// Each column is defined once (run_columns()): its key (the CSV header and JSON key), its label and
// unit in words, its TeX markup, how its cells read, and how to get its value from a row. Formats
// derive their headers from these; no format repeats a header.
// Summary (per (wave, beta_n, beta_s), over the done runs, i.e. over seeds): n, n_lower_bound, then mean and sample
// standard deviation (n - 1; empty for n = 1) of every column that has a `stat` slot.
#pragma once

#include <cstdint>
#include <functional>
#include <optional>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "runner/reports.hpp"

namespace shpb::runner {

struct Table {
  int64_t study_id = 0;
  std::string title;  // the figure's title (the study's name, or "study ID")
  std::vector<TableRow> rows;
};

struct Stat {
  int n = 0;
  std::optional<double> mean, std;
};

struct SummaryRow {
  nlohmann::json wave, beta_n, beta_s;
  int n = 0;              // done runs in the group
  int n_lower_bound = 0;  // of which lower bounds (dif_is_lower_bound)
  Stat dynamic_strength, static_strength, rate1, rate2, rate3, loading_rate, dif;
};

// How a column's cells read in the text formats.
enum class CellKind {
  text,     // a string as it is (wave, state); left-aligned
  exact,    // a number as given, integers without a decimal point (run, beta', seed); right-aligned
  measure,  // a computed number, to the format's significant digits; right-aligned
  flag,     // a boolean; left-aligned
};

struct Column {
  std::string key;    // CSV header and JSON key, with its unit: "dynamic_strength_MPa"
  std::string label;  // in words: "dynamic strength"
  std::string unit;   // "MPa"; "" for none
  std::string tex;    // TeX markup of the label ("$\\sigma_d$"); "" = the label as text
  CellKind kind = CellKind::measure;
  std::function<nlohmann::json(const TableRow&)> value;  // null = empty cell
  Stat SummaryRow::*stat = nullptr;                      // summarized over seeds when set
};

const std::vector<Column>& run_columns();
const Column& column(const std::string& key);  // throws std::out_of_range for an unknown key

// Which cell of a summarized column a summary column holds.
enum class Statistic { none, mean, std };

struct GridColumn {
  const Column* column;
  Statistic statistic = Statistic::none;
  bool right_aligned() const { return column->kind == CellKind::exact || column->kind == CellKind::measure; }
};

// A rendered-to-be table: columns and one JSON value per cell (null = empty).
struct Grid {
  std::vector<GridColumn> columns;
  std::vector<std::vector<nlohmann::json>> rows;
};

std::optional<double> dif_of(const TableRow& r);
std::vector<SummaryRow> summarize(const std::vector<TableRow>& rows);
bool has_repeats(const std::vector<SummaryRow>& summary);  // some group has n > 1

Grid run_grid(const Table& table);  // the 18 run columns, one row per run
Grid summary_grid(
    const Table& table);  // wave, beta_n, beta_s, n, n_lower_bound, then mean and std per summarized column

// A label value as text: strings as they are, integers without a decimal point, other numbers to 6
// significant digits, null as "".
std::string label_text(const nlohmann::json& v);
// A number to `digits` significant digits (%g); "" when absent or non-finite.
std::string number_text(const std::optional<double>& v, int digits);
// A cell as text for a format that writes numbers to `digits` digits and booleans as yes/no words.
std::string cell_text(const nlohmann::json& v, CellKind kind, int digits, const char* yes, const char* no);

}  // namespace shpb::runner
