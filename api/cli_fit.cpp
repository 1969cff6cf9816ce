// `shpb fit FILE`: fits rate parameters to DIF, strength or lab-record targets (runner/fit.hpp). Each iteration is
// a study in the data folder's queue, computed by local workers (--workers N) or, with --workers 0,
// by whatever workers serve that folder (shpb worker, shpb serve, a Slurm array); a fit run again
// after a kill replays its iterations from the stored runs. Writes DIR/fit.json, fit-points.{csv,md},
// fit.md, fit.svg and block.json; prints the summary (fit.md) and progress on stderr.
#include "api/cli_fit.hpp"

#include <unistd.h>

#include <chrono>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <sstream>
#include <thread>

#include <nlohmann/json.hpp>

#include "api/cli_record.hpp"
#include "runner/fit.hpp"
#include "runner/pool.hpp"
#include "runner/store.hpp"
#include "runner/study.hpp"
#include "solver/input_file.hpp"
#include "solver/records/record_analysis.hpp"

namespace shpb::api {

namespace {

using nlohmann::json;
namespace fs = std::filesystem;
namespace rf = runner::fit;

struct FitFlags {
  std::string file, data, out;
  int workers = 2;
  double lease_s = 30;
  std::vector<int> hold_out;
  double correct_at_scale = 0;
  bool json = false;
};

void declare_fit(CLI::App& app, FitFlags& f) {
  app.add_option("FILE", f.file, "fit file (JSON): base scene, parameters, targets, seeds (runner/fit.hpp)")
      ->required();
  add_integer(app, "--workers", f.workers, 0, 256,
              "local worker processes; 0: wait for the workers that serve the data folder (shpb worker, serve, slurm)")
      ->default_str("2");
  add_number(app, "--lease", f.lease_s, NumberKind::seconds, "lease of each claim")->default_str("30");
  app.add_option("--hold-out", f.hold_out, "targets (0-based indices) predicted at the answer, not fitted")
      ->delimiter(',')
      ->check(CLI::Range(0, 99))
      ->type_name("I,J");
  add_number(app, "--correct-at-scale", f.correct_at_scale, NumberKind::positive,
             "after the fit, one secant correction step at this specimen.resolution_scale (one parameter)")
      ->type_name("S");
  app.add_option("--out", f.out,
                 "folder of fit.json, fit.md, fit-points.{csv,md}, fit.svg, block.json (default DATA/fits/NAME)")
      ->type_name("DIR");
  app.add_option("--data", f.data, "data folder; default $SHPB_DATA, else ./data")->type_name("DIR");
  app.add_flag("--json", f.json, "print fit.json instead of the summary");
  app.footer(
      "Fits the parameters (default contact.beta_n with contact.beta_s tied) so that the seed means of\n"
      "the targets' DIF or strength match (a {\"record\": DIR} target: an imported lab record's own\n"
      "strength, optionally its transmitted wave's RMS), one study per iteration (candidates x targets x\n"
      "seeds), and reports the answer with its interval (the seed spread propagated), the residual of\n"
      "every target, and the prediction of held-out targets. Running it again resumes from the stored runs.");
}

std::string read_text(const std::string& path) {
  try {
    return solver::read_input_file(path, 16 * 1024 * 1024);
  } catch (const solver::InputFileError& e) {
    throw UsageError(e.what());
  }
}

void write_text(const fs::path& p, const std::string& text) {
  std::ofstream o(p, std::ios::binary);
  o << text;
  if (!o) throw std::runtime_error("cannot write " + p.string());
}

std::string pm(double m, double se) {
  std::ostringstream o;
  o.precision(4);
  o << m;
  if (std::isfinite(se)) {
    o.precision(2);
    o << " +- " << se;
  }
  return o.str();
}

int cmd_fit(const FitFlags& f, std::ostream& out, std::ostream& err, const runner::SceneOps& cli_ops) {
  if (fs::is_directory(f.file)) throw UsageError("'" + f.file + "' is a folder, expected a fit JSON file");
  json j;
  try {
    j = json::parse(read_text(f.file));
  } catch (const json::parse_error& e) {
    throw UsageError(f.file + ": not JSON: " + e.what());
  }
  std::vector<runner::PathError> errors;
  rf::FitSpec spec = rf::parse_fit_spec(j, errors);
  runner::SceneOps ops = cli_ops;
  ops.policy.files_allowed = true;
  ops.policy.base_dir = fs::path(f.file).parent_path().string();
  // Record targets: their records (relative to the fit file) read and analysed before anything is stored.
  if (errors.empty()) rf::resolve_record_targets(spec, ops.policy.base_dir, read_record_target, errors);
  rf::FitOptions options;
  for (int h : f.hold_out) {
    if (static_cast<size_t>(h) >= spec.targets.size() && errors.empty())
      throw UsageError("--hold-out " + std::to_string(h) + ": the fit file has targets 0 to " +
                       std::to_string(spec.targets.size() - 1));
    options.hold_out.push_back(static_cast<size_t>(h));
  }
  if (f.correct_at_scale > 0) {
    if (spec.parameters.size() != 1) throw UsageError("--correct-at-scale needs a fit of one parameter");
    options.correct_at_scale = f.correct_at_scale;
  }
  // The scenes of the first iteration (and of every target) must plan: errors before anything is stored.
  if (errors.empty()) {
    std::vector<double> x;
    for (const auto& p : spec.parameters) x.push_back(p.start.empty() ? p.min : p.start[0]);
    std::vector<size_t> all(spec.targets.size());
    for (size_t i = 0; i < all.size(); ++i) all[i] = i;
    const auto plan = runner::plan_study(rf::iteration_study(spec, "check", {x}, all), ops);
    for (const auto& e : plan.errors) errors.push_back({"(a target's scene) " + e.path, e.message});
    if (options.correct_at_scale) {
      const auto p2 = runner::plan_study(
          rf::iteration_study(spec, "check", {x}, all, {{"specimen.resolution_scale", *options.correct_at_scale}}),
          ops);
      for (const auto& e : p2.errors) errors.push_back({"(--correct-at-scale) " + e.path, e.message});
    }
  }
  if (!errors.empty()) {
    for (const auto& e : errors) err << "  " << (e.path.empty() ? "/" : e.path) << ": " << e.message << "\n";
    throw UsageError(f.file + " is not a valid fit (" + std::to_string(errors.size()) + " error" +
                     (errors.size() == 1 ? "" : "s") + "; nothing stored)");
  }

  const fs::path data = runner::resolve_data_dir(f.data);
  runner::Store store(data, ops.results);
  const fs::path out_dir = !f.out.empty() ? fs::path(f.out) : data / "fits" / spec.name;
  fs::create_directories(out_dir);
  const int64_t runs_before = store.reports().count_runs({"done"});
  const auto t0 = std::chrono::steady_clock::now();
  const auto elapsed = [&] { return std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count(); };

  const rf::Evaluate evaluate = [&](const json& study) -> std::pair<int64_t, std::vector<runner::TableRow>> {
    const runner::StudyParse p = runner::plan_study(study, ops);
    if (!p.plan) {
      std::string why;
      for (const auto& e : p.errors) why += " " + e.path + ": " + e.message + ";";
      throw std::runtime_error("an iteration's study does not plan:" + why);
    }
    const runner::SubmitResult sub = store.catalog().submit(*p.plan, /*reuse_identical=*/true);
    err << "shpb fit: study " << sub.study_id << " (" << study["name"].get<std::string>() << "): " << sub.runs
        << " runs, " << sub.new_runs << " new" << (sub.duplicate_of ? ", stored before" : "") << "\n";
    const auto finished = [&] { return store.catalog().status(sub.study_id)->at("finished").get<bool>(); };
    if (f.workers > 0) {
      runner::ProcessSpawner spawner(
          "/proc/self/exe", {"worker", "--data", fs::absolute(data).string(), "--lease", std::to_string(f.lease_s),
                             "--exit-when-idle", "--parent", std::to_string(getpid())});
      const runner::PoolReport report = runner::run_pool(
          spawner, f.workers, [&] { return !finished(); }, [] {});
      if (report.queue_failed)
        throw std::runtime_error("the workers stopped: the data folder " + data.string() + " cannot be used");
      if (!finished())
        throw std::runtime_error("workers keep failing to start or dying; study " + std::to_string(sub.study_id) +
                                 " is unfinished");
    } else {
      // Other workers compute it: wait for the study's state, reporting every 30 s.
      double last = 0;
      while (!finished()) {
        std::this_thread::sleep_for(std::chrono::milliseconds(500));
        if (elapsed() - last > 30) {
          last = elapsed();
          const json s = *store.catalog().status(sub.study_id);
          err << "shpb fit: waiting for workers: study " << sub.study_id << " " << s["counts"].dump() << "\n";
        }
      }
    }
    return {sub.study_id, store.reports().table_rows(sub.study_id)};
  };
  const rf::Progress progress = [&](const rf::Measured& m, const rf::FitSpec& s) {
    err << "shpb fit: [" << m.iteration << " " << m.purpose << ", " << std::lround(elapsed()) << " s]";
    for (size_t p = 0; p < m.x.size(); ++p) err << " " << s.parameters[p].path << " = " << m.x[p];
    if (m.base_override.is_object()) err << " " << m.base_override.dump();
    err << ":";
    for (size_t k = 0; k < m.targets.size(); ++k) {
      const rf::Target& t = s.targets[m.targets[k]];
      err << " " << t.label << " " << t.quantity << " " << pm(m.stats[k].mean, m.stats[k].se) << " (target " << t.value
          << ", " << std::showpos << std::lround(100 * (m.stats[k].mean - t.value) / t.value) << std::noshowpos
          << " %)";
      if (std::isfinite(m.stats[k].rms_mean)) err << " transmitted RMS " << pm(m.stats[k].rms_mean, m.stats[k].rms_se);
    }
    err << "\n";
  };
  rf::FitResult r;
  try {
    r = rf::run_fit(spec, options, evaluate, progress);
  } catch (const std::invalid_argument& e) {
    throw UsageError(e.what());
  }
  const int64_t computed = store.reports().count_runs({"done"}) - runs_before;
  json report = rf::result_json(spec, r);
  report["runs_computed"] = computed;
  report["wall_s"] = elapsed();
  report["data"] = fs::absolute(data).string();
  write_text(out_dir / "fit.json", report.dump(2) + "\n");
  write_text(out_dir / "fit-points.csv", rf::points_csv(spec, r));
  write_text(out_dir / "fit-points.md", rf::points_markdown(spec, r));
  const std::string summary = rf::summary_markdown(spec, r) + "\n" + std::to_string(computed) +
                              " runs computed by this call (the rest were stored), " +
                              std::to_string(std::lround(elapsed())) + " s\n";
  write_text(out_dir / "fit.md", summary);
  write_text(out_dir / "block.json", r.block.dump(2) + "\n");
  std::string why;
  if (!rf::write_figure(spec, r, out_dir.string(), why)) err << "shpb fit: no figure: " << why << "\n";
  if (f.json) out << report.dump(2) << "\n";
  else out << summary;
  err << "shpb fit: results in " << out_dir.string()
      << "/{fit.json,fit.md,fit-points.csv,fit-points.md,fit.svg,block.json}\n";
  return r.converged ? 0 : 1;
}

}  // namespace

// A record target's record: its scene.json (beside record.json, as `shpb record import` wrote it)
// and its strength analysed as `shpb record analyse` does, in the target's definitions.
runner::fit::RecordData read_record_target(const std::string& record_json, const json& analysis) {
  namespace rf = runner::fit;
  namespace fs = std::filesystem;
  namespace rec = solver::records;
  const auto choice = [&](const char* key, std::initializer_list<const char*> allowed) -> std::string {
    if (!analysis.contains(key)) return "";
    std::string list;
    for (const char* a : allowed) {
      if (analysis[key] == a) return a;
      list += (list.empty() ? "" : ", ") + std::string(a);
    }
    throw rf::RecordPathError(std::string("/analysis/") + key,
                              "expected one of " + list + ", got " + analysis[key].dump().substr(0, 40));
  };
  const auto fraction = [&](const char* key) -> double {
    if (!analysis.contains(key)) return 0.0;
    const json& v = analysis[key];
    if (!v.is_number() || !(v.get<double>() > 0) || !(v.get<double>() <= 1))
      throw rf::RecordPathError(std::string("/analysis/") + key,
                                "expected a fraction of the peak stress in (0, 1], got " + v.dump().substr(0, 40));
    return v.get<double>();
  };
  const std::string definitions = choice("definitions", {"model", "isrm"});
  const std::string stress = choice("stress", {"back", "front", "mean"});
  const std::string strain_rate = choice("strain_rate", {"reflected", "three_wave"});
  const std::string loading_rate = choice("loading_rate", {"rise", "linear_fit"});
  const double from = fraction("rate_rise_from"), to = fraction("rate_rise_to");
  const rec::StoredRecord r = rec::load_stored_record(record_json);
  const rec::AnalysisOptions o = analysis_choices(r.options, definitions, stress, strain_rate, loading_rate, from, to);
  if (!(o.rise_from < o.rise_to))
    throw rf::RecordPathError("/analysis/rate_rise_from", "expected rate_rise_from < rate_rise_to, got " +
                                                              std::to_string(o.rise_from) + " and " +
                                                              std::to_string(o.rise_to));
  const rec::WaveAnalysis a = rec::analyse_waves(r.faces, r.bars, r.specimen, o);
  const fs::path scene_file = fs::path(record_json).parent_path() / "scene.json";
  rf::RecordData d;
  try {
    d.scene = json::parse(solver::read_input_file(scene_file.string(), 1024 * 1024));
  } catch (const std::exception& e) {
    throw std::invalid_argument("its scene.json (written by shpb record import beside record.json): " +
                                std::string(e.what()));
  }
  d.strength_MPa = a.strength_Pa / 1e6;
  d.strain_rate_2_per_s = a.strain_rate[1];
  d.definitions = a.fields.value("definitions", json());
  return d;
}

void add_fit_command(CLI::App& root, std::ostream& out, std::ostream& err, const runner::SceneOps& ops,
                     Chosen& chosen) {
  add_command(
      root, "fit", "fit rate parameters (beta', tau) to DIF, strength or lab-record targets through the study queue",
      declare_fit, [&out, &err, &ops](const FitFlags& f) { return cmd_fit(f, out, err, ops); }, chosen);
}

}  // namespace shpb::api
