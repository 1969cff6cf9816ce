// shpb_compression: the dynamic compression test (the paper's Fig. 10 and Fig. 18). The cylinder,
// its axis turned from z to x (along the bars): sigma(t) = F_b / A_s, its peak the dynamic UCS, the
// 1-wave strain rate 2 c eps_R / L_s at the peak and its mean over the loading phase (analysis.hpp
// analyse_compression), method 3's place taken by the stress rate over E_s; DIF against static_ucs
// of the same packing. Keys: the bar rig's ("wave", "bars"), none of its own.
#include "solver/scenes/bar_rig.hpp"
#include "solver/scenes/kind_names.hpp"

namespace shpb::solver::kinds {

namespace {

RunRecord run(const Scene& s, World world, const RunContext& context) {
  RunRecord rec;
  const BarRun bars = run_bars(s, world, rec, context);
  const CompressionResult r =
      analyse_compression(bars.face_forces.force_b_N, bars.face_strains.reflected, bars.bar_wave_speed,
                          CompressionSpecimen{s.specimen.diameter, s.specimen.thickness});
  // Method 2 of the Brazilian analysis applied to the stress history: slope / E_s.
  const double tp = r.peak_time_s, ts = r.start_time_s;
  const double loading_rate = tp > ts ? r.strength_Pa / (tp - ts) : 0.0;
  add_bar_results(
      rec, bars,
      DynamicResult{&r.stress_Pa,
                    r.strength_Pa,
                    {r.strain_rate_at_peak_1_per_s, r.mean_strain_rate_1_per_s, loading_rate / s.contact.rock_modulus},
                    loading_rate});
  add_field(rec, "peak_time_us", r.peak_time_s * 1e6);
  return rec;
}

}  // namespace

const SceneKind& shpb_compression_kind() {
  static const SceneKind kind{
      .name = kind_names::kShpbCompression,
      .summary = "cylinder between the bars, axis along them: dynamic UCS, strain rate, DIF",
      .rig = TestRig::bars,
      .static_reference = kind_names::kStaticUcs,
      .axis_along_x = true,
      .validate = &validate_bar_scene,
      .run = &run,
  };
  return kind;
}

}  // namespace shpb::solver::kinds
