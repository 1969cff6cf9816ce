// shpb_brazilian: the dynamic Brazilian test of the paper (Table 7). The disk (axis z) between the
// bars (along x): sigma_t(t) = 2 P(t) / (pi D t) with P = F_b (Eqs. 4, 5b), its peak the dynamic
// tensile strength, the strain rates by the paper's three methods (analysis.hpp
// analyse_brazilian), DIF against static_brazilian of the same packing. Keys: the bar rig's
// ("wave", "bars"), none of its own.
#include "solver/scenes/bar_rig.hpp"
#include "solver/scenes/kind_names.hpp"

namespace shpb::solver::kinds {

namespace {

RunRecord run(const Scene& s, World world, const RunContext& context) {
  RunRecord rec;
  const BarRun bars = run_bars(s, world, rec, context);
  const BrazilianResult r = analyse_brazilian(
      bars.face_forces.force_b_N,
      BrazilianSpecimen{s.specimen.diameter, s.specimen.thickness, s.contact.rock_modulus, s.contact.rock_poisson});
  add_bar_results(rec, bars,
                  DynamicResult{&r.tensile_stress_Pa,
                                r.tensile_strength_Pa,
                                {r.strain_rate_1_per_s, r.strain_rate_2_per_s, r.strain_rate_3_per_s},
                                r.loading_rate_Pa_s});
  add_field(rec, "tau_prime_us", r.tau_prime_s * 1e6);
  add_field(rec, "fit_window_us", std::vector<double>{r.fit_start_s * 1e6, r.fit_end_s * 1e6});
  add_field(rec, "peak_time_us", r.peak_time_s * 1e6);
  return rec;
}

}  // namespace

const SceneKind& shpb_brazilian_kind() {
  static const SceneKind kind{
      .name = kind_names::kShpbBrazilian,
      .summary = "Brazilian disk between the bars: dynamic TS, three strain rates, DIF",
      .rig = TestRig::bars,
      .static_reference = kind_names::kStaticBrazilian,
      .validate = &validate_bar_scene,
      .run = &run,
  };
  return kind;
}

}  // namespace shpb::solver::kinds
