// shpb fit (runner/fit.hpp, api/cli_fit.cpp): the fit file's checks, the Student t quantile, the
// search on a synthetic noisy DIF law (closed loop: the known beta' recovered within the interval),
// a closed loop with the real solver on DIF points (on lab records: test_fit_records.cpp), and with
// real processes over the fake solver: a fit killed after its first iteration and run again gives the
// same answer without computing a finished run twice, and a coarse fit corrected at a finer scale
// lands on the direct fit there.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <map>

#include "api/service_cli.hpp"
#include "runner/fit.hpp"
#include "runner/store.hpp"
#include "runner/study.hpp"
#include "runner/table_writer.hpp"
#include "solver/scenes/bar_rig.hpp"
#include "tests/fake_scene_ops.hpp"
#include "tests/fit_test_util.hpp"
#include "tests/service_test_util.hpp"

using nlohmann::json;
using namespace shpb::testing;
namespace rf = shpb::runner::fit;
using shpb::runner::TableRow;
using namespace shpb::testing::fit_test;

namespace {

// Evaluates a fit's study in-process: plans it with the fake solver's ops and fills each run's row.
struct SyntheticQueue {
  int studies = 0, runs = 0;
  double bound_above = INFINITY;  // runs above this beta' are flagged as lower bounds
  std::pair<int64_t, std::vector<TableRow>> operator()(const json& study) {
    const auto p = shpb::runner::plan_study(study, fake_scene_ops());
    EXPECT_TRUE(p.plan) << (p.errors.empty() ? "" : p.errors[0].path + ": " + p.errors[0].message);
    std::vector<TableRow> rows;
    for (const auto& r : p.plan->runs) {
      TableRow t;
      t.run_id = ++runs;
      t.state = "done";
      t.labels = r.labels;
      t.static_strength_MPa = 10.0;
      t.dynamic_strength_MPa = 10.0 * synthetic_dif(r.labels["beta_n"].get<double>(), r.labels["seed"].get<int>());
      t.dif_lower_bound = r.labels["beta_n"].get<double>() > bound_above;
      rows.push_back(t);
    }
    return {++studies, rows};
  }
};

}  // namespace

TEST(Fit, StudentQuantilesMatchTheTables) {
  EXPECT_NEAR(rf::student_t(0.95, 1), 12.706, 2e-3);
  EXPECT_NEAR(rf::student_t(0.95, 2), 4.303, 1e-3);
  EXPECT_NEAR(rf::student_t(0.95, 4), 2.776, 1e-3);
  EXPECT_NEAR(rf::student_t(0.95, 30), 2.042, 1e-3);
  EXPECT_NEAR(rf::student_t(0.68, 10), 1.0, 0.05);
  EXPECT_TRUE(std::isnan(rf::student_t(0.95, 0)));
}

TEST(Fit, BadFitFilesAreListedWithTheirPaths) {
  std::vector<shpb::runner::PathError> errors;
  rf::parse_fit_spec({{"base", {{"type", "fake"}}},
                      {"targets", {{{"wave", "wave2"}}, {{"dif", -1}}, {{"dif", 2}, {"strength_MPa", 3}}}},
                      {"parameters", {{{"path", "contact.beta_n"}, {"min", 5}, {"max", 1}, {"start", {9}}}}},
                      {"seeds", {1, 1}},
                      {"tied", {"contact.beta_n"}},
                      {"bogus", 1}},
                     errors);
  std::map<std::string, std::string> by_path;
  for (const auto& e : errors) by_path[e.path] = e.message;
  EXPECT_TRUE(by_path.count("/bogus"));
  EXPECT_TRUE(by_path.count("/targets/0"));  // neither dif nor strength
  EXPECT_EQ(by_path["/targets/1/dif"], "expected a number > 0, got -1");
  EXPECT_TRUE(by_path.count("/targets/2"));  // both
  EXPECT_EQ(by_path["/parameters/0/max"], "expected max > min, got 1 <= 5");
  EXPECT_TRUE(by_path.count("/parameters/0/start/0"));
  EXPECT_EQ(by_path["/seeds/1"], "seed 1 is listed twice");
  EXPECT_TRUE(by_path.count("/tied/0"));  // a fitted parameter cannot be tied
  EXPECT_EQ(errors.size(), 8u);
}

