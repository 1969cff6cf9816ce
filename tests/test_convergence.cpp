// test_convergence.cpp (ctest label `convergence`): the beta' > 0 strength converges in the time step
// under the filtered rate law (solver/laws/filtered_bond.hpp), and does not under the paper's
// instantaneous one. Brazilian SHPB at resolution scale 3 (2,052 particles), solver.dt_safety 0.8,
// 0.4 (the SHPB default), 0.2, 0.1: wave 2 at beta' = 31.8e4 and wave 3 at beta' = 159e4 (the
// extreme row), seeds 1-3.
// And the DIF of one row at resolution scales 3 and 2, and the static strength at three steps.
//
// What "converges" can mean here: a run's peak is set by a chaotic cascade of breaks, so two runs
// that differ in anything (the step, the seed) differ by a few per cent even where nothing
// systematic changes (measured at s = 3: dt_safety 0.09-0.11 moves a wave 2 strength by +-2-3 %, the
// seeds by +-5 %). The test therefore compares seed means: each halving of the step may change the
// mean by at most 1 % plus two standard errors of the difference (from the seeds' spread), and never
// by more than 4 %; the instantaneous law, for contrast, loses more than 10 % per halving.
// docs/model.md, "The rate velocity", gives the measured table and a stricter per-run criterion.
#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "solver/run_scene.hpp"
#include "solver/scenes/scene.hpp"

using nlohmann::json;
namespace fs = std::filesystem;

namespace {

constexpr double kDtSafety[] = {0.8, 0.4, 0.2, 0.1};

struct Mean {
  double mean = 0.0, se = 0.0;  // seed mean and its standard error (MPa)
};

// The dynamic strengths of one row at every step, for each seed: strength[dt][seed].
std::vector<std::vector<double>> strengths(const std::string& wave, double beta, const std::string& rate_velocity,
                                           const std::vector<int>& seeds) {
  const fs::path tmp =
      fs::temp_directory_path() / ("shpb_convergence_" + wave + "_" + rate_velocity + "_" + std::to_string(::getpid()));
  fs::remove_all(tmp);
  std::vector<std::vector<double>> out;
  for (double dts : kDtSafety) {
    std::vector<double> row;
    for (int seed : seeds) {
      const json scene = {{"type", "shpb_brazilian"},
                          {"specimen", {{"preset", "paper"}, {"resolution_scale", 3}, {"seed", seed}}},
                          {"contact", {{"beta_n", beta}, {"beta_s", beta}, {"rate_velocity", rate_velocity}}},
                          {"wave", {{"preset", wave}}},
                          {"solver", {{"dt_safety", dts}}}};
      shpb::solver::RunOptions options;
      options.out_dir = tmp / "run";
      options.packing_cache = tmp / "packings";  // one genesis per seed
      const json r = shpb::solver::run_scene(scene, options);
      row.push_back(r.at("dynamic_strength_MPa").get<double>());
    }
    out.push_back(row);
  }
  fs::remove_all(tmp);
  return out;
}

Mean mean_of(const std::vector<double>& v) {
  double m = 0.0;
  for (double x : v) m += x;
  m /= static_cast<double>(v.size());
  double ss = 0.0;
  for (double x : v) ss += (x - m) * (x - m);
  const double sd = v.size() > 1 ? std::sqrt(ss / static_cast<double>(v.size() - 1)) : 0.0;
  return {m, sd / std::sqrt(static_cast<double>(v.size()))};
}

void expect_converged(const std::string& wave, double beta) {
  const auto s = strengths(wave, beta, "filtered", {1, 2, 3});
  for (std::size_t k = 0; k + 1 < s.size(); ++k) {
    const Mean a = mean_of(s[k]), b = mean_of(s[k + 1]);
    const double change = std::abs(b.mean - a.mean), noise = 2.0 * std::hypot(a.se, b.se);
    const double rel = change / a.mean;
    EXPECT_LT(change, 0.01 * a.mean + noise)
        << wave << ": dt_safety " << kDtSafety[k] << " -> " << kDtSafety[k + 1] << " moves the seed mean from "
        << a.mean << " to " << b.mean << " MPa (" << 100 * rel << " %), beyond 1 % + two standard errors (" << noise
        << " MPa)";
    EXPECT_LT(rel, 0.04) << wave << ": dt_safety " << kDtSafety[k] << " -> " << kDtSafety[k + 1];
    std::printf("%s beta' %.3g: dt_safety %.1f -> %.1f: %.2f -> %.2f MPa (%+.2f %%, noise %.2f MPa)\n", wave.c_str(),
                beta, kDtSafety[k], kDtSafety[k + 1], a.mean, b.mean, 100 * (b.mean - a.mean) / a.mean, noise);
  }
}

}  // namespace

TEST(Convergence, FilteredLawWave2Beta31_8e4) { expect_converged("wave2", 318000); }

TEST(Convergence, FilteredLawWave3Beta159e4) { expect_converged("wave3", 1590000); }

// The contrast that makes the two tests above mean something: the paper's instantaneous law loses
// a fifth of its strength at each halving of the step (measured 30.7, 24.5, 19.0, 15.8 MPa).
TEST(Convergence, InstantaneousLawDoesNotConverge) {
  const auto s = strengths("wave2", 318000, "instantaneous", {1});
  for (std::size_t k = 0; k + 1 < s.size(); ++k)
    EXPECT_LT(s[k + 1][0], 0.9 * s[k][0]) << "dt_safety " << kDtSafety[k] << " -> " << kDtSafety[k + 1];
}

