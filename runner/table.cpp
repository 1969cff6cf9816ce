// runner/table: see table.hpp.
#include "runner/table.hpp"

#include <cmath>
#include <cstdio>
#include <map>
#include <stdexcept>

namespace shpb::runner {

using nlohmann::json;

namespace {

json jnum(const std::optional<double>& v) { return v && std::isfinite(*v) ? json(*v) : json(); }
json label_of(const TableRow& r, const char* key) { return r.labels.value(key, json()); }

Stat stat_of(const std::vector<double>& xs) {
  Stat s;
  s.n = static_cast<int>(xs.size());
  if (xs.empty()) return s;
  double sum = 0;
  for (double x : xs) sum += x;
  const double mean = sum / static_cast<double>(xs.size());
  s.mean = mean;
  if (xs.size() > 1) {
    double ss = 0;
    for (double x : xs) ss += (x - mean) * (x - mean);
    s.std = std::sqrt(ss / static_cast<double>(xs.size() - 1));
  }
  return s;
}

// The summary's group size: a column of the summary only.
const Column& count_column() {
  static const Column n{"n", "n", "", "$n$", CellKind::exact, nullptr, nullptr};
  return n;
}

// How many of a group's done runs are lower bounds (their stress peak was set by the pulse or the window).
const Column& bound_count_column() {
  static const Column n{"n_lower_bound", "n lower bound", "", "$n_{\\geq}$", CellKind::exact, nullptr, nullptr};
  return n;
}

}  // namespace

const std::vector<Column>& run_columns() {
  using R = const TableRow&;
  using K = CellKind;
  static const std::vector<Column> cols = {
      {"run", "run", "", "", K::exact, [](R r) { return json(r.run_id); }},
      {"wave", "wave", "", "", K::text, [](R r) { return label_of(r, "wave"); }},
      {"beta_n", "beta'_n", "", "$\\beta'_n$", K::exact, [](R r) { return label_of(r, "beta_n"); }},
      {"beta_s", "beta'_s", "", "$\\beta'_s$", K::exact, [](R r) { return label_of(r, "beta_s"); }},
      {"seed", "seed", "", "", K::exact, [](R r) { return label_of(r, "seed"); }},
      {"dynamic_strength_MPa", "dynamic strength", "MPa", "$\\sigma_d$", K::measure,
       [](R r) { return jnum(r.dynamic_strength_MPa); }, &SummaryRow::dynamic_strength},
      {"static_strength_MPa", "static strength", "MPa", "$\\sigma_s$", K::measure,
       [](R r) { return jnum(r.static_strength_MPa); }, &SummaryRow::static_strength},
      {"strain_rate_1_per_s", "strain rate 1", "1/s", "$\\dot\\varepsilon_1$", K::measure,
       [](R r) { return jnum(r.strain_rate_1); }, &SummaryRow::rate1},
      {"strain_rate_2_per_s", "strain rate 2", "1/s", "$\\dot\\varepsilon_2$", K::measure,
       [](R r) { return jnum(r.strain_rate_2); }, &SummaryRow::rate2},
      {"strain_rate_3_per_s", "strain rate 3", "1/s", "$\\dot\\varepsilon_3$", K::measure,
       [](R r) { return jnum(r.strain_rate_3); }, &SummaryRow::rate3},
      {"loading_rate_GPa_per_s", "loading rate", "GPa/s", "$\\dot\\sigma$", K::measure,
       [](R r) { return jnum(r.loading_rate_GPa_per_s); }, &SummaryRow::loading_rate},
      {"DIF", "DIF", "", "", K::measure, [](R r) { return jnum(dif_of(r)); }, &SummaryRow::dif},
      {"dif_is_lower_bound", "DIF is a lower bound", "", "DIF $\\geq$", K::flag,
       [](R r) { return r.state == "done" && r.dif_lower_bound ? json(*r.dif_lower_bound) : json(); }},
      {"equilibrium_error", "equilibrium error", "", "equil.\\ error", K::measure,
       [](R r) { return jnum(r.equilibrium_error); }},
      {"equilibrium_ok", "equilibrium ok", "", "equil.\\ ok", K::flag,
       [](R r) { return r.equilibrium_ok ? json(*r.equilibrium_ok) : json(); }},
      {"run_time_s", "run time", "s", "", K::measure, [](R r) { return jnum(r.wall_s); }},
      {"energy_error", "energy error", "", "", K::measure, [](R r) { return jnum(r.energy_error); }},
      {"state", "state", "", "", K::text, [](R r) { return json(r.state); }},
  };
  return cols;
}

const Column& column(const std::string& key) {
  for (const auto& c : run_columns())
    if (c.key == key) return c;
  throw std::out_of_range("no DIF table column '" + key + "'");
}

std::optional<double> dif_of(const TableRow& r) {
  if (r.state != "done" || !r.dynamic_strength_MPa || !r.static_strength_MPa || !(*r.static_strength_MPa > 0))
    return std::nullopt;
  return *r.dynamic_strength_MPa / *r.static_strength_MPa;
}

std::vector<SummaryRow> summarize(const std::vector<TableRow>& rows) {
  std::vector<const Column*> summarized;
  for (const auto& c : run_columns())
    if (c.stat) summarized.push_back(&c);
  struct Acc {
    SummaryRow row;
    std::vector<std::vector<double>> values;  // per summarized column
  };
  std::vector<Acc> groups;
  std::map<std::string, size_t> index;
  for (const auto& r : rows) {
    const json key = {label_of(r, "wave"), label_of(r, "beta_n"), label_of(r, "beta_s")};
    auto [it, inserted] = index.try_emplace(key.dump(), groups.size());
    if (inserted) {
      groups.push_back({{}, std::vector<std::vector<double>>(summarized.size())});
      groups.back().row.wave = key[0];
      groups.back().row.beta_n = key[1];
      groups.back().row.beta_s = key[2];
    }
    Acc& a = groups[it->second];
    if (r.state != "done") continue;
    ++a.row.n;
    if (r.dif_lower_bound.value_or(false)) ++a.row.n_lower_bound;
    for (size_t i = 0; i < summarized.size(); ++i) {
      const json v = summarized[i]->value(r);  // null when absent or non-finite
      if (v.is_number()) a.values[i].push_back(v.get<double>());
    }
  }
  std::vector<SummaryRow> out;
  for (auto& a : groups) {
    for (size_t i = 0; i < summarized.size(); ++i) a.row.*(summarized[i]->stat) = stat_of(a.values[i]);
    out.push_back(a.row);
  }
  return out;
}

bool has_repeats(const std::vector<SummaryRow>& summary) {
  for (const auto& s : summary)
    if (s.n > 1) return true;
  return false;
}

Grid run_grid(const Table& table) {
  Grid g;
  for (const auto& c : run_columns()) g.columns.push_back({&c});
  for (const auto& r : table.rows) {
    std::vector<json> cells;
    for (const auto& c : run_columns()) cells.push_back(c.value(r));
    g.rows.push_back(std::move(cells));
  }
  return g;
}

Grid summary_grid(const Table& table) {
  Grid g;
  g.columns = {{&column("wave")}, {&column("beta_n")}, {&column("beta_s")}, {&count_column()}, {&bound_count_column()}};
  for (const auto& c : run_columns())
    if (c.stat) {
      g.columns.push_back({&c, Statistic::mean});
      g.columns.push_back({&c, Statistic::std});
    }
  for (const auto& s : summarize(table.rows)) {
    std::vector<json> cells = {s.wave, s.beta_n, s.beta_s, s.n, s.n_lower_bound};
    for (const auto& c : run_columns())
      if (c.stat) {
        cells.push_back(jnum((s.*c.stat).mean));
        cells.push_back(jnum((s.*c.stat).std));
      }
    g.rows.push_back(std::move(cells));
  }
  return g;
}

std::string number_text(const std::optional<double>& v, int digits) {
  if (!v || !std::isfinite(*v)) return "";
  char buf[64];
  std::snprintf(buf, sizeof buf, "%.*g", digits, *v);
  return buf;
}

std::string label_text(const json& v) {
  if (v.is_null()) return "";
  if (v.is_string()) return v.get<std::string>();
  if (v.is_number()) {
    const double d = v.get<double>();
    if (std::abs(d) < 1e15 && d == std::floor(d)) {
      char buf[32];
      std::snprintf(buf, sizeof buf, "%.0f", d);
      return buf;
    }
    return number_text(d, 6);
  }
  return v.dump();
}

std::string cell_text(const json& v, CellKind kind, int digits, const char* yes, const char* no) {
  switch (kind) {
    case CellKind::text:
    case CellKind::exact:
      return label_text(v);
    case CellKind::measure:
      return v.is_number() ? number_text(v.get<double>(), digits) : std::string();
    case CellKind::flag:
      return v.is_boolean() ? std::string(v.get<bool>() ? yes : no) : std::string();
  }
  return "";
}

}  // namespace shpb::runner