// Closed loop: the target is the DIF of seed 1 at beta' = 3e5; the fit runs on seeds 2-4 with the
// target's own per-run spread as its sd, and must bracket 3e5 within its interval.
TEST(Fit, OneParameterRecoversTheKnownBetaWithinItsInterval) {
  const double known = 3e5;
  const double target = synthetic_dif(known, 1);
  std::vector<shpb::runner::PathError> errors;
  const rf::FitSpec spec =
      rf::parse_fit_spec(fit_file({{{"wave", "wave2"}, {"dif", target}, {"sd", 0.05 * target}}}, {2, 3, 4}), errors);
  ASSERT_TRUE(errors.empty()) << errors[0].path << ": " << errors[0].message;
  SyntheticQueue q;
  const rf::FitResult r = rf::run_fit(spec, {}, std::ref(q));
  EXPECT_TRUE(r.converged) << r.stop_reason;
  ASSERT_EQ(r.x.size(), 1u);
  EXPECT_LE(q.studies, 5);  // the start pair, then secant steps on a linear law
  EXPECT_NEAR(r.slope[0], 6e-6 * (seed_factor(2) + seed_factor(3) + seed_factor(4)) / 3, 1e-7);
  EXPECT_GT(r.half_width[0], 0);
  EXPECT_LT(std::abs(r.x[0] - known), r.half_width[0]) << r.x[0] << " +- " << r.half_width[0];
  ASSERT_EQ(r.fitted.size(), 1u);
  EXPECT_LT(std::abs(r.fitted[0].residual), std::max(0.01 * target, r.fitted[0].se) + 1e-12);
  EXPECT_EQ(r.block, json::parse(R"({"contact": {"beta_n": )" + std::to_string(r.x[0]) + R"(, "beta_s": )" +
                                 std::to_string(r.x[0]) + "}}"));
}

TEST(Fit, AnAnswerOnLowerBoundsIsFlagged) {
  std::vector<shpb::runner::PathError> errors;
  const double target = synthetic_dif(3e5, 1);
  const rf::FitSpec spec =
      rf::parse_fit_spec(fit_file({{{"label", "w2"}, {"wave", "wave2"}, {"dif", target}}}, {2, 3, 4}), errors);
  ASSERT_TRUE(errors.empty());
  SyntheticQueue q;
  q.bound_above = 2e5;
  const rf::FitResult r = rf::run_fit(spec, {}, std::ref(q));
  ASSERT_EQ(r.fitted.size(), 1u);
  EXPECT_EQ(r.fitted[0].stat.n_lower_bound, 3);
  EXPECT_NE(rf::summary_markdown(spec, r).find("warning: at the answer 3 of 3 seeds of 'w2' are lower bounds"),
            std::string::npos)
      << rf::summary_markdown(spec, r);
}

TEST(Fit, HeldOutTargetsArePredictedOverTheInterval) {
  std::vector<shpb::runner::PathError> errors;
  const double t2 = synthetic_dif(2e5, 1), t3 = synthetic_dif(2e5, 1);
  const rf::FitSpec spec = rf::parse_fit_spec(fit_file({{{"wave", "wave2"}, {"dif", t2}, {"sd", 0.05 * t2}},
                                                        {{"wave", "wave3"}, {"dif", t3}, {"hold_out", true}}},
                                                       {2, 3, 4}),
                                              errors);
  ASSERT_TRUE(errors.empty());
  SyntheticQueue q;
  const rf::FitResult r = rf::run_fit(spec, {}, std::ref(q));
  ASSERT_EQ(r.held_out.size(), 1u);
  const auto& h = r.held_out[0];
  ASSERT_TRUE(h.predicted_low && h.predicted_high);
  EXPECT_LT(*h.predicted_low, h.stat.mean);
  EXPECT_GT(*h.predicted_high, h.stat.mean);
  EXPECT_LT(*h.predicted_low, t3);  // the synthetic law is the same for both waves
  EXPECT_GT(*h.predicted_high, t3);
  EXPECT_EQ(r.points.back().purpose, "hold-out");
}

