// runner/aggregate: see aggregate.hpp.
#include "runner/aggregate.hpp"

#include <fcntl.h>
#include <spawn.h>
#include <sys/wait.h>
#include <unistd.h>

#include <cmath>
#include <cstdio>
#include <fstream>
#include <algorithm>
#include <array>
#include <functional>
#include <map>
#include <sstream>

extern char** environ;

namespace shpb::runner {

using nlohmann::json;
namespace fs = std::filesystem;

std::optional<Format> parse_format(const std::string& name) {
  if (name == "csv") return Format::csv;
  if (name == "md" || name == "markdown") return Format::md;
  if (name == "tex" || name == "latex") return Format::tex;
  if (name == "json") return Format::json;
  if (name == "svg") return Format::svg;
  return std::nullopt;
}

std::optional<double> dif_of(const TableRow& r) {
  if (r.state != "done" || !r.dynamic_strength_MPa || !r.static_strength_MPa || !(*r.static_strength_MPa > 0))
    return std::nullopt;
  return *r.dynamic_strength_MPa / *r.static_strength_MPa;
}

namespace {

std::string num(const std::optional<double>& v, int digits) {
  if (!v || !std::isfinite(*v)) return "";
  char buf[64];
  std::snprintf(buf, sizeof buf, "%.*g", digits, *v);
  return buf;
}

std::string label(const json& v) {
  if (v.is_null()) return "";
  if (v.is_string()) return v.get<std::string>();
  if (v.is_number()) {
    const double d = v.get<double>();
    if (std::abs(d) < 1e15 && d == std::floor(d)) {
      char buf[32];
      std::snprintf(buf, sizeof buf, "%.0f", d);
      return buf;
    }
    return num(d, 6);
  }
  return v.dump();
}

json jnum(const std::optional<double>& v) { return v && std::isfinite(*v) ? json(*v) : json(); }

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

// One column of the per-run table: names per format and a cell renderer.
struct Column {
  const char* csv;
  const char* md;
  const char* tex;
  std::function<std::string(const TableRow&, int digits)> cell;
  std::function<json(const TableRow&)> value;
};

const std::vector<Column>& run_columns() {
  using R = const TableRow&;
  static const std::vector<Column> cols = {
      {"run", "run", "run", [](R r, int) { return std::to_string(r.run_id); }, [](R r) { return json(r.run_id); }},
      {"wave", "wave", "wave", [](R r, int) { return label(r.labels.value("wave", json())); },
       [](R r) { return r.labels.value("wave", json()); }},
      {"beta_n", "beta'_n", "$\\beta'_n$", [](R r, int) { return label(r.labels.value("beta_n", json())); },
       [](R r) { return r.labels.value("beta_n", json()); }},
      {"beta_s", "beta'_s", "$\\beta'_s$", [](R r, int) { return label(r.labels.value("beta_s", json())); },
       [](R r) { return r.labels.value("beta_s", json()); }},
      {"seed", "seed", "seed", [](R r, int) { return label(r.labels.value("seed", json())); },
       [](R r) { return r.labels.value("seed", json()); }},
      {"dynamic_strength_MPa", "dynamic strength (MPa)", "$\\sigma_d$ (MPa)",
       [](R r, int d) { return num(r.dynamic_strength_MPa, d); }, [](R r) { return jnum(r.dynamic_strength_MPa); }},
      {"static_strength_MPa", "static strength (MPa)", "$\\sigma_s$ (MPa)",
       [](R r, int d) { return num(r.static_strength_MPa, d); }, [](R r) { return jnum(r.static_strength_MPa); }},
      {"strain_rate_1_per_s", "strain rate 1 (1/s)", "$\\dot\\varepsilon_1$ (1/s)",
       [](R r, int d) { return num(r.strain_rate_1, d); }, [](R r) { return jnum(r.strain_rate_1); }},
      {"strain_rate_2_per_s", "strain rate 2 (1/s)", "$\\dot\\varepsilon_2$ (1/s)",
       [](R r, int d) { return num(r.strain_rate_2, d); }, [](R r) { return jnum(r.strain_rate_2); }},
      {"strain_rate_3_per_s", "strain rate 3 (1/s)", "$\\dot\\varepsilon_3$ (1/s)",
       [](R r, int d) { return num(r.strain_rate_3, d); }, [](R r) { return jnum(r.strain_rate_3); }},
      {"loading_rate_GPa_per_s", "loading rate (GPa/s)", "$\\dot\\sigma$ (GPa/s)",
       [](R r, int d) { return num(r.loading_rate_GPa_per_s, d); }, [](R r) { return jnum(r.loading_rate_GPa_per_s); }},
      {"DIF", "DIF", "DIF", [](R r, int d) { return num(dif_of(r), d); }, [](R r) { return jnum(dif_of(r)); }},
      {"equilibrium_error", "equilibrium error", "equil.\\ error",
       [](R r, int d) { return num(r.equilibrium_error, d); }, [](R r) { return jnum(r.equilibrium_error); }},
      {"equilibrium_ok", "equilibrium ok", "equil.\\ ok",
       [](R r, int) { return r.equilibrium_ok ? std::string(*r.equilibrium_ok ? "yes" : "no") : std::string(); },
       [](R r) { return r.equilibrium_ok ? json(*r.equilibrium_ok) : json(); }},
      {"run_time_s", "run time (s)", "run time (s)", [](R r, int d) { return num(r.wall_s, d); },
       [](R r) { return jnum(r.wall_s); }},
      {"energy_error", "energy error", "energy error", [](R r, int d) { return num(r.energy_error, d); },
       [](R r) { return jnum(r.energy_error); }},
      {"state", "state", "state", [](R r, int) { return r.state; }, [](R r) { return json(r.state); }},
  };
  return cols;
}

struct SummaryColumns {
  std::vector<std::string> csv, md, tex;
};

// Summary rows as string cells; `digits` for numbers.
std::vector<std::vector<std::string>> summary_cells(const std::vector<SummaryRow>& s, int digits) {
  std::vector<std::vector<std::string>> out;
  for (const auto& r : s) {
    std::vector<std::string> row = {label(r.wave), label(r.beta_n), label(r.beta_s), std::to_string(r.n)};
    for (const Stat* st : {&r.dynamic_strength, &r.static_strength, &r.rate1, &r.rate2, &r.rate3, &r.loading_rate, &r.dif}) {
      row.push_back(num(st->mean, digits));
      row.push_back(num(st->std, digits));
    }
    out.push_back(std::move(row));
  }
  return out;
}

const SummaryColumns& summary_columns() {
  static const SummaryColumns c = [] {
    SummaryColumns s;
    s.csv = {"wave", "beta_n", "beta_s", "n"};
    s.md = {"wave", "beta'_n", "beta'_s", "n"};
    s.tex = {"wave", "$\\beta'_n$", "$\\beta'_s$", "$n$"};
    const std::vector<std::array<std::string, 3>> q = {
        {"dynamic_strength_MPa", "dynamic strength (MPa)", "$\\sigma_d$ (MPa)"},
        {"static_strength_MPa", "static strength (MPa)", "$\\sigma_s$ (MPa)"},
        {"strain_rate_1_per_s", "strain rate 1 (1/s)", "$\\dot\\varepsilon_1$ (1/s)"},
        {"strain_rate_2_per_s", "strain rate 2 (1/s)", "$\\dot\\varepsilon_2$ (1/s)"},
        {"strain_rate_3_per_s", "strain rate 3 (1/s)", "$\\dot\\varepsilon_3$ (1/s)"},
        {"loading_rate_GPa_per_s", "loading rate (GPa/s)", "$\\dot\\sigma$ (GPa/s)"},
        {"DIF", "DIF", "DIF"}};
    for (const auto& [csv, md, tex] : q) {
      s.csv.push_back(csv + "_mean");
      s.csv.push_back(csv + "_std");
      s.md.push_back(md + " mean");
      s.md.push_back(md + " std");
      s.tex.push_back(tex + " mean");
      s.tex.push_back(tex + " s.d.");
    }
    return s;
  }();
  return c;
}

std::string csv_field(const std::string& s) {
  if (s.find_first_of(",\"\n") == std::string::npos) return s;
  std::string out = "\"";
  for (char c : s) out += c == '"' ? std::string("\"\"") : std::string(1, c);
  return out + "\"";
}

std::string tex_escape(const std::string& s) {
  std::string out;
  for (char c : s) {
    if (c == '_' || c == '&' || c == '%' || c == '#' || c == '$') out += '\\';
    out += c;
  }
  return out;
}

std::string render_grid(Format f, const std::vector<std::string>& head, const std::vector<std::vector<std::string>>& body,
                        const std::vector<bool>& numeric) {
  std::ostringstream o;
  if (f == Format::csv) {
    for (size_t i = 0; i < head.size(); ++i) o << (i ? "," : "") << csv_field(head[i]);
    o << "\n";
    for (const auto& row : body) {
      for (size_t i = 0; i < row.size(); ++i) o << (i ? "," : "") << csv_field(row[i]);
      o << "\n";
    }
  } else if (f == Format::md) {
    o << "|";
    for (const auto& h : head) o << " " << h << " |";
    o << "\n|";
    for (size_t i = 0; i < head.size(); ++i) o << (numeric[i] ? " ---: |" : " --- |");
    o << "\n";
    for (const auto& row : body) {
      o << "|";
      for (const auto& c : row) o << " " << c << " |";
      o << "\n";
    }
  } else {  // tex, booktabs, no vertical rules
    o << "\\begin{tabular}{";
    for (bool n : numeric) o << (n ? "r" : "l");
    o << "}\n\\toprule\n";
    for (size_t i = 0; i < head.size(); ++i) o << (i ? " & " : "") << head[i];
    o << " \\\\\n\\midrule\n";
    for (const auto& row : body) {
      for (size_t i = 0; i < row.size(); ++i) o << (i ? " & " : "") << (row[i].empty() ? "--" : tex_escape(row[i]));
      o << " \\\\\n";
    }
    o << "\\bottomrule\n\\end{tabular}\n";
  }
  return o.str();
}

json summary_json(const std::vector<SummaryRow>& s) {
  json out = json::array();
  const auto st = [](const Stat& x) { return json{{"mean", jnum(x.mean)}, {"std", jnum(x.std)}, {"n", x.n}}; };
  for (const auto& r : s)
    out.push_back({{"wave", r.wave}, {"beta_n", r.beta_n}, {"beta_s", r.beta_s}, {"n", r.n},
                   {"dynamic_strength_MPa", st(r.dynamic_strength)}, {"static_strength_MPa", st(r.static_strength)},
                   {"strain_rate_1_per_s", st(r.rate1)}, {"strain_rate_2_per_s", st(r.rate2)},
                   {"strain_rate_3_per_s", st(r.rate3)}, {"loading_rate_GPa_per_s", st(r.loading_rate)},
                   {"DIF", st(r.dif)}});
  return out;
}

}  // namespace

std::vector<SummaryRow> summarize(const std::vector<TableRow>& rows) {
  struct Acc {
    SummaryRow row;
    std::vector<double> v[7];
  };
  std::vector<Acc> groups;
  std::map<std::string, size_t> index;
  for (const auto& r : rows) {
    const json key = {r.labels.value("wave", json()), r.labels.value("beta_n", json()), r.labels.value("beta_s", json())};
    auto [it, inserted] = index.try_emplace(key.dump(), groups.size());
    if (inserted) {
      groups.emplace_back();
      groups.back().row.wave = key[0];
      groups.back().row.beta_n = key[1];
      groups.back().row.beta_s = key[2];
    }
    Acc& a = groups[it->second];
    if (r.state != "done") continue;
    ++a.row.n;
    const std::optional<double> vals[7] = {r.dynamic_strength_MPa, r.static_strength_MPa, r.strain_rate_1, r.strain_rate_2,
                                           r.strain_rate_3, r.loading_rate_GPa_per_s, dif_of(r)};
    for (int i = 0; i < 7; ++i)
      if (vals[i] && std::isfinite(*vals[i])) a.v[i].push_back(*vals[i]);
  }
  std::vector<SummaryRow> out;
  for (auto& a : groups) {
    a.row.dynamic_strength = stat_of(a.v[0]);
    a.row.static_strength = stat_of(a.v[1]);
    a.row.rate1 = stat_of(a.v[2]);
    a.row.rate2 = stat_of(a.v[3]);
    a.row.rate3 = stat_of(a.v[4]);
    a.row.loading_rate = stat_of(a.v[5]);
    a.row.dif = stat_of(a.v[6]);
    out.push_back(a.row);
  }
  return out;
}

bool has_repeats(const std::vector<SummaryRow>& summary) {
  for (const auto& s : summary)
    if (s.n > 1) return true;
  return false;
}

std::string render_table(const std::vector<TableRow>& rows, Format format, bool summary, int64_t study_id) {
  if (format == Format::svg) return render_svg(rows);
  if (format == Format::json) {
    json runs = json::array();
    for (const auto& r : rows) {
      json j = json::object();
      for (const auto& c : run_columns()) j[c.csv] = c.value(r);
      j["error"] = r.error.empty() ? json() : json(r.error);
      runs.push_back(j);
    }
    json cols = json::array();
    for (const auto& c : run_columns()) cols.push_back(c.csv);
    return json{{"study", study_id}, {"columns", cols}, {"runs", runs}, {"summary", summary_json(summarize(rows))}}.dump(2) + "\n";
  }
  const int digits = format == Format::csv ? 6 : 4;
  if (summary) {
    const auto& sc = summary_columns();
    const auto& head = format == Format::csv ? sc.csv : format == Format::md ? sc.md : sc.tex;
    std::vector<bool> numeric(head.size(), true);
    numeric[0] = false;
    return render_grid(format, head, summary_cells(summarize(rows), digits), numeric);
  }
  std::vector<std::string> head;
  std::vector<bool> numeric;
  for (const auto& c : run_columns()) {
    head.push_back(format == Format::csv ? c.csv : format == Format::md ? c.md : c.tex);
    const std::string n = c.csv;
    numeric.push_back(n != "wave" && n != "state" && n != "equilibrium_ok");
  }
  std::vector<std::vector<std::string>> body;
  for (const auto& r : rows) {
    std::vector<std::string> cells;
    for (const auto& c : run_columns()) cells.push_back(c.cell(r, digits));
    if (format == Format::csv && cells[13] != "") cells[13] = *r.equilibrium_ok ? "true" : "false";
    body.push_back(std::move(cells));
  }
  return render_grid(format, head, body, numeric);
}

std::string render_svg(const std::vector<TableRow>& rows, int rate_method, const std::string& title) {
  // Group plottable runs (done, DIF known, positive rate) by (wave, beta'_n, beta'_s).
  std::vector<std::pair<std::string, std::vector<std::pair<double, double>>>> series;
  std::map<std::string, size_t> index;
  for (const auto& r : rows) {
    const auto dif = dif_of(r);
    const auto rate = rate_method == 1 ? r.strain_rate_1 : rate_method == 3 ? r.strain_rate_3 : r.strain_rate_2;
    if (!dif || !rate || !(*rate > 0)) continue;
    const std::string name = label(r.labels.value("wave", json())) + " beta'=(" + label(r.labels.value("beta_n", json())) +
                             ", " + label(r.labels.value("beta_s", json())) + ")";
    auto [it, inserted] = index.try_emplace(name, series.size());
    if (inserted) series.push_back({name, {}});
    series[it->second].second.emplace_back(*rate, *dif);
  }
  if (series.empty()) throw std::runtime_error("no run has both a DIF and a positive strain rate yet: nothing to plot");

  char tmpl[] = "/tmp/shpb-plot-XXXXXX";
  if (!mkdtemp(tmpl)) throw std::runtime_error("cannot create a temporary folder for gnuplot");
  const fs::path dir = tmpl;
  {
    std::ofstream data(dir / "dif.dat");
    for (auto& [name, pts] : series) {
      std::sort(pts.begin(), pts.end());
      for (const auto& [x, y] : pts) data << num(x, 10) << " " << num(y, 10) << "\n";
      data << "\n\n";
    }
    std::ofstream gp(dir / "plot.gp");
    gp << "set terminal svg size 800,560 dynamic font 'Helvetica,12'\n"
       << "set output '" << (dir / "dif.svg").string() << "'\n"
       << "set logscale x\nset grid\nset key outside right top\n"
       << "set xlabel 'strain rate (method " << rate_method << ") [1/s]'\nset ylabel 'DIF [-]'\n";
    if (!title.empty()) gp << "set title \"" << title << "\" noenhanced\n";
    gp << "plot ";
    for (size_t i = 0; i < series.size(); ++i) {
      std::string t = series[i].first;
      for (auto& c : t)
        if (c == '"') c = '\'';
      gp << (i ? ", \\\n     " : "") << "'" << (dir / "dif.dat").string() << "' index " << i
         << " using 1:2 with linespoints pt " << (5 + 2 * (i % 4)) << " title \"" << t << "\" noenhanced";
    }
    gp << "\n";
  }
  const std::string script = (dir / "plot.gp").string();
  std::vector<char*> argv = {const_cast<char*>("gnuplot"), const_cast<char*>(script.c_str()), nullptr};
  pid_t pid = 0;
  posix_spawn_file_actions_t actions;
  posix_spawn_file_actions_init(&actions);
  posix_spawn_file_actions_addopen(&actions, 2, (dir / "gnuplot.err").c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0644);
  const int rc = posix_spawnp(&pid, "gnuplot", &actions, nullptr, argv.data(), environ);
  posix_spawn_file_actions_destroy(&actions);
  std::error_code ec;
  if (rc != 0) {
    fs::remove_all(dir, ec);
    throw std::runtime_error("gnuplot not found on PATH: the SVG figure needs it (Debian: apt install gnuplot-nox)");
  }
  int status = 0;
  waitpid(pid, &status, 0);
  std::ifstream in(dir / "dif.svg");
  std::stringstream ss;
  ss << in.rdbuf();
  if (!WIFEXITED(status) || WEXITSTATUS(status) != 0 || ss.str().empty()) {
    std::ifstream e(dir / "gnuplot.err");
    std::stringstream es;
    es << e.rdbuf();
    fs::remove_all(dir, ec);
    const int code = WIFEXITED(status) ? WEXITSTATUS(status) : -1;
    throw std::runtime_error(code == 127 ? "gnuplot not found on PATH: the SVG figure needs it (apt install gnuplot-nox)"
                                         : "gnuplot failed: " + es.str());
  }
  fs::remove_all(dir, ec);
  return ss.str();
}

}  // namespace shpb::runner
