// runner/fit: fitting rate parameters (beta'_n, beta'_s tied or free, optionally tau) so that
// simulations match measured targets, one study per iteration, through the queue. The fit file and
// the studies are fit_spec.cpp, the search fit_search.cpp, the report fit_report.cpp.
//
// A fit file (JSON; every key but "base" and "targets" optional; unknown keys are errors):
//   { "name": "wave2-dif",
//     "base": { ...scene (or a study's base)... },
//     "parameters": [ {"path": "contact.beta_n", "min": 0, "max": 3e6, "start": [1e5, 4e5], "log": false} ],
//     "tied": ["contact.beta_s"],          // set equal to the first parameter (default; [] leaves it as the base has it)
//     "targets": [ {"label": "paper wave 2", "set": {"wave.preset": "wave2"}, "dif": 3.1, "sd": 0.1,
//                   "hold_out": false} , {"wave": "wave1", "strength_MPa": 18.9}, ... ],
//     "seeds": [1, 2, 3],                  // specimen.seed axis: every candidate runs on every seed
//     "max_iterations": 10, "rel_tol": 0.01, "confidence": 0.95,
//     "max_attempts": 2, "timeout_s": 1800 }
// A target names the quantity it matches: "dif" (dynamic / static strength of the same packing) or
// "strength_MPa" (the dynamic strength), its value, and optionally "sd", the standard error of the
// value itself (added in quadrature to the seed mean's standard error). "wave" is short for
// "set": {"wave.preset": ...}. Targets with "hold_out" (or named by FitOptions::hold_out) are not
// fitted: they are predicted at the fitted value and at the ends of its interval.
//
// A record target runs an imported lab record (`shpb record import`) as the record-driven scene:
//   {"label": "lab test 1", "record": "DIR/record.json", "strength_MPa": 98.0 (optional),
//    "analysis": {"definitions": "isrm", "stress": "mean", "strain_rate": "three_wave",
//                 "loading_rate": "linear_fit", "rate_rise_from": 0.5, "rate_rise_to": 1},
//    "transmitted_rms": 1.0, "sd": 3.0, "hold_out": false}
// The record's scene.json (its kind, bars, gauges, specimen size, pulse) with the base's specimen and
// contact keys over it (resolve_record_targets); the value is the record's own strength as `shpb
// record analyse` gives it in the target's definitions (the record's own where it names none), unless
// "strength_MPa" overrides it. "transmitted_rms": WEIGHT adds WEIGHT x (the seed mean of the run's
// result_keys::kRecordTransmittedRms)^2 to the objective (the NLopt path): the RMS of simulated minus
// recorded transmitted bar strain over the recorded peak. "record" resolves relative to the fit file.
//
// Each iteration is one study: candidates x targets (rows) x seeds (an axis), submitted through the
// Evaluate callback, which returns the study's table rows once the study has finished. The store
// computes identical runs once, so a fit that is run again (after a kill) replays its iterations from
// the stored runs; the search is deterministic given the runs' results.
//
// The search, chosen by the measurements (the seed-mean DIF is noisy, 5-10 % per run, and roughly
// monotone in beta'): one parameter and one fitted target: bracket the target (the start values,
// then steps doubling outward, bounded by min/max), then safeguarded false position (secant between
// the bracket ends, kept inside the middle 80 % of the bracket) on the seed mean; it stops when the
// residual is within max(rel_tol x target, the seed mean's standard error) or the bracket is narrower
// than the interval. More parameters or more targets: NLopt LN_BOBYQA (bounded, derivative-free) on
// the sum of squared residuals over their standard errors, in coordinates scaled to [0, 1] (log where
// "log" is set), then one study of finite-difference steps for the Jacobian.
//
// Uncertainty: the seed spread propagated to the parameters. One parameter: half-width =
// t(confidence, n - 1) x s.e. / |local slope|, the slope of the seed mean between the two measured
// points on either side of the answer, s.e. the seed mean's standard error (with the target's sd).
// Several: the covariance (J^T W J)^-1 of the linearised least squares (W = 1 / s.e.^2), the same t.
#pragma once

#include <cmath>
#include <cstdint>
#include <functional>
#include <optional>
#include <stdexcept>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "runner/reports.hpp"
#include "runner/scene_ops.hpp"