TEST(Fit, TwoTargetsGoThroughNlopt) {
  std::vector<shpb::runner::PathError> errors;
  const double a = 1.2 + 6e-6 * 4e5, b = a;  // two targets of the same law at 4e5, no seed noise
  const rf::FitSpec spec =
      rf::parse_fit_spec(fit_file({{{"wave", "wave1"}, {"dif", a}}, {{"wave", "wave2"}, {"dif", b}}}, {7}), errors);
  ASSERT_TRUE(errors.empty());
  struct Exact {
    int studies = 0;
    std::pair<int64_t, std::vector<TableRow>> operator()(const json& study) {
      const auto p = shpb::runner::plan_study(study, fake_scene_ops());
      std::vector<TableRow> rows;
      for (const auto& r : p.plan->runs) {
        TableRow t;
        t.state = "done";
        t.labels = r.labels;
        t.static_strength_MPa = 10.0;
        t.dynamic_strength_MPa = 10.0 * (1.2 + 6e-6 * r.labels["beta_n"].get<double>());
        rows.push_back(t);
      }
      return {++studies, rows};
    }
  } q;
  const rf::FitResult r = rf::run_fit(spec, {}, std::ref(q));
  EXPECT_NE(r.method.find("NLopt"), std::string::npos);
  EXPECT_NEAR(r.x[0], 4e5, 0.01 * 4e5) << r.stop_reason;
  EXPECT_EQ(r.points.back().purpose, "jacobian");
}

// The bound rule of an SHPB run (solver/scenes/bar_rig.hpp): measured at resolution scale 3 (the
// quick study, seed 1) the stress peaks 13-69 us before the incident pulse stops rising wherever the
// specimen breaks at its own strength, and 14-33 us after it where the pulse sets the peak.
TEST(DifBound, PeakAfterThePulseStopsRisingOrAtTheWindowEndIsALowerBound) {
  using shpb::solver::strength_bound;
  EXPECT_FALSE(strength_bound(475.7e-6, 488.3e-6, 600e-6).lower_bound);  // wave 1, 31.8e4 / 159e4
  const auto pulse = strength_bound(442.2e-6, 428.3e-6, 600e-6);         // wave 3, 25.4e4
  EXPECT_TRUE(pulse.lower_bound);
  EXPECT_NE(pulse.reason.find("after the incident pulse stopped rising at face a (428.3 us)"), std::string::npos)
      << pulse.reason;
  const auto window = strength_bound(399.5e-6, 428.3e-6, 400e-6);
  EXPECT_TRUE(window.lower_bound);
  EXPECT_NE(window.reason.find("end of the particle window (400 us)"), std::string::npos) << window.reason;
  EXPECT_TRUE(strength_bound(0, 0, 400e-6).lower_bound);  // a peak at the pulse's peak itself counts
}

// The bound slots of the result schema are optional (a solver may not report them), but a key given
// must carry the slot's unit.
TEST(DifBound, TheSchemaSlotsAreOptionalButTyped) {
  shpb::runner::ResultSchema schema = fake_result_schema();
  EXPECT_TRUE(shpb::runner::check_result_schema(schema).empty());
  schema.dif_lower_bound = {};
  schema.dif_bound_reason = {};
  EXPECT_TRUE(shpb::runner::check_result_schema(schema).empty());
  schema.dif_lower_bound = {"bound", "1"};
  const auto errors = shpb::runner::check_result_schema(schema);
  ASSERT_EQ(errors.size(), 1u);
  EXPECT_EQ(errors[0], "dif_lower_bound: unit is '1', the store keeps bool");
}

