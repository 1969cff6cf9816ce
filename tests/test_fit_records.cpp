// shpb fit on lab records (runner/fit.hpp record targets, api/cli_fit.cpp read_record_target): a
// record target's checks and errors by path, the transmitted-RMS objective on a synthetic law, and
// the closed loop: a simulation's bar gauges written as a lab record at known beta', imported,
// fitted on other packings with the real solver.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <fstream>
#include <map>

#include "api/cli_fit.hpp"
#include "runner/fit.hpp"
#include "runner/study.hpp"
#include "solver/records/lab_record.hpp"
#include "tests/fake_scene_ops.hpp"
#include "tests/fit_test_util.hpp"
#include "tests/record_test_util.hpp"
#include "tests/service_test_util.hpp"

using nlohmann::json;
using namespace shpb::testing;
using namespace shpb::testing::fit_test;
namespace rf = shpb::runner::fit;
using shpb::runner::TableRow;
namespace lab_sim = shpb::testing::lab;

// A record target's checks: its keys belong to records, its path and its analysis are named by
// their path in the fit file, and a bad record changes nothing else.
TEST(FitRecords, BadRecordTargetsAreNamedByTheirPath) {
  std::vector<shpb::runner::PathError> errors;
  rf::FitSpec spec =
      rf::parse_fit_spec({{"base", {{"type", "shpb_brazilian"}}},
                          {"targets",
                           {{{"record", "lab/record.json"}, {"dif", 2.0}},
                            {{"record", "lab/record.json"}, {"wave", "wave2"}},
                            {{"record", 7}},
                            {{"record", "lab/record.json"}, {"transmitted_rms", -1}, {"analysis", {{"bogus", 1}}}},
                            {{"wave", "wave2"}, {"dif", 2.0}, {"transmitted_rms", 1}}}}},
                         errors);
  std::map<std::string, std::string> by_path;
  for (const auto& e : errors) by_path[e.path] = e.message;
  EXPECT_NE(by_path["/targets/0/dif"].find("matches the record's strength"), std::string::npos);
  EXPECT_TRUE(by_path.count("/targets/1/wave"));
  EXPECT_NE(by_path["/targets/2/record"].find("expected the path of an imported record's record.json"),
            std::string::npos);
  EXPECT_EQ(by_path["/targets/3/transmitted_rms"], "expected a weight in [0, 1e6], got -1");
  EXPECT_TRUE(by_path.count("/targets/3/analysis/bogus"));
  EXPECT_NE(by_path["/targets/4/transmitted_rms"].find("belongs to a record target"), std::string::npos);
  EXPECT_EQ(errors.size(), 6u);
  // The record resolves relative to the fit file's folder; a missing one is named with its path.
  TempDir dir;
  errors.clear();
  spec = rf::parse_fit_spec({{"base", {{"type", "shpb_brazilian"}}},
                             {"targets",
                              {{{"label", "a"}, {"record", "nowhere/record.json"}},
                               {{"label", "b"}, {"record", "nowhere"}, {"analysis", {{"stress", "sideways"}}}}}}},
                            errors);
  ASSERT_TRUE(errors.empty());
  rf::resolve_record_targets(spec, dir.path.string(), shpb::api::read_record_target, errors);
  ASSERT_EQ(errors.size(), 2u);
  EXPECT_EQ(errors[0].path, "/targets/0/record");
  EXPECT_NE(errors[0].message.find((dir.path / "nowhere" / "record.json").lexically_normal().string()),
            std::string::npos)
      << errors[0].message;
  EXPECT_EQ(errors[1].path, "/targets/1/analysis/stress");
  EXPECT_EQ(errors[1].message, "expected one of back, front, mean, got \"sideways\"");
  EXPECT_TRUE(spec.targets[0].set.empty());  // nothing set from a record that was not read
}

