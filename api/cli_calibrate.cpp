// `shpb calibrate`: the static UCS and Brazilian tests of a scene's packing beside the paper's Table 4,
// and with --target the search for the contact parameters (solver/calibrate.hpp), each point's two
// tests run in this process or, with --jobs 2, the Brazilian one in a child `shpb run` beside it. An
// invalid scene is an input error (exit 2) listing every error by its JSON pointer.
#include <algorithm>
#include <chrono>
#include <cerrno>
#include <cmath>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <iomanip>
#include <iostream>
#include <limits>
#include <optional>
#include <sstream>

#include <spawn.h>
#include <sys/wait.h>
#include <unistd.h>

#include <nlohmann/json.hpp>

#include "api/cli.hpp"
#include "api/cli_flags.hpp"
#include "runner/scratch_dir.hpp"
#include "solver/calibrate.hpp"
#include "solver/calibrate_start.hpp"
#include "solver/input_file.hpp"
#include "solver/io/scene_json.hpp"
#include "solver/run_scene.hpp"
#include "solver/scenes/kind_names.hpp"
#include "solver/scenes/scene_run.hpp"

namespace shpb::api {

using nlohmann::json;

namespace {

// The paper's Table 4: the macroscopic properties of the rock that the micro-parameters are
// calibrated to (docs/calibration.md). E is also the scene default
// contact.rock_modulus_GPa; the Poisson ratio of the strain rates (0.162, Eq. 11) is not this nu.
const json kPaperTable4 = {{"E_GPa", 27.3}, {"nu", 0.18}, {"UCS_MPa", 125.0}, {"TS_MPa", 10.7}};

}  // namespace

namespace {

// "KEY=VALUE,KEY=VALUE" over the four Table 4 keys; every problem is a usage error naming the entry.
solver::Properties parse_properties(const std::string& flag, const std::string& text, solver::Properties values,
                                    bool positive) {
  std::vector<bool> seen(4, false);
  std::stringstream list(text);
  std::string entry;
  std::string keys;
  for (const char* k : solver::kPropertyNames) keys += (keys.empty() ? "" : ", ") + std::string(k);
  while (std::getline(list, entry, ',')) {
    const auto eq = entry.find('=');
    if (eq == std::string::npos)
      throw UsageError(flag + ": '" + entry + "': expected KEY=VALUE with KEY one of " + keys);
    const std::string key = entry.substr(0, eq), value = entry.substr(eq + 1);
    const auto it = std::find(solver::kPropertyNames.begin(), solver::kPropertyNames.end(), key);
    if (it == solver::kPropertyNames.end())
      throw UsageError(flag + ": unknown key '" + key + "' in '" + entry + "' (expected one of " + keys + ")");
    const std::size_t k = static_cast<std::size_t>(it - solver::kPropertyNames.begin());
    char* end = nullptr;
    const double v = std::strtod(value.c_str(), &end);
    if (value.empty() || end != value.c_str() + value.size() || !std::isfinite(v))
      throw UsageError(flag + ": " + key + "='" + value + "' is not a number");
    if (positive && !(v > 0.0)) throw UsageError(flag + ": " + key + "=" + value + ": expected > 0");
    if (seen[k]) throw UsageError(flag + ": " + key + " given twice (second: '" + entry + "')");
    seen[k] = true;
    values[k] = v;
  }
  return values;
}

std::string fixed(double v, int digits) {
  std::ostringstream o;
  o << std::fixed << std::setprecision(digits) << v;
  return o.str();
}

// One line of the search: the point, then each property with its error against the target.
std::string step_line(std::size_t i, const solver::CalibrationStep& s, const solver::Properties& targets) {
  std::ostringstream o;
  o << std::setw(2) << i << "  kn " << fixed(s.point.kn_MN_per_m, 4) << "  ks " << fixed(s.point.ks_MN_per_m, 4)
    << "  nb " << fixed(s.point.nb_N, 4) << "  sb " << fixed(s.point.sb_N, 4);
  if (s.point.genesis_pressure_GPa > 0.0) o << "  genesis " << fixed(s.point.genesis_pressure_GPa, 3);
  o << "  ->";
  for (std::size_t k = 0; k < 4; ++k) {
    o << "  " << solver::kPropertyNames[k] << " " << fixed(s.measured[k], k == solver::kNu ? 3 : 2);
    if (!std::isnan(targets[k]))
      o << (k == solver::kNu ? " (" + std::string(s.errors[k] >= 0 ? "+" : "") + fixed(s.errors[k], 3) + ")"
                             : " (" + std::string(s.errors[k] >= 0 ? "+" : "") + fixed(100.0 * s.errors[k], 1) + " %)");
  }
  return o.str();
}

}  // namespace

void declare_calibrate(CLI::App& app, CalibrateFlags& f) {
  app.add_option("SCENE", f.scene, "scene file (JSON); its specimen, contact and loading blocks are used")->required();
  app.add_flag("--json", f.json, "print E_GPa, nu, UCS_MPa, TS_MPa and the run details as JSON");
  app.add_option("--packing-cache", f.packing_cache, "folder of packings shared between runs")->type_name("DIR");
  app.add_option("--out", f.out, "write the two runs to DIR/ucs and DIR/brazilian (the last point's, with --target)")
      ->type_name("DIR");
  app.add_option(
         "--target", f.target,
         "search kn, ks/kn, nb, sb for these properties (any subset), e.g. E_GPa=27.3,nu=0.18,UCS_MPa=125,TS_MPa=10.7")
      ->type_name("KEY=VALUE,...");
  app.add_option("--moduli", f.moduli,
                 "which E and nu are reported first and calibrated: elastic (the linear part before the first bond "
                 "break, what a rock's 50 % moduli measure), secant50 (ISRM, at half the peak), tangent50 (40-60 % "
                 "of the peak, the paper's); the last two include the model's early bond breaks")
      ->check(one_of({"tangent50", "elastic", "secant50"}))
      ->default_str("elastic");
  app.add_option("--strain", f.strain,
                 "which strain E and nu are measured from: gauge (an affine fit of the displacements of the particles "
                 "in the middle third of the height, as a lab's gauges) or platen (the platen displacement)")
      ->check(one_of({"gauge", "platen"}))
      ->default_str("gauge");
  app.add_option("--tolerance", f.tolerance,
                 "per target: relative for E_GPa, UCS_MPa, TS_MPa, absolute for nu (defaults E_GPa=0.02,nu=0.01,"
                 "UCS_MPa=0.03,TS_MPa=0.03)")
      ->type_name("KEY=VALUE,...");
  add_integer(app, "--max-iterations", f.max_iterations, 1, 100, "points the --target search measures at most")
      ->default_str("10");
  app.add_option("--search", f.search,
                 "how the --target search moves: secant (the structured steps alone), cobyla, bobyqa or sbplx "
                 "(NLopt's LN_ method alone, from the same start), or secant+cobyla etc. (the secant steps, then "
                 "the NLopt method from the best point once they stall)")
      ->check(one_of({"secant", "cobyla", "bobyqa", "sbplx", "secant+cobyla", "secant+bobyqa", "secant+sbplx"}))
      ->default_str("secant+cobyla");
  add_seeds(app, f.seeds,
            "packing seeds the --target search measures at every point (specimen.seed of each; the targets "
            "are met by the means, as a study over these seeds reports them)");
  add_integer(app, "--jobs", f.jobs, 1, 2,
              "1: the two static tests one after the other; 2: the Brazilian test in a child process beside the UCS "
              "(same numbers, about half the wall time on two cores)")
      ->default_str("1");
  app.footer(
      "Runs the static UCS and Brazilian tests of the scene's packing and prints E, nu, UCS and TS\n"
      "beside the paper's Table 4 (E and nu as tangent50, elastic and secant50). With --target it\n"
      "starts from the model's measured scalings (studies/calibration/scalings.csv), ties the genesis\n"
      "pressure to kn, searches kn, ks/kn, nb, sb (bounded secant steps, then NLopt COBYLA where they\n"
      "stall; --search), prints every point it measured and its errors, the best point in every\n"
      "measure, and ends with the scene's 'specimen' and\n"
      "'contact' blocks as JSON (every key the run needs); exit 0 within tolerance, 1 not, 2 for a\n"
      "bad flag or a target outside the bonded model's reach, 3 when the search meets a bound.");
}

namespace {

solver::Moduli moduli_of(const std::string& name) {
  return name == "secant50"    ? solver::Moduli::secant50
         : name == "tangent50" ? solver::Moduli::tangent50
                               : solver::Moduli::elastic;
}

// --jobs 2: the Brazilian test runs as a child `shpb run` while this process runs the UCS. Both are
// whole independent runs of the same code on the same scene, so the numbers are those of --jobs 1.
class ChildRun {
 public:
  ChildRun(const json& scene, std::filesystem::path dir, const std::string& packing_cache) : dir_(std::move(dir)) {
    std::filesystem::create_directories(dir_);
    std::ofstream(dir_ / "scene.json") << scene.dump(2) << "\n";
    std::vector<std::string> args = {"shpb", "run", (dir_ / "scene.json").string(), "--out", dir_.string()};
    if (!packing_cache.empty()) args.insert(args.end(), {"--packing-cache", packing_cache});
    std::vector<char*> argv;
    for (std::string& a : args) argv.push_back(a.data());
    argv.push_back(nullptr);
    posix_spawn_file_actions_t actions;
    posix_spawn_file_actions_init(&actions);
    posix_spawn_file_actions_addopen(&actions, 1, "/dev/null", O_WRONLY, 0);
    posix_spawn_file_actions_addopen(&actions, 2, (dir_ / "stderr.txt").c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0644);
    const int rc = posix_spawn(&pid_, "/proc/self/exe", &actions, nullptr, argv.data(), environ);
    posix_spawn_file_actions_destroy(&actions);
    if (rc != 0)
      throw std::runtime_error("cannot start the Brazilian test as a child process: " + std::string(std::strerror(rc)));
  }
  ChildRun(const ChildRun&) = delete;
  ChildRun& operator=(const ChildRun&) = delete;
  ~ChildRun() {
    if (pid_ > 0) {  // an exception in the parent's test: do not leave the child running
      kill(pid_, SIGTERM);
      waitpid(pid_, nullptr, 0);
    }
  }
  json result() {
    int status = 0;
    while (waitpid(pid_, &status, 0) < 0 && errno == EINTR) {}
    pid_ = -1;
    if (!WIFEXITED(status) || WEXITSTATUS(status) != 0) {
      std::ifstream in(dir_ / "stderr.txt");
      std::string line, last;
      while (std::getline(in, line))
        if (!line.empty()) last = line;
      throw std::runtime_error("the Brazilian test (child `shpb run`) failed: " + (last.empty() ? "no message" : last));
    }
    return read_json_file((dir_ / "result.json").string());
  }