// The flag travels from result.json through the store into every table format and the summary.
TEST(DifBound, TheTableCarriesTheFlagInEveryFormat) {
  TempDir dir;
  shpb::runner::Store store(dir.path, fake_result_schema());
  const json spec = {
      {"base", {{"type", "fake"}}},
      {"rows",
       {{{"wave.preset", "wave3"}, {"contact.beta_n", 2e6}}, {{"wave.preset", "wave2"}, {"contact.beta_n", 0}}}},
      {"axes", {{{"path", "specimen.seed"}, {"values", {1, 2}}}}}};
  const auto id = store.catalog().submit(*shpb::runner::plan_study(spec, fake_scene_ops()).plan).study_id;
  shpb::runner::ComputeContext ctx;
  ctx.out_dir = dir.path / "attempt";
  fs::create_directories(ctx.out_dir);
  while (auto c = store.queue().claim("t", 10)) {
    const json r = fake_scene_ops().compute(c->scene, ctx);
    ASSERT_TRUE(store.queue().complete(*c, r, ""));
  }
  const shpb::runner::Table t{id, "bounds", store.reports().table_rows(id)};
  ASSERT_EQ(t.rows.size(), 4u);
  EXPECT_EQ(t.rows[0].dif_lower_bound, std::optional<bool>(true));
  EXPECT_EQ(t.rows[0].dif_bound_reason, "the fake pulse set the peak");
  EXPECT_EQ(t.rows[2].dif_lower_bound, std::optional<bool>(false));
  const auto render = [&](const char* f, bool summary = false) {
    return shpb::runner::render(*shpb::runner::find_table_writer(f), t, {summary});
  };
  EXPECT_NE(render("csv").find(",DIF,dif_is_lower_bound,"), std::string::npos);
  EXPECT_NE(render("csv").find(",6,true,"), std::string::npos) << render("csv");  // the fake: 20 (1 + 2) MPa / 10 MPa
  EXPECT_NE(render("md").find("| DIF is a lower bound |"), std::string::npos);
  EXPECT_NE(render("md").find("| yes |"), std::string::npos);
  EXPECT_NE(render("tex").find("DIF $\\geq$"), std::string::npos);
  const json j = json::parse(render("json"));
  EXPECT_EQ(j["runs"][0]["dif_is_lower_bound"], true);
  EXPECT_EQ(j["runs"][0]["dif_bound_reason"], "the fake pulse set the peak");
  EXPECT_EQ(j["runs"][2]["dif_bound_reason"], nullptr);
  EXPECT_EQ(j["summary"][0]["n_lower_bound"], 2);
  EXPECT_EQ(j["summary"][1]["n_lower_bound"], 0);
  EXPECT_NE(render("csv", true).find("\nwave3,2000000,0,2,2,"), std::string::npos) << render("csv", true);
}

