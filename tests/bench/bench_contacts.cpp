// Google Benchmark cases for World::step on bonded specimens of the paper's 12.7 x 12.7 mm size:
// small (radii x4, ~600 spheres) and medium (radii x2, ~5,000 spheres), genesis at 0.5 GPa so the
// set-up stays short (the 4.28 GPa figures come from `shpb bench`, see docs/performance.md). Table 2 contact
// parameters, beta' = 0, no damping, a 0.01 m/s random velocity field, dt = 0.8 dt_crit.
// Counters: ns per contact-step of the whole step and particle-steps per second.
#include <benchmark/benchmark.h>

#include <cstdint>
#include <map>
#include <random>

#include "solver/dem/packing.hpp"
#include "solver/dem/timestep.hpp"

using namespace shpb::solver;

namespace {

SpecimenSpec spec_for(int radius_factor) {
  SpecimenSpec s = paper_specimen();
  s.radius_min *= radius_factor;
  s.radius_max *= radius_factor;
  s.genesis_pressure = 0.5e9;
  return s;
}

const Packing& packing_for(int radius_factor) {
  static std::map<int, Packing> cache;
  auto it = cache.find(radius_factor);
  if (it == cache.end()) it = cache.emplace(radius_factor, generate_packing(spec_for(radius_factor), kTable2Kn)).first;
  return it->second;
}

World shaken_world(int radius_factor) {
  WorldParams wp;
  wp.law = ContactLaw{10.4e6, 3.82e6, 0.9, 4.1, 0.5, 0.0, 0.0};
  wp.law_style = &paper_law();  // the paper's bond as written (Eqs. 12-13)
  World w = bonded_world(packing_for(radius_factor), spec_for(radius_factor), wp);
  std::mt19937_64 rng(1);
  auto unit = [&rng]() { return 2.0 * (static_cast<double>(rng() >> 11) * 0x1.0p-53) - 1.0; };
  for (auto& v : w.particles.v) v = 0.01 * Vec3(unit(), unit(), unit());
  w.params.dt = choose_time_step(w, 0.8, 0.0).chosen_s;
  w.start();
  return w;
}

void BM_WorldStep(benchmark::State& state) {
  World w = shaken_world(static_cast<int>(state.range(0)));
  for (auto _ : state) {
    w.step();
    benchmark::DoNotOptimize(w.particles.x.data());
  }
  const double contacts = static_cast<double>(w.active_contacts());
  const double n = static_cast<double>(w.particles.size());
  state.counters["particles"] = n;
  state.counters["contacts"] = contacts;
  state.counters["particle_steps_per_s"] =
      benchmark::Counter(n * static_cast<double>(state.iterations()), benchmark::Counter::kIsRate);
  state.counters["ns_per_contact_step(loop)"] = 1e9 * w.profile.contacts / (contacts * static_cast<double>(w.steps));
}

}  // namespace

BENCHMARK(BM_WorldStep)->Arg(4)->Name("WorldStep/small_radii_x4")->Unit(benchmark::kMicrosecond);
BENCHMARK(BM_WorldStep)->Arg(2)->Name("WorldStep/medium_radii_x2")->Unit(benchmark::kMicrosecond);

BENCHMARK_MAIN();
