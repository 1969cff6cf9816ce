// `shpb convergence`: one scene at several resolutions (particle size scale, time-step factor), as
// error against run time (docs/results.md). A particle size scale s multiplies the scene's
// specimen.resolution_scale (radii x s; kn, ks x s; nb, sb x s^2; beta' x 1/s: the macroscopic
// properties stay those of the base scene, see scene.hpp). Errors are relative to the finest level
// (smallest s, then smallest dt factor) of the same rate law. SHPB scenes of the paper's bond run
// once per rate velocity (--rate-velocities, default both: filtered and instantaneous,
// docs/model.md "The rate velocity"). Its flags: declare_convergence (api/cli.hpp).
#include <chrono>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <iomanip>
#include <limits>
#include <map>
#include <sstream>

#include <nlohmann/json.hpp>

#include "api/cli.hpp"
#include "api/cli_flags.hpp"
#include "runner/gnuplot_quote.hpp"
#include "solver/io/result_keys.hpp"
#include "runner/bounded_json.hpp"
#include "solver/run_scene.hpp"
#include "solver/io/scene_json.hpp"

namespace shpb::api {

namespace {

using nlohmann::json;

// The scene at particle size scale s (on top of its own resolution_scale) and time-step factor f.
json scaled_scene(const json& resolved, double s, double f) {
  json j = resolved;
  j["specimen"]["resolution_scale"] = resolved["specimen"]["resolution_scale"].get<double>() * s;
  j["solver"]["dt_safety"] = resolved["solver"]["dt_safety"].get<double>() * f;
  return j;
}

// The scene with another rate velocity: the keys of another law (the filter's) go with that law.
json with_rate_velocity(const json& scene, const std::string& rate_velocity) {
  json j = scene;
  j["contact"]["rate_velocity"] = rate_velocity;
  const solver::LawStyle* chosen = nullptr;
  for (const solver::RateVelocityChoice& rv : solver::rate_velocity_choices())
    if (rate_velocity == rv.name) chosen = solver::find_law(rv.law);
  for (const solver::LawStyle* law : solver::law_table())
    if (law != chosen)
      for (const solver::LawKey& key : law->keys) {
        bool shared = false;
        for (const solver::LawKey& own : chosen ? chosen->keys : std::vector<solver::LawKey>{})
          shared |= own.name == key.name;
        if (!shared) j["contact"].erase(key.name);
      }
  return solver::resolve_scene(j);
}

using runner::gp_quote;

const char* kQuantities[] = {"strength_MPa", "strain_rate_1_per_s", "strain_rate_2_per_s", "strain_rate_3_per_s",
                             "DIF"};

}  // namespace

void declare_convergence(CLI::App& app, ConvergenceFlags& f) {
  app.add_option("SCENE", f.scene, "scene file (JSON)")->required();
  add_number_list(app, "--scales", f.scales, std::numeric_limits<double>::infinity(), "",
                  "particle size scales s (specimen.resolution_scale x s)")
      ->default_str("2,1.5,1");
  add_number_list(app, "--dt-factors", f.dt_factors, 1.0, "would exceed the stable step",
                  "time-step factors (solver.dt_safety x f), each <= 1")
      ->default_str("1");
  std::string all;  // the names of solver/laws/law_table.cpp, every one by default
  f.rate_velocities.clear();
  for (const solver::RateVelocityChoice& rv : solver::rate_velocity_choices()) {
    f.rate_velocities.emplace_back(rv.name);
    all += (all.empty() ? "" : ",") + std::string(rv.name);
  }
  app.add_option("--rate-velocities", f.rate_velocities,
                 "contact.rate_velocity of each series (SHPB scenes of the paper's bond)")
      ->delimiter(',')
      ->check(one_of(f.rate_velocities))
      ->default_str(all);
  app.add_option("--out", f.out, "folder of the table and the figure")->type_name("DIR")->capture_default_str();
  app.add_option("--packing-cache", f.packing_cache, "folder of packings shared between runs")->type_name("DIR");
  app.add_flag("--json", f.json, "print the rows as JSON instead of the Markdown table");
  add_seeds(app, f.seeds,
            "packing seeds run at every level: the quantities are seed means, with their "
            "standard errors (QUANTITY_se) and the static reference per seed");
  app.footer(
      "Runs the scene at each particle size scale and time-step factor and writes DIR/convergence.csv,\n"
      "DIR/convergence.md and DIR/convergence.svg: particles, steps, run time and the quantities of\n"
      "interest with their error relative to the finest level.");
}

int cmd_convergence(const ConvergenceFlags& flags, std::ostream& out, std::ostream& err) {
  const std::string out_dir = flags.out, cache = flags.packing_cache;
  const bool as_json = flags.json;
  const std::string scene_file = flags.scene;
  const std::vector<double>& scales = flags.scales;
  const std::vector<double>& factors = flags.dt_factors;
  json base;
  try {
    base = solver::resolve_scene(read_json_file(scene_file), scene_file_access(scene_file));
  } catch (const UsageError& e) {
    err << "shpb convergence: " << e.what() << "\n";
    return 2;
  } catch (const std::exception& e) {
    err << "shpb convergence: " << scene_file << ": " << e.what() << "\n";
    return 2;
  }
  const bool shpb = base["type"].get<std::string>().rfind("shpb_", 0) == 0;
  // One series per rate velocity for the paper's bond in an SHPB scene; else the scene's own law.
  std::vector<std::string> laws = {base["contact"].value("rate_velocity", std::string())};
  if (shpb && !laws[0].empty()) laws = flags.rate_velocities;
  std::filesystem::create_directories(out_dir);

  json rows = json::array();
  std::map<std::string, std::pair<double, double>> static_runs;  // static scene -> (strength MPa, wall s)
  for (const std::string& law : laws)
    for (double s : scales)
      for (double f : factors) {
        const json level = scaled_scene(law.empty() ? base : with_rate_velocity(base, law), s, f);
        std::vector<int> seeds = flags.seeds;
        if (seeds.empty()) seeds.push_back(level["specimen"].value("seed", 1));
        json row = {{"rate_velocity", law.empty() ? "-" : law},
                    {"scale", s},
                    {"dt_factor", f},
                    {"seeds", static_cast<int>(seeds.size())}};
        std::map<std::string, std::vector<double>> per_seed;  // quantity -> value per seed
        double wall = 0, static_wall = 0;
        if (shpb) row["lower_bounds"] = 0;  // seeds whose DIF is only a lower bound (dif_is_lower_bound)
        for (int seed : seeds) {
          json scene = level;
          scene["specimen"]["seed"] = seed;
          solver::RunOptions options;
          options.packing_cache = cache;
          const auto t0 = std::chrono::steady_clock::now();
          double static_MPa = std::nan("");
          if (shpb) {
            // The DIF denominator: the static test of the same packing at the scene's own step (the
            // quasi-static strength does not depend on it), run once per scale and seed and shared by the laws.
            json ref_base = scaled_scene(base, s, 1.0);
            ref_base["specimen"]["seed"] = seed;
            const json ref_scene = solver::static_reference_scene(ref_base);
            const std::string key = ref_scene.dump();
            if (!static_runs.count(key)) {
              const json ref = solver::run_scene(ref_scene, options);
              static_runs[key] = {ref["peak_stress_MPa"].get<double>(), ref["wall_s"].get<double>()};
              static_wall += ref["wall_s"].get<double>();
            }
            static_MPa = static_runs[key].first;
          }
          options.static_strength_MPa = static_MPa;
          const json r = solver::run_scene(scene, options);
          row["particles"] = r["particles"];
          row["steps"] = r["steps"];
          row["dt_s"] = r["dt_s"];
          wall += std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
          per_seed["energy_error"].push_back(r["energy_error"].get<double>());
          per_seed["strength_MPa"].push_back(
              (shpb ? r[solver::result_keys::kDynamicStrength] : r[solver::result_keys::kPeakStress]).get<double>());
          if (shpb) {
            for (const char* q : {"strain_rate_1_per_s", "strain_rate_2_per_s", "strain_rate_3_per_s", "DIF"})
              if (r.contains(q) && r[q].is_number()) per_seed[q].push_back(r[q].get<double>());
            if (r.value("dif_is_lower_bound", false)) row["lower_bounds"] = row["lower_bounds"].get<int>() + 1;
          }
        }
        row["wall_s"] = wall;
        if (static_wall > 0) row["static_wall_s"] = static_wall;
        // Seed means, and with several seeds their standard errors (sample sd / sqrt(n)).
        for (const auto& [q, v] : per_seed) {
          double m = 0;
          for (double x : v) m += x;
          m /= static_cast<double>(v.size());
          row[q] = m;
          if (v.size() > 1) {
            double ss = 0;
            for (double x : v) ss += (x - m) * (x - m);
            row[q + "_se"] = std::sqrt(ss / static_cast<double>(v.size() - 1) / static_cast<double>(v.size()));
          }
          if (seeds.size() > 1) row[q + "_seeds"] = v;
        }
        rows.push_back(row);
        err << "convergence: " << row["rate_velocity"].get<std::string>() << " scale " << s << " dt factor " << f
            << ": " << row["particles"] << " particles, " << std::fixed << std::setprecision(1)
            << row["wall_s"].get<double>() << " s\n";
      }
  // Reference: the finest level (smallest scale, then smallest dt factor) of the same law.
  for (const std::string& law : laws) {
    const std::string name = law.empty() ? "-" : law;
    std::size_t ref = rows.size();
    const auto key = [&](std::size_t i) {
      return std::make_pair(rows[i]["scale"].get<double>(), rows[i]["dt_factor"].get<double>());
    };
    for (std::size_t k = 0; k < rows.size(); ++k)
      if (rows[k]["rate_velocity"] == name && (ref == rows.size() || key(k) < key(ref))) ref = k;
    for (auto& row : rows)
      if (row["rate_velocity"] == name)
        for (const char* q : kQuantities)
          if (row.contains(q) && rows[ref].contains(q)) {
            const double v = row[q].get<double>(), v0 = rows[ref][q].get<double>();
            row[std::string(q) + "_error"] = v0 != 0.0 ? std::abs(v - v0) / std::abs(v0) : 0.0;
          }
  }

  // Table files.
  std::vector<std::string> cols = {"rate_velocity", "scale",        "dt_factor",    "particles",         "steps",
                                   "wall_s",        "energy_error", "strength_MPa", "strength_MPa_error"};
  const bool seeded = flags.seeds.size() > 1;
  if (seeded) cols.insert(cols.begin() + 3, "seeds"), cols.push_back("strength_MPa_se");
  if (shpb)
    for (const char* q : {"strain_rate_1_per_s", "strain_rate_1_per_s_error", "strain_rate_2_per_s",
                          "strain_rate_3_per_s", "DIF", "DIF_error"})
      cols.push_back(q);
  if (shpb && seeded) cols.push_back("DIF_se");
  if (shpb) cols.push_back("lower_bounds");
  std::ofstream csv(out_dir + "/convergence.csv"), md(out_dir + "/convergence.md");
  for (std::size_t c = 0; c < cols.size(); ++c) csv << (c ? "," : "") << cols[c];
  csv << "\n";
  md << "|";
  for (const auto& c : cols) md << " " << c << " |";
  md << "\n|";
  for (std::size_t c = 0; c < cols.size(); ++c) md << "---|";
  md << "\n";
  for (const auto& row : rows) {
    md << "|";
    for (std::size_t c = 0; c < cols.size(); ++c) {
      std::ostringstream cell;
      if (row.contains(cols[c]) && row[cols[c]].is_string()) cell << row[cols[c]].get<std::string>();
      else if (row.contains(cols[c])) cell << std::setprecision(4) << row[cols[c]].get<double>();
      csv << (c ? "," : "") << cell.str();
      md << " " << cell.str() << " |";
    }
    csv << "\n";
    md << "\n";
  }
  csv.close();
  md.close();
  // Figure: strength error against run time (log-log), one series per rate law, drawn by gnuplot.
  {
    std::ofstream gp(out_dir + "/convergence.gp");
    gp << "set terminal svg size 640,480\nset output " << gp_quote(out_dir + "/convergence.svg") << "\n"
       << "set logscale xy\nset xlabel 'run time (s)'\nset ylabel 'strength error relative to the finest level'\n"
       << "set grid\nset key top right\nplot";
    for (std::size_t l = 0; l < laws.size(); ++l) {
      const std::string name = laws[l].empty() ? "-" : laws[l];
      const std::string dat = out_dir + "/convergence-" + std::to_string(l) + ".dat";
      std::ofstream d(dat);
      for (const auto& row : rows)
        if (row["rate_velocity"] == name && row["strength_MPa_error"].get<double>() > 0.0)
          d << row["wall_s"].get<double>() << " " << row["strength_MPa_error"].get<double>() << " "
            << row["particles"].get<long>() << "\n";
      gp << (l ? ", " : " ") << gp_quote(dat) << " using 1:2 with linespoints pt 7 title "
         << gp_quote(base["type"].get<std::string>() + (laws[l].empty() ? "" : ", " + laws[l]))
         << ", '' using 1:2:3 with labels offset 1,1 notitle";
    }
    gp << "\n";
    gp.close();
    std::string shell_path = "'";  // for the shell: ' closes, \' is a quote, ' reopens
    for (char c : out_dir + "/convergence.gp") shell_path += c == '\'' ? std::string("'\\''") : std::string(1, c);
    const int rc = std::system(("gnuplot " + shell_path + "' 2>/dev/null").c_str());
    if (rc != 0) err << "convergence: gnuplot failed or missing (apt-get install gnuplot-nox): no SVG written\n";
  }
  if (as_json) out << rows.dump(2) << "\n";
  else {
    std::ifstream table(out_dir + "/convergence.md");
    out << table.rdbuf();
  }
  return 0;
}

}  // namespace shpb::api