// The transmitted-RMS term takes a record target through NLopt, and its interval is the sandwich
// of the objective's weights: a synthetic strength law 10 (1.2 + 6e-6 beta') whose target is its
// value at 3e5, and an RMS that is least at 3e5 (|beta' - 3e5| / 1e6 + 0.05, with a +-2 % seed factor).
TEST(FitRecords, TheTransmittedRmsTermIsMinimisedWithTheStrength) {
  struct Queue {
    int studies = 0;
    bool report_rms = true;
    std::pair<int64_t, std::vector<TableRow>> operator()(const json& study) {
      const auto p = shpb::runner::plan_study(study, fake_scene_ops());
      std::vector<TableRow> rows;
      for (const auto& r : p.plan->runs) {
        const double b = r.labels["beta_n"].get<double>();
        const int seed = r.labels["seed"].get<int>();
        TableRow t;
        t.state = "done";
        t.labels = r.labels;
        t.dynamic_strength_MPa = 10.0 * synthetic_dif(b, seed);
        if (report_rms) t.record_transmitted_rms = (std::abs(b - 3e5) / 1e6 + 0.05) * (1 + 0.02 * std::sin(2.3 * seed));
        rows.push_back(t);
      }
      return {++studies, rows};
    }
  } q;
  std::vector<shpb::runner::PathError> errors;
  rf::FitSpec spec = rf::parse_fit_spec(fit_file({{{"wave", "wave2"}, {"strength_MPa", 1.0}}}, {2, 3, 4}), errors);
  ASSERT_TRUE(errors.empty());
  rf::Target& t = spec.targets[0];  // as resolve_record_targets leaves a record target (fake scene)
  t.record = "/lab/record.json";
  t.rms_weight = 4.0;
  t.value = 10.0 * synthetic_dif(3e5, 1);
  t.sd = 0.05 * t.value;
  spec.max_iterations = 25;
  const rf::FitResult r = rf::run_fit(spec, {}, std::ref(q));
  EXPECT_NE(r.method.find("NLopt LN_COBYLA"), std::string::npos) << r.method;
  EXPECT_NE(r.method.find("transmitted RMS"), std::string::npos);
  EXPECT_NE(r.interval_method.find("A^-1 B A^-1"), std::string::npos);
  ASSERT_EQ(r.x.size(), 1u);
  EXPECT_NEAR(r.x[0], 3e5, 0.1 * 3e5) << r.stop_reason;
  EXPECT_GT(r.half_width[0], 0);
  EXPECT_LT(std::abs(r.x[0] - 3e5), r.half_width[0]) << r.x[0] << " +- " << r.half_width[0];
  ASSERT_EQ(r.fitted.size(), 1u);
  EXPECT_NEAR(r.fitted[0].stat.rms_mean, 0.05, 0.05);
  EXPECT_NE(rf::summary_markdown(spec, r).find("transmitted RMS"), std::string::npos);
  // Runs that report no RMS (not record-driven) stop the fit with the reason, not NLopt's "failure".
  Queue none;
  none.report_rms = false;
  try {
    rf::run_fit(spec, {}, std::ref(none));
    ADD_FAILURE() << "a fit on an RMS its runs do not report went on";
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find("weighs the transmitted RMS, but its runs report none"), std::string::npos)
        << e.what();
  }
}

// Closed loop on a lab record: a record-driven-to-be Brazilian run at beta' = 1.5e5 on packing seed 1
// (resolution scale 4.5, 608 particles, the full particle window) writes its bar gauges as a lab
// file (tests/record_test_util.hpp: volts, offsets, noise, bending, decimal comma); imported, it is
// the target ({"record": ...}: its strength by the record's analysis); fitted on seeds 2-4, each
// run driven by the record's pulse, the interval must hold 1.5e5 and be narrower than +-50 %.
// With SHPB_FIT_EXAMPLE_DIR set the record, its description and the import are kept there
// (studies/fit/record-fit.json works on them; docs/calibration.md).
TEST(FitRecords, ClosedLoopOnALabRecordRecoversBetaOnOtherSeeds) {
  namespace rec = shpb::solver::records;
  const double known = 1.5e5;
  const json specimen = small_specimen(nullptr);
  json lab = {{"type", "shpb_brazilian"},
              {"specimen", specimen},
              {"contact", {{"beta_n", known}, {"beta_s", known}}},
              {"wave", {{"preset", "wave2"}}},
              {"bars", {{"stop_drop", 0.0}}}};
  lab["specimen"]["seed"] = 1;
  const lab_sim::Simulated sim = lab_sim::simulate(lab);
  SolverInProcess q;
  q.statics = false;
  fs::path keep = q.dir.path / "example";
  if (const char* k = std::getenv("SHPB_FIT_EXAMPLE_DIR")) keep = k;
  fs::create_directories(keep);
  json dj = lab_sim::description();
  dj["specimen"]["type"] = "brazilian";
  const std::string text = lab_sim::make_record(sim, 2e-4);
  std::ofstream(keep / "lab1.txt") << text;
  std::ofstream(keep / "lab1-descr.json") << dj.dump(2) << "\n";
  const rec::RecordDescription d = rec::parse_description(dj, "lab1-descr.json");
  rec::write_import(rec::import_record(rec::read_record_text(text, d, "lab1.txt"), d), d, keep / "lab1", "lab1.txt");
  const rf::RecordData measured = shpb::api::read_record_target((keep / "lab1" / "record.json").string(), {});
  EXPECT_NEAR(measured.strength_MPa, sim.field("dynamic_strength_MPa"), 0.01 * sim.field("dynamic_strength_MPa"));
  json file = {{"name", "record-fit"},
               {"base", {{"type", "shpb_brazilian"}, {"specimen", specimen}}},
               {"targets", {{{"label", "lab record 1"}, {"record", "lab1"}, {"sd", 0.06 * measured.strength_MPa}}}},
               {"parameters", {{{"path", "contact.beta_n"}, {"min", 0}, {"max", 1e6}, {"start", {5e4, 2.5e5}}}}},
               {"seeds", {2, 3, 4}},
               {"max_iterations", 8}};
  std::ofstream(keep / "record-fit.json") << file.dump(2) << "\n";
  std::vector<shpb::runner::PathError> errors;
  rf::FitSpec spec = rf::parse_fit_spec(file, errors);
  rf::resolve_record_targets(spec, keep.string(), shpb::api::read_record_target, errors);
  ASSERT_TRUE(errors.empty()) << errors[0].path << ": " << errors[0].message;
  EXPECT_EQ(spec.targets[0].value, measured.strength_MPa);
  EXPECT_EQ(spec.targets[0].set["wave"]["record"], (keep / "lab1" / "record.json").lexically_normal().string());
  EXPECT_EQ(spec.targets[0].set["type"], "shpb_brazilian");
  EXPECT_FALSE(spec.targets[0].set.contains("specimen.resolution_scale"));  // the base's
  const rf::FitResult r = rf::run_fit(spec, {}, std::ref(q));
  EXPECT_TRUE(r.converged) << r.stop_reason;
  EXPECT_LE(r.studies, 8);
  EXPECT_GT(r.half_width[0], 0);
  EXPECT_LT(r.half_width[0], 0.5 * known);
  EXPECT_LT(std::abs(r.x[0] - known), r.half_width[0])
      << "fitted " << r.x[0] << " +- " << r.half_width[0] << ", target " << measured.strength_MPa << " MPa";
  ASSERT_EQ(r.fitted.size(), 1u);
  EXPECT_TRUE(std::isfinite(r.fitted[0].stat.rms_mean));  // the record-driven runs report it
  EXPECT_LT(r.fitted[0].stat.rms_mean, 0.3);
  std::printf(
      "record closed loop: target %.4g MPa (seed 1, beta' %.4g); fitted on seeds 2-4: %.4g +- %.3g in %d "
      "studies, %d runs; transmitted RMS at the answer %.3g of the recorded peak\n",
      measured.strength_MPa, known, r.x[0], r.half_width[0], r.studies, q.runs, r.fitted[0].stat.rms_mean);
}