// Closed loop with the real solver at resolution scale 4.5 (608 particles, the coarsest at which the
// disk still breaks with a seed spread of about 5 %; 0.3 s per SHPB run and 3 s per static reference
// of CPU): the target is seed 1's wave 2 DIF at beta' = 1.5e5 (its sd the measured per-run spread,
// 6 %); fitted on seeds 2-4, the interval must hold 1.5e5. Runs in-process (no store): statics once
// per packing.
TEST(Fit, ClosedLoopWithTheSolverRecoversBetaOnOtherSeeds) {
  SolverInProcess q;
  const auto evaluate = std::ref(q);
  json base = {{"type", "shpb_brazilian"}, {"specimen", small_specimen()}, {"wave", {{"preset", "wave2"}}}};
  const double known = 1.5e5;
  std::vector<shpb::runner::PathError> errors;
  json make = {{"name", "target"},
               {"base", base},
               {"targets", {{{"wave", "wave2"}, {"dif", 1.0}}}},
               {"seeds", {1}},
               {"parameters", {{{"path", "contact.beta_n"}, {"min", 0}, {"max", 1e6}, {"start", {known}}}}}};
  const rf::FitSpec maker = rf::parse_fit_spec(make, errors);
  ASSERT_TRUE(errors.empty());
  const auto target_rows = evaluate(rf::iteration_study(maker, "target", {{known}}, {0})).second;
  const double target = rf::read_study(maker, target_rows, {{known}}, {0})[0][0].mean;
  EXPECT_GT(target, 1.2);  // the rate term matters at this beta'
  json file = {{"name", "closed-loop"},
               {"base", base},
               {"targets", {{{"wave", "wave2"}, {"dif", target}, {"sd", 0.06 * target}}}},
               {"parameters", {{{"path", "contact.beta_n"}, {"min", 0}, {"max", 1e6}, {"start", {5e4, 2.5e5}}}}},
               {"seeds", {2, 3, 4}},
               {"max_iterations", 8}};
  const rf::FitSpec spec = rf::parse_fit_spec(file, errors);
  ASSERT_TRUE(errors.empty());
  const rf::FitResult r = rf::run_fit(spec, {}, evaluate);
  EXPECT_TRUE(r.converged) << r.stop_reason;
  EXPECT_LE(r.studies, 8);
  EXPECT_GT(r.half_width[0], 0);
  EXPECT_LT(r.half_width[0], 0.5 * known);  // an interval that says something
  EXPECT_LT(std::abs(r.x[0] - known), r.half_width[0])
      << "fitted " << r.x[0] << " +- " << r.half_width[0] << ", target DIF " << target;
  std::printf("closed loop: target DIF %.4g (seed 1, beta' %.4g); fitted on seeds 2-4: %.4g +- %.3g in %d studies\n",
              target, known, r.x[0], r.half_width[0], r.studies);
}

// Closed loop on tau (contact.rate_time_us, the filtered law's time constant) with beta' held at a
// known 3e5: the target is seed 1's wave 2 strength at tau = 12 us (scale 4.5, 608 particles; no
// static references, a strength target needs none); fitted on seeds 2-4 over [8, 20] us, where the
// strength falls with tau (63 / 36 / 25 MPa at 8 / 12 / 16 us, seeds 1-4: docs/model.md has the
// same peak near 8 us at scale 3), the interval must hold 12 us and be narrower than +-40 %.
TEST(Fit, ClosedLoopWithTheSolverRecoversTauWithBetaHeld) {
  SolverInProcess q;
  q.statics = false;
  const auto evaluate = std::ref(q);
  const double known = 12.0;
  json base = {{"type", "shpb_brazilian"},
               {"specimen", small_specimen()},
               {"contact", {{"beta_n", 3e5}, {"beta_s", 3e5}}},
               {"wave", {{"preset", "wave2"}}}};
  std::vector<shpb::runner::PathError> errors;
  const auto tau_only = [](double lo, double hi, const json& start) {
    return json::array({{{"path", "contact.rate_time_us"}, {"min", lo}, {"max", hi}, {"start", start}}});
  };
  json make = {{"name", "target"}, {"base", base},          {"targets", {{{"wave", "wave2"}, {"strength_MPa", 1.0}}}},
               {"seeds", {1}},     {"tied", json::array()}, {"parameters", tau_only(1, 40, {known})}};
  const rf::FitSpec maker = rf::parse_fit_spec(make, errors);
  ASSERT_TRUE(errors.empty()) << errors[0].path << ": " << errors[0].message;
  const auto target_rows = evaluate(rf::iteration_study(maker, "target", {{known}}, {0})).second;
  const double target = rf::read_study(maker, target_rows, {{known}}, {0})[0][0].mean;
  json file = {{"name", "closed-loop-tau"},
               {"base", base},
               {"targets", {{{"wave", "wave2"}, {"strength_MPa", target}, {"sd", 0.1 * target}}}},
               {"tied", json::array()},
               {"parameters", tau_only(8, 20, {9, 15})},
               {"seeds", {2, 3, 4}},
               {"max_iterations", 8}};
  const rf::FitSpec spec = rf::parse_fit_spec(file, errors);
  ASSERT_TRUE(errors.empty()) << errors[0].path << ": " << errors[0].message;
  const rf::FitResult r = rf::run_fit(spec, {}, evaluate);
  EXPECT_TRUE(r.converged) << r.stop_reason;
  EXPECT_LE(r.studies, 8);
  ASSERT_EQ(r.x.size(), 1u);
  EXPECT_GT(r.half_width[0], 0);
  EXPECT_LT(r.half_width[0], 0.4 * known);  // an interval that says something
  EXPECT_LT(std::abs(r.x[0] - known), r.half_width[0])
      << "fitted " << r.x[0] << " +- " << r.half_width[0] << " us, target " << target << " MPa";
  std::printf(
      "tau closed loop: target %.4g MPa (seed 1, tau %.3g us, beta' 3e5); fitted on seeds 2-4: %.4g +- %.3g us in "
      "%d studies, %d runs\n",
      target, known, r.x[0], r.half_width[0], r.studies, q.runs);
}