// Resolution: the DIF of the same row at resolution scales 3 and 2 (2,052 and 6,925 particles),
// each run's strength over the static Brazilian strength of its own packing, seeds 1-3. The
// strengths themselves move with the resolution (static TS 10.3 MPa at s = 3, 9.4 at s = 2; wave 2
// at beta' = 31.8e4: 63.8 and 53.8 MPa), the DIF much less: measured 6.19 +- 0.16 (s = 3) and
// 5.74 +- 0.28 (s = 2) at the default step (dt_safety 0.4), 6.20 +- 0.22 and 5.70 +- 0.14 at 0.8,
// seed mean +- standard error. The test asks that the seed means differ by
// less than two standard errors of the difference plus 5 %; it is a statement about this pair of
// scales only (docs/model.md: at the paper's resolution the same row gives 5.18).
TEST(Convergence, DifAgreesAtResolutionScales3And2) {
  const fs::path tmp = fs::temp_directory_path() / ("shpb_convergence_scales_" + std::to_string(::getpid()));
  fs::remove_all(tmp);
  auto difs = [&](double scale) {
    std::vector<double> out;
    for (int seed : {1, 2, 3}) {
      const json specimen = {{"preset", "paper"}, {"resolution_scale", scale}, {"seed", seed}};
      // One set of micro-parameters at both scales (the scale-3 calibration): the resolution scale's
      // own rule, not the per-scale defaults (calibrated_contacts()), is what this test is about.
      const shpb::solver::CalibratedContact c = shpb::solver::calibrated_contacts().back();
      const json contact = {{"kn_MN_per_m", c.kn / 1e6}, {"ks_MN_per_m", c.ks / 1e6}, {"nb_N", c.nb}, {"sb_N", c.sb}};
      shpb::solver::RunOptions options;
      options.out_dir = tmp / "run";
      options.packing_cache = tmp / "packings";  // the static and the dynamic run share one genesis
      const json st = shpb::solver::run_scene(
          {{"type", "static_brazilian"}, {"specimen", specimen}, {"contact", contact}}, options);
      json rate = contact;
      rate["beta_n"] = 318000;
      rate["beta_s"] = 318000;
      const json dy = shpb::solver::run_scene(
          {{"type", "shpb_brazilian"}, {"specimen", specimen}, {"contact", rate}, {"wave", {{"preset", "wave2"}}}},
          options);
      out.push_back(dy.at("dynamic_strength_MPa").get<double>() / st.at("peak_stress_MPa").get<double>());
    }
    return out;
  };
  const Mean s3 = mean_of(difs(3.0)), s2 = mean_of(difs(2.0));
  fs::remove_all(tmp);
  const double change = std::abs(s2.mean - s3.mean), noise = 2.0 * std::hypot(s2.se, s3.se);
  std::printf("wave2 beta' 31.8e4 DIF: s = 3 %.3f +- %.3f, s = 2 %.3f +- %.3f (noise %.3f)\n", s3.mean, s3.se, s2.mean,
              s2.se, noise);
  EXPECT_LT(change, noise + 0.05 * s3.mean) << "DIF " << s3.mean << " at s = 3 against " << s2.mean << " at s = 2";
}

// The static reference runs at the static kind's own default step (dt_safety 0.8), whatever step
// the SHPB run takes (run_scene.hpp static_reference_scene): the quasi-static strength does not
// depend on it. Measured (static Brazilian, scale 3, seed 1): 10.509 / 10.517 / 10.523 MPa at
// dt_safety 0.8 / 0.4 / 0.2, +0.08 % and +0.05 % per halving. The test asks less than 0.5 % per
// halving. That an SHPB scene at any step names this same reference is checked by
// SceneJson.StaticReferenceSharesThePacking.
TEST(Convergence, StaticStrengthDoesNotDependOnTheStep) {
  const fs::path tmp = fs::temp_directory_path() / ("shpb_convergence_static_" + std::to_string(::getpid()));
  fs::remove_all(tmp);
  std::vector<double> ts;
  for (double dts : {0.8, 0.4, 0.2}) {
    shpb::solver::RunOptions options;
    options.out_dir = tmp / "run";
    options.packing_cache = tmp / "packings";
    const json r = shpb::solver::run_scene({{"type", "static_brazilian"},
                                            {"specimen", {{"preset", "paper"}, {"resolution_scale", 3}, {"seed", 1}}},
                                            {"solver", {{"dt_safety", dts}}}},
                                           options);
    ts.push_back(r.at("peak_stress_MPa").get<double>());
  }
  fs::remove_all(tmp);
  for (std::size_t k = 0; k + 1 < ts.size(); ++k)
    EXPECT_LT(std::abs(ts[k + 1] - ts[k]), 0.005 * ts[k])
        << "halving " << k << ": " << ts[k] << " -> " << ts[k + 1] << " MPa";
  std::printf("static Brazilian TS at dt_safety 0.8 / 0.4 / 0.2: %.3f / %.3f / %.3f MPa\n", ts[0], ts[1], ts[2]);
}