// The resolution is the fit's: a record target runs at the base's specimen.resolution_scale (the
// record's own scale, from its import, is not copied), a base that leaves the scale to its default 1
// while the record was imported at 4.5 is refused at /targets/0/record naming both, and the correction
// step's scale overrides a target's own setting in every row.
TEST(FitRecords, ARecordTargetRunsAtTheFitsResolution) {
  const rf::RecordReader reader = [](const std::string&, const json&) {
    rf::RecordData d;
    d.scene = {{"type", "shpb_brazilian"}, {"specimen", {{"diameter_mm", 12.7}, {"resolution_scale", 4.5}}}};
    d.strength_MPa = 20.0;
    d.strain_rate_2_per_s = 30.0;
    return d;
  };
  const auto spec_with = [&](const json& base, std::vector<shpb::runner::PathError>& errors) {
    json file = {{"base", base}, {"targets", {{{"label", "lab"}, {"record", "lab1"}}}}};
    rf::FitSpec spec = rf::parse_fit_spec(file, errors);
    rf::resolve_record_targets(spec, "/tmp", reader, errors);
    return spec;
  };
  std::vector<shpb::runner::PathError> errors;
  spec_with({{"type", "shpb_brazilian"}}, errors);
  ASSERT_EQ(errors.size(), 1u);
  EXPECT_EQ(errors[0].path, "/targets/0/record");
  EXPECT_NE(errors[0].message.find("specimen.resolution_scale 4.5"), std::string::npos) << errors[0].message;
  EXPECT_NE(errors[0].message.find("default 1"), std::string::npos) << errors[0].message;

  errors.clear();
  rf::FitSpec spec = spec_with({{"type", "shpb_brazilian"}, {"specimen", {{"resolution_scale", 6.0}}}}, errors);
  ASSERT_TRUE(errors.empty()) << errors[0].path << ": " << errors[0].message;
  EXPECT_FALSE(spec.targets[0].set.contains("specimen.resolution_scale"));
  EXPECT_EQ(spec.targets[0].set["specimen.diameter_mm"], 12.7);  // the record's size, the base's scale
  EXPECT_EQ(spec.targets[0].value, 20.0);

  spec.targets[0].set["specimen.resolution_scale"] = 5.0;  // a target's own setting
  const json study = rf::iteration_study(spec, "correction", {{1e5}}, {0}, {{"specimen.resolution_scale", 3.0}});
  EXPECT_EQ(study["base"]["specimen"]["resolution_scale"], 3.0);
  ASSERT_EQ(study["rows"].size(), 1u);
  EXPECT_EQ(study["rows"][0]["specimen.resolution_scale"], 3.0);
}