namespace shpb::runner::fit {

struct Parameter {
  std::string path;  // dotted scene path, e.g. "contact.beta_n"
  double min = 0, max = 0;
  std::vector<double> start;  // first candidates (default: two points inside the bounds)
  bool log = false;           // search in log coordinates (min > 0)
};

struct Target {
  std::string label;
  nlohmann::json set = nlohmann::json::object();  // dotted path -> value applied to the base scene
  std::string quantity;                           // "dif" or "strength_MPa"
  double value = 0;
  double sd = 0;  // standard error of the value itself
  bool hold_out = false;
  // Record targets (empty record: a scene target).
  std::string record;                                  // as the fit file gives it; resolved once read
  nlohmann::json analysis = nlohmann::json::object();  // definitions the measured strength is analysed in
  bool value_given = false;                            // "strength_MPa" overrides the record's own strength
  double rms_weight = 0;                               // "transmitted_rms": the weight of the RMS term
  double record_strain_rate_2 = NAN;                   // the record's strain rate (2) in those definitions, 1/s
  nlohmann::json record_definitions;                   // what the record analysis names them (its "definitions")
};

struct FitSpec {
  std::string name = "fit";
  nlohmann::json base;
  std::vector<Parameter> parameters;
  std::vector<std::string> tied = {"contact.beta_s"};
  std::vector<Target> targets;
  std::vector<int> seeds = {1, 2, 3};
  int max_iterations = 10;
  double rel_tol = 0.01;
  double confidence = 0.95;
  int max_attempts = 2;
  double timeout_s = 1800;
};

// Parses and checks a fit file; errors carry the path in the file ("/targets/1/dif").
FitSpec parse_fit_spec(const nlohmann::json& j, std::vector<PathError>& errors);

// What the solver side reads from an imported record for a target (api/cli_fit.cpp injects it).
struct RecordData {
  nlohmann::json scene;  // the record's scene.json (as `shpb record import` wrote it)
  double strength_MPa = NAN, strain_rate_2_per_s = NAN;
  nlohmann::json definitions;  // the analysis's names of the definitions used
};
// Reads the record at `record_json` (resolved) and analyses it in `analysis`; throws
// std::invalid_argument naming what is wrong (RecordPathError for a bad analysis key's path).
struct RecordPathError : std::invalid_argument {
  std::string path;  // relative to the target ("/analysis/stress")
  RecordPathError(std::string p, const std::string& what) : std::invalid_argument(what), path(std::move(p)) {}
};
using RecordReader = std::function<RecordData(const std::string& record_json, const nlohmann::json& analysis)>;
// Reads every record target (its path relative to base_dir): the target's scene settings (the
// record's scene, the base's specimen and contact keys kept) and its value. Errors at
// /targets/K/record (or /targets/K/analysis/KEY), nothing else changed for a bad target.
void resolve_record_targets(FitSpec& spec, const std::string& base_dir, const RecordReader& reader,
                            std::vector<PathError>& errors);

// One candidate on one target: the seed statistics of the target's quantity.
struct PointStat {
  int n = 0;  // done runs with a value
  double mean = NAN, sd = NAN, se = NAN;
  int n_lower_bound = 0;       // runs whose value is only a lower bound (the pulse set the peak)
  std::vector<double> values;  // per seed, in seed order
  double strain_rate_2 = NAN;  // seed mean of the strain rate by the paper's method (2), 1/s
  // Record targets: the seed mean and standard error of the transmitted wave's relative RMS.
  int rms_n = 0;
  double rms_mean = NAN, rms_se = NAN;
};

struct Measured {
  int iteration = 0;
  std::string purpose;  // "search", "jacobian", "hold-out", "correction"
  int64_t study_id = 0;
  std::vector<double> x;         // parameter values
  std::vector<size_t> targets;   // indices into FitSpec::targets
  std::vector<PointStat> stats;  // per target above
  nlohmann::json base_override;  // set on the base for this point (e.g. the resolution scale), or null
};

struct TargetResidual {
  size_t target = 0;
  PointStat stat;         // at the answer
  double residual = NAN;  // mean - value
  double se = NAN;        // combined standard error (seed mean and target sd)
  // hold-out targets: predicted at the ends of the parameter interval too
  std::optional<double> predicted_low, predicted_high;
};

struct FitOptions {
  std::vector<size_t> hold_out;            // target indices not fitted (with the spec's own)
  std::optional<double> correct_at_scale;  // one correction step at this specimen.resolution_scale
};

struct FitResult {
  std::string method;           // "bracket + false position" or "NLopt LN_BOBYQA"
  std::string interval_method;  // in words
  std::string stop_reason;
  bool converged = false;
  std::vector<double> x, half_width;
  std::vector<double> slope;  // one parameter: d(mean)/dx of each fitted target at the answer
  double t_quantile = NAN;
  std::vector<TargetResidual> fitted, held_out;
  std::vector<Measured> points;  // every candidate measured, in order
  int studies = 0;
  nlohmann::json block;  // the fitted parameters as a scene fragment: {"contact": {...}}
  // correct_at_scale: the answer at that scale after one secant step (with the residuals there)
  std::optional<double> corrected_scale;
  std::vector<double> corrected_x;
  std::vector<TargetResidual> corrected;
};

// Builds the study of one iteration: candidates x targets x seeds, named "NAME: LABEL".
nlohmann::json iteration_study(const FitSpec& spec, const std::string& label,
                               const std::vector<std::vector<double>>& candidates, const std::vector<size_t>& targets,
                               const nlohmann::json& base_override = nullptr);
// The statistics of each (candidate, target) from the rows of such a study (each row found by its
// labels.point, the values the study set, without the seed).
std::vector<std::vector<PointStat>> read_study(const FitSpec& spec, const std::vector<TableRow>& rows,
                                               const std::vector<std::vector<double>>& candidates,
                                               const std::vector<size_t>& targets);

// Submits a study (the JSON of iteration_study) and returns its id and table rows once it has finished.
using Evaluate = std::function<std::pair<int64_t, std::vector<TableRow>>(const nlohmann::json& study)>;
// Called after every measured point (progress).
using Progress = std::function<void(const Measured&, const FitSpec&)>;

FitResult run_fit(const FitSpec& spec, const FitOptions& options, const Evaluate& evaluate,
                  const Progress& progress = nullptr);

// Two-sided Student t quantile for `confidence` with `dof` degrees of freedom (dof >= 1).
double student_t(double confidence, int dof);

// The report: the result as JSON, the table of every measured point (CSV, Markdown), the gnuplot
// script of the figure (objective against the first parameter, the answer and its interval).
nlohmann::json result_json(const FitSpec& spec, const FitResult& r);
std::string points_csv(const FitSpec& spec, const FitResult& r);
std::string points_markdown(const FitSpec& spec, const FitResult& r);
std::string summary_markdown(const FitSpec& spec, const FitResult& r);
// Writes DIR/fit.gp and its data and runs gnuplot to DIR/fit.svg; false (and why) when gnuplot fails.
bool write_figure(const FitSpec& spec, const FitResult& r, const std::string& dir, std::string& why);

}  // namespace shpb::runner::fit