 private:
  std::filesystem::path dir_;
  pid_t pid_ = -1;
};

// Both static tests of one contact point, in this process (jobs 1) or the Brazilian in a child (2).
solver::StaticTests static_tests(const json& scene, const CalibrateFlags& f, int point) {
  solver::RunOptions ucs, bz;
  ucs.packing_cache = bz.packing_cache = f.packing_cache;
  if (!f.out.empty()) {
    ucs.out_dir = f.out + "/ucs";
    bz.out_dir = f.out + "/brazilian";
  }
  if (f.jobs == 1) return solver::run_static_tests(scene, ucs, bz);
  const solver::StaticTests scenes = solver::static_test_scenes(scene);
  std::optional<runner::ScratchDir> scratch;  // the child's folder when --out keeps none
  if (f.out.empty()) scratch.emplace("shpb-calibrate");
  const std::filesystem::path dir =
      scratch ? scratch->path() / ("point-" + std::to_string(point)) : std::filesystem::path(f.out) / "brazilian";
  solver::StaticTests t;
  ChildRun child(scenes.brazilian, dir, f.packing_cache);
  t.ucs = solver::run_scene(scenes.ucs, ucs);
  t.brazilian = child.result();
  return t;
}

int calibrate_search(const CalibrateFlags& f, const json& scene, std::ostream& out, std::ostream& err) {
  const double nan = std::numeric_limits<double>::quiet_NaN();
  solver::CalibrationOptions o;
  o.targets = parse_properties("--target", f.target, {nan, nan, nan, nan}, false);
  o.tolerances = parse_properties("--tolerance", f.tolerance, solver::default_tolerances(), true);
  o.max_iterations = f.max_iterations;
  for (std::size_t k : {solver::kE, solver::kUcs, solver::kTs})
    if (!std::isnan(o.targets[k]) && !(o.targets[k] > 0.0))
      throw UsageError("--target: " + std::string(solver::kPropertyNames[k]) + "=" + fixed(o.targets[k], 3) +
                       ": expected > 0");
  if (!std::isnan(o.targets[solver::kNu]) && !(o.targets[solver::kNu] > 0.0 && o.targets[solver::kNu] < 0.5))
    throw UsageError("--target: nu=" + fixed(o.targets[solver::kNu], 3) + ": expected 0 < nu < 0.5");
  o.moduli = moduli_of(f.moduli);
  const auto method = [](const std::string& name) {
    return name == "cobyla"   ? solver::Search::cobyla
           : name == "bobyqa" ? solver::Search::bobyqa
           : name == "sbplx"  ? solver::Search::sbplx
                              : solver::Search::secant;
  };
  if (f.seeds.size() > 16)
    throw UsageError("--seeds: " + std::to_string(f.seeds.size()) + " seeds: expected at most 16");
  for (int seed : f.seeds) {
    if (std::find(o.seeds.begin(), o.seeds.end(), static_cast<std::uint64_t>(seed)) != o.seeds.end())
      throw UsageError("--seeds: " + std::to_string(seed) + " is given twice: expected distinct seeds");
    o.seeds.push_back(static_cast<std::uint64_t>(seed));
  }
  const std::size_t plus = f.search.find('+');
  o.search = method(f.search.substr(0, plus));
  o.after_stall = plus == std::string::npos ? solver::Search::secant : method(f.search.substr(plus + 1));
  o.strain = f.strain == "platen" ? solver::StrainMeasure::platen : solver::StrainMeasure::gauge;
  const auto t0 = std::chrono::steady_clock::now();
  int point = 0;
  // Every point runs on the same packings: without --packing-cache each is made once, in a folder
  // of this search's own.
  CalibrateFlags runs = f;
  std::optional<runner::ScratchDir> packings;
  if (runs.packing_cache.empty()) {
    packings.emplace("shpb-calibrate-packings");
    runs.packing_cache = packings->path().string();
  }
  o.run_tests = [&](const json& s) { return static_tests(s, runs, point++); };
  // Out of the bonded model's reach: refused before anything is printed or run.
  if (const std::string reach =
          solver::table_reach(solver::scaling_table(), o.targets, o.moduli, o.strain, solver::scene_geometry(scene));
      !reach.empty())
    throw UsageError("--target: " + reach);
  std::size_t index = 0;
  if (!f.json) {
    out << "calibrating " << f.moduli << " " << f.strain << " E and nu; targets";
    for (std::size_t k = 0; k < 4; ++k)
      if (!std::isnan(o.targets[k])) out << " " << solver::kPropertyNames[k] << "=" << o.targets[k];
    if (!o.seeds.empty()) {
      out << "; the means over packing seeds";
      for (std::size_t i = 0; i < o.seeds.size(); ++i) out << (i ? "," : " ") << o.seeds[i];
    }
    out << "; start from the scalings table, one packing" << (o.seeds.empty() ? "" : " per seed")
        << " (genesis at the start's kn, pressure in GPa); kn, ks in "
           "MN/m, nb, sb in N at the scene's resolution scale\n";
    o.on_step = [&](const solver::CalibrationStep& s) {
      out << step_line(index++, s, o.targets) << "\n" << std::flush;
    };
  }
  solver::CalibrationResult r;
  try {
    r = solver::calibrate_to_target(scene, o);
  } catch (const solver::CalibrationUnreachable& e) {
    throw UsageError(std::string("--target: ") + e.what());
  }
  const solver::CalibrationStep& best = r.steps[r.best];
  const double wall = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  const int rc = !r.unreachable.empty() ? 3 : r.converged ? 0 : 1;
  if (f.json) {
    json steps = json::array();
    for (const solver::CalibrationStep& s : r.steps) {
      json m, e;
      for (std::size_t k = 0; k < 4; ++k) {
        m[solver::kPropertyNames[k]] = s.measured[k];
        e[solver::kPropertyNames[k]] = std::isnan(s.errors[k]) ? json() : json(s.errors[k]);
      }
      steps.push_back({{"kn_MN_per_m", s.point.kn_MN_per_m},
                       {"ks_MN_per_m", s.point.ks_MN_per_m},
                       {"nb_N", s.point.nb_N},
                       {"sb_N", s.point.sb_N},
                       {"genesis_pressure_GPa", s.point.genesis_pressure_GPa},
                       {"measured", m},
                       {"errors", e},
                       {"distance", s.distance}});
    }
    json j = {{"converged", r.converged},  {"best", r.best},     {"points", r.steps.size()},
              {"distance", best.distance}, {"moduli", f.moduli}, {"strain", f.strain},
              {"search", f.search},        {"steps", steps},     {"best_measures", r.best_tests},
              {"block", r.block},          {"wall_s", wall}};
    if (!r.unreachable.empty()) j["unreachable"] = r.unreachable;
    out << j.dump(2) << "\n";
  } else {
    out << (r.converged ? "within tolerance" : "NOT within tolerance") << " at point " << r.best << " of "
        << r.steps.size() << " (distance " << fixed(best.distance, 2) << " tolerances), " << fixed(wall, 1) << " s\n";
    const json& m = r.best_tests;
    auto show = [&](const char* key) {
      return m.contains(key) && m.at(key).is_number() ? fixed(m.at(key).get<double>(), 3) : std::string("-");
    };
    out << "point " << r.best << " in every measure (E GPa / nu): gauge tangent50 " << show("E_gauge_GPa") << " / "
        << show("nu_gauge") << ", elastic " << show("E_elastic_gauge_GPa") << " / " << show("nu_elastic_gauge")
        << ", secant50 " << show("E_secant50_gauge_GPa") << " / " << show("nu_secant50_gauge") << "; platen tangent50 "
        << show("E_GPa") << " / " << show("nu") << ", elastic " << show("E_elastic_GPa") << " / " << show("nu_elastic")
        << ", secant50 " << show("E_secant50_GPa") << " / " << show("nu_secant50") << "; platen/gauge strain "
        << show("platen_to_gauge_strain") << "\n";
    out << r.block.dump(2) << "\n";
  }
  if (!r.unreachable.empty()) err << "shpb calibrate: " << r.unreachable << "\n";
  return rc;
}

}  // namespace

int cmd_calibrate(const CalibrateFlags& f, std::ostream& out, std::ostream& err) {
  return guarded(err, "calibrate", [&] {
    if (f.target.empty() && !f.tolerance.empty()) throw UsageError("--tolerance needs --target");
    if (f.target.empty() && !f.seeds.empty()) throw UsageError("--seeds needs --target");
    if (!f.target.empty()) {  // usage errors before any file is read or any test run
      const double nan = std::numeric_limits<double>::quiet_NaN();
      parse_properties("--target", f.target, {nan, nan, nan, nan}, false);
      parse_properties("--tolerance", f.tolerance, solver::default_tolerances(), true);
    }
    json scene = read_json_file(f.scene);
    if (!scene.is_object()) throw UsageError(f.scene + ": expected a scene object");
    if (!f.target.empty()) return calibrate_search(f, scene, out, err);
    const auto t0 = std::chrono::steady_clock::now();
    const solver::StaticTests t = static_tests(scene, f, 0);
    const json& r_ucs = t.ucs;
    const json& r_bz = t.brazilian;
    const double wall = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    json j = {{"E_GPa", r_ucs.at("E_GPa")},
              {"nu", r_ucs.at("nu")},
              {"UCS_MPa", r_ucs.at("peak_stress_MPa")},
              {"TS_MPa", r_bz.at("peak_stress_MPa")},
              {"E_elastic_GPa", r_ucs.at("E_elastic_GPa")},
              {"nu_elastic", r_ucs.at("nu_elastic")},
              {"elastic_window_MPa", r_ucs.at("elastic_window_MPa")},
              {"E_secant50_GPa", r_ucs.at("E_secant50_GPa")},
              {"nu_secant50", r_ucs.at("nu_secant50")},
              {"E_gauge_GPa", r_ucs.value("E_gauge_GPa", json())},
              {"nu_gauge", r_ucs.value("nu_gauge", json())},
              {"E_elastic_gauge_GPa", r_ucs.value("E_elastic_gauge_GPa", json())},
              {"nu_elastic_gauge", r_ucs.value("nu_elastic_gauge", json())},
              {"E_secant50_gauge_GPa", r_ucs.value("E_secant50_gauge_GPa", json())},
              {"nu_secant50_gauge", r_ucs.value("nu_secant50_gauge", json())},
              {"platen_to_gauge_strain", r_ucs.value("platen_to_gauge_strain", json())},
              {"particles", r_ucs.at("particles")},
              {"porosity", r_ucs.at("packing").at("porosity")},
              {"coordination", r_ucs.at("packing").at("coordination")},
              {"energy_error_ucs", r_ucs.at("energy_error")},
              {"energy_error_brazilian", r_bz.at("energy_error")},
              {"wall_s", wall},
              {"paper_table4", kPaperTable4}};
    if (r_ucs.contains("elastic_note")) j["elastic_note"] = r_ucs.at("elastic_note");
    if (f.json) {
      out << j.dump(2) << "\n";
      return 0;
    }
    // The row E and nu are the --moduli ones; the other two definitions follow the table.
    const std::string suffix = std::string(f.moduli == "elastic"    ? "_elastic"
                                           : f.moduli == "secant50" ? "_secant50"
                                                                    : "") +
                               (f.strain == "gauge" ? "_gauge" : "");
    const auto number = [&](const std::string& key) {
      return j.at(key).is_null() ? std::numeric_limits<double>::quiet_NaN() : j.at(key).get<double>();
    };
    out << std::fixed << std::setprecision(3) << "property        model      paper (Table 4)   ratio\n";
    const std::string keys[] = {"E" + suffix + "_GPa", "nu" + suffix, "UCS_MPa", "TS_MPa"};
    const char* labels[] = {"E (GPa)    ", "nu         ", "UCS (MPa)  ", "TS (MPa)   "};
    for (std::size_t k = 0; k < 4; ++k) {
      const double model = number(keys[k]), paper = j.at("paper_table4").at(solver::kPropertyNames[k]).get<double>();
      out << labels[k] << "  " << std::setw(9) << model << "  " << std::setw(12) << paper << "   " << std::setw(7)
          << model / paper << "\n";
    }
    out << "platen E, nu (GPa, 1): tangent50 " << number("E_GPa") << ", " << number("nu") << "; elastic "
        << number("E_elastic_GPa") << ", " << number("nu_elastic") << " ("
        << r_ucs.at("elastic_window_MPa")[0].get<double>() << "-" << r_ucs.at("elastic_window_MPa")[1].get<double>()
        << " MPa, before the first break); secant50 " << number("E_secant50_GPa") << ", " << number("nu_secant50")
        << "\n";
    out << "gauge E, nu (GPa, 1): tangent50 " << number("E_gauge_GPa") << ", " << number("nu_gauge") << "; elastic "
        << number("E_elastic_gauge_GPa") << ", " << number("nu_elastic_gauge") << "; secant50 "
        << number("E_secant50_gauge_GPa") << ", " << number("nu_secant50_gauge") << "; platen/gauge strain at 50 % "
        << number("platen_to_gauge_strain") << "\n";
    if (j.contains("elastic_note")) out << "elastic window: " << j.at("elastic_note").get<std::string>() << "\n";
    out << "particles " << j.at("particles") << ", coordination " << j.at("coordination").get<double>() << ", wall "
        << wall << " s\n";
    return 0;
  });
}

}  // namespace shpb::api