#ifdef FAKE_SHPB
// A fit killed (SIGKILL) once its second iteration's study is stored, then run again, answers as an
// uninterrupted fit does, and no run that had finished is computed again.
TEST(Fit, KilledFitResumesFromTheStoreWithTheSameAnswer) {
  const json file = {{"name", "resume"},
                     {"base", {{"type", "fake"}, {"fake", {{"sleep_s", 0.2}}}}},
                     {"targets", {{{"wave", "wave1"}, {"dif", 2.9}}}},
                     {"parameters", {{{"path", "contact.beta_n"}, {"min", 0}, {"max", 3e6}, {"start", {1e5, 2e5}}}}},
                     {"seeds", {1, 2}}};
  FakeEnv whole;
  whole.fresh_output = true;
  ASSERT_EQ(whole.run({"fit", whole.study(file, "fit.json").string(), "--workers", "2", "--lease", "1", "--json"}, 120),
            0)
      << whole.stderr_text();
  const json expected = json::parse(whole.stdout_text());
  // DIF = 2 (1 + beta_n / 1e6) in the fake solver: 2.9 at 4.5e5.
  EXPECT_NEAR(expected["parameters"][0]["value"].get<double>(), 4.5e5, 1.0);

  FakeEnv e;
  e.fresh_output = true;
  const std::string path = e.study(file, "fit.json").string();
  const pid_t fit = e.start({"fit", path, "--workers", "1", "--lease", "1", "--json"});
  ASSERT_GT(fit, 0);
  {
    shpb::runner::Store store(e.data(), fake_result_schema());
    // The second study is stored: the first iteration is whole.
    ASSERT_TRUE(wait_until([&] { return store.catalog().list().size() >= 2; }, 60)) << e.stderr_text();
  }
  kill_and_reap(fit);
  const std::map<int64_t, int> before = e.executions();
  ASSERT_EQ(e.run({"fit", path, "--workers", "2", "--lease", "1", "--json"}, 120), 0) << e.stderr_text();
  const json resumed = json::parse(e.stdout_text());
  EXPECT_EQ(resumed["parameters"], expected["parameters"]);
  EXPECT_EQ(resumed["fitted"], expected["fitted"]);
  EXPECT_EQ(resumed["studies"], expected["studies"]);
  shpb::runner::Store store(e.data(), fake_result_schema());
  shpb::runner::Store reference(whole.data(), fake_result_schema());
  EXPECT_EQ(store.reports().count_runs(), reference.reports().count_runs());
  EXPECT_EQ(store.reports().count_runs({"done"}), store.reports().count_runs());
  // Every run finished before the kill ran once; at most the one in flight at the kill ran twice.
  int twice = 0;
  for (const auto& [run, n] : e.executions()) {
    if (before.count(run) && store.reports().run_state(run) == "done" && n > 1) ++twice;
    EXPECT_LE(n, 2) << "run " << run;
  }
  EXPECT_LE(twice, 1);
  EXPECT_LT(resumed["runs_computed"].get<int>(), expected["runs_computed"].get<int>());
}

// Resolution: the fake's rate term falls with finer particles as 1 / (1 + 0.12 (4 - s)) (the size of
// the measured change: beta' about 12 % higher at scale 3 than at 4 for the same DIF), so the
// direct fit at scale 3 lies 12 % above the fit at scale 4. One --correct-at-scale 3 step from the
// coarse fit (its slope, one measurement at scale 3, one step) lands within 2 % of the direct fit:
// the step's error is the slope's change with the scale (here 1 - 1 / 1.12 of it).
TEST(Fit, CorrectAtScaleLandsOnTheDirectFitAtThatScale) {
  const auto file = [](double scale) {
    return json{{"name", "scale-" + std::to_string(static_cast<int>(scale))},
                {"base", {{"type", "fake"}, {"specimen", {{"resolution_scale", scale}}}}},
                {"targets", {{{"wave", "wave1"}, {"dif", 2.9}}}},
                {"parameters", {{{"path", "contact.beta_n"}, {"min", 0}, {"max", 3e6}, {"start", {1e5, 2e5}}}}},
                {"seeds", {1, 2}}};
  };
  FakeEnv e;
  e.fresh_output = true;
  ASSERT_EQ(e.run({"fit", e.study(file(4), "coarse.json").string(), "--correct-at-scale", "3", "--json"}, 120), 0)
      << e.stderr_text();
  const json coarse = json::parse(e.stdout_text());
  ASSERT_EQ(e.run({"fit", e.study(file(3), "direct.json").string(), "--json"}, 120), 0) << e.stderr_text();
  const json direct = json::parse(e.stdout_text());
  const double x4 = coarse["parameters"][0]["value"], x3 = direct["parameters"][0]["value"];
  const double corrected = coarse["correction"]["x"][0];
  EXPECT_NEAR(x4, 4.5e5, 1.0);        // DIF 2 (1 + beta / 1e6) = 2.9 at scale 4
  EXPECT_NEAR(x3, 4.5e5 * 1.12, 60);  // and 1.12 x that at scale 3 (4 significant digits)
  EXPECT_NEAR(corrected, x3, 0.02 * x3) << "coarse " << x4 << ", corrected " << corrected << ", direct " << x3;
  EXPECT_GT(std::abs(x4 - x3), 0.1 * x3);  // the correction is needed
  EXPECT_EQ(coarse["block"]["contact"]["beta_n"], corrected);
  EXPECT_EQ(coarse["correction"]["resolution_scale"], 3.0);
}

TEST(Fit, BadFitFileIsAUsageErrorAndStoresNothing) {
  FakeEnv e;
  e.fresh_output = true;
  const json bad = {{"base", {{"type", "fake"}, {"wave", {{"preset", "wave9"}}}}}, {"targets", {{{"dif", 2.0}}}}};
  EXPECT_EQ(e.run({"fit", e.study(bad, "bad.json").string()}), 2);
  EXPECT_NE(e.stderr_text().find("/base/wave/preset"), std::string::npos) << e.stderr_text();
  EXPECT_NE(e.stderr_text().find("shpb fit: "), std::string::npos);
  EXPECT_FALSE(fs::exists(e.data() / "shpb.sqlite"));
  // A record target's record resolves relative to the fit file: a missing one is named with its path.
  const json missing = {{"base", {{"type", "fake"}}}, {"targets", {{{"record", "nowhere/record.json"}}}}};
  EXPECT_EQ(e.run({"fit", e.study(missing, "missing.json").string()}), 2);
  EXPECT_NE(
      e.stderr_text().find("/targets/0/record: " + (e.dir.path / "nowhere" / "record.json").string() + ": cannot open"),
      std::string::npos)
      << e.stderr_text();
  EXPECT_FALSE(fs::exists(e.data() / "shpb.sqlite"));
}
#endif
