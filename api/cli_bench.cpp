// `shpb bench [--particles N] [--steps S] [--genesis-pressure-GPa P] [--seed K] [--json]`: times the
// bonded-particle step on a freshly generated specimen (nothing cached) and prints the figures of
// docs/performance.md: particles, contacts, ns per contact-step (the contact and bond force loop), ns per
// particle-step and particle-steps per second (the whole step), packing time, peak memory (RSS, the
// genesis' included) and the world's own arrays (World::state_bytes), each also per particle.
//
// The specimen is the paper's (Table 2: radii 0.15-0.225 mm, 12.7 x 12.7 mm, 4.28 GPa genesis); for
// --particles N its radii are scaled by cbrt(N_paper / N) at the same 12.7 mm size, where N_paper is
// genesis' own first estimate for the paper radii (0.70 solid fraction), so N is approximate. The
// run: Table 2 contact parameters, beta' = 0, no damping, a small random velocity field from a fixed
// seed (0.01 m/s per component: it vibrates, nothing breaks), dt = 0.8 dt_crit, single thread.
// --packing FILE keeps the genesis packing in FILE (made if missing, loaded if there), so that
// repeated timings do not each spend a minute and a half on genesis.
// Its flags: BenchOptions (api/cli.hpp), declared by declare_bench.
#include <algorithm>
#include <chrono>
#include <filesystem>
#include <cmath>
#include <cstdint>
#include <fstream>
#include <iomanip>
#include <numbers>
#include <ostream>
#include <random>
#include <stdexcept>
#include <string>

#include <nlohmann/json.hpp>

#include "api/cli.hpp"
#include "api/cli_flags.hpp"
#include "solver/dem/packing.hpp"
#include "solver/dem/timestep.hpp"
#include "solver/dem/world.hpp"
#include "solver/io/packing_file.hpp"
#include "solver/io/run_output.hpp"

namespace shpb::api {

namespace {

// A rough particle count for a spec at a solid fraction of 0.70 (genesis' own first guess,
// packing.cpp, follows the genesis overlap measure; this one only sizes the request).
double estimated_count(const solver::SpecimenSpec& s) {
  const double R = 0.5 * s.diameter, volume = std::numbers::pi * R * R * s.thickness;
  const double a = s.radius_min, b = s.radius_max;
  const double mean_volume = std::numbers::pi * (b * b * b * b - a * a * a * a) / (3.0 * (b - a));
  return 0.70 * volume / mean_volume;
}

// Peak resident set size (VmHWM) in MB, 0 where /proc is missing.
double peak_rss_mb() {
  std::ifstream in("/proc/self/status");
  std::string key;
  while (in >> key) {
    if (key == "VmHWM:") {
      double kb = 0.0;
      in >> kb;
      return kb / 1024.0;
    }
    std::string rest;
    std::getline(in, rest);
  }
  return 0.0;
}

// The timed loop, in a function of its own so that a profiler can count only it:
// valgrind --tool=callgrind --collect-atstart=no --toggle-collect='*run_bench_steps*' shpb bench ...
[[gnu::noinline]] void run_bench_steps(solver::World& world, std::int64_t steps) {
  for (std::int64_t s = 0; s < steps; ++s) world.step();
}

}  // namespace

void declare_bench(CLI::App& app, BenchOptions& o) {
  add_integer(app, "--particles", o.particles, 100, 100'000'000,
              "about N particles: the paper's radii scaled by cbrt(N_paper/N) (default: the paper's specimen)");
  add_integer(app, "--steps", o.steps, 1, 1'000'000'000, "steps timed")->default_str("2000");
  add_number(
      app, "--genesis-pressure-GPa", [&o](double gpa) { o.genesis_pressure = 1e9 * gpa; }, NumberKind::positive,
      "genesis pressure (Table 2: 4.28)")
      ->default_str("4.28");
  add_integer(app, "--seed", o.seed, 0, INT64_MAX, "packing and velocity seed")->default_str("1");
  add_integer(app, "--tile", o.tile, 1, 8, "time K x K x K copies of the specimen side by side (K^3 the particles)")
      ->type_name("K")
      ->default_str("1");
  add_integer(app, "--threads", o.threads, 1, 256,
              "threads for the bond kernel (SHPB_THREADS builds; the results do not change)")
      ->default_str("1");
  add_integer(app, "--segments", o.segments, 0, 100000,
              "segments of the threaded contact pass (0: one per thread; the results do not change)")
      ->default_str("0");
  app.add_option("--packing", o.packing,
                 "HDF5 file of the genesis packing: made if missing, loaded if there (its radii and seed "
                 "must match the other flags: the file is not checked against them)")
      ->type_name("FILE");
  add_alternate(app, o.alternate);
  app.add_flag("--json", o.json, "print the figures as JSON");
  app.footer(
      "Generates a bonded specimen (default: the paper's, radii 0.15-0.225 mm, 12.7 x 12.7 mm), shakes it\n"
      "gently and times S steps single-threaded: ns per contact-step, particle-steps per second, memory.\n"
      "--tile gives the size scaling with the same local structure, without a K^3-size genesis.");
}

int cmd_bench(const BenchOptions& o, std::ostream& out, std::ostream& /*err: nothing to report*/) {
  if (o.threads > 1 && !solver::threads_available())
    throw UsageError("--threads: " + std::to_string(o.threads) +
                     ", this build has no threads (configure with -DSHPB_THREADS=ON); expected 1");
  using Clock = std::chrono::steady_clock;
  const solver::PassAlternation alternate =
      o.alternate.empty() ? solver::PassAlternation{} : alternation_flag(o.alternate, static_cast<int>(o.threads));

  solver::SpecimenSpec spec = solver::paper_specimen();
  spec.seed = o.seed;
  spec.genesis_pressure = o.genesis_pressure;
  const double n_paper = estimated_count(spec);
  if (o.particles > 0) {
    const double f = std::cbrt(n_paper / static_cast<double>(o.particles));
    spec.radius_min *= f;
    spec.radius_max *= f;
  }
  solver::PackingStats stats;
  solver::Packing packing;
  if (!o.packing.empty() && std::filesystem::exists(o.packing)) {
    try {
      packing = solver::load_packing_h5(o.packing);
    } catch (const std::exception& e) {
      throw UsageError("--packing: " + o.packing + " is not a packing file (" + e.what() + ")");
    }
    if (packing.radius.empty()) throw UsageError("--packing: " + o.packing + " holds no particles");
    const auto [lo, hi] = std::minmax_element(packing.radius.begin(), packing.radius.end());
    stats.radius_scale = *hi / spec.radius_max;  // what genesis scaled the drawn radii by (about)
    spec.radius_min = *lo / stats.radius_scale;
  } else {
    packing = solver::generate_packing(spec, solver::kTable2Kn, &stats);
    if (!o.packing.empty()) solver::save_packing_h5(packing, spec, o.packing);
  }
  if (o.tile > 1) {
    // Copies spaced by the specimen's size plus 4 r_max: they never touch, and each keeps the
    // genesis packing's order (spatially sorted), so memory locality is that of one specimen.
    const std::size_t n0 = packing.x.size();
    const double r_max = spec.radius_max * stats.radius_scale;
    const double sx = spec.diameter + 4.0 * r_max, sz = spec.thickness + 4.0 * r_max;
    for (std::int64_t a = 0; a < o.tile; ++a)
      for (std::int64_t b = 0; b < o.tile; ++b)
        for (std::int64_t c = 0; c < o.tile; ++c) {
          if (a == 0 && b == 0 && c == 0) continue;
          const solver::Vec3 shift(static_cast<double>(a) * sx, static_cast<double>(b) * sx,
                                   static_cast<double>(c) * sz);
          for (std::size_t i = 0; i < n0; ++i) {
            packing.x.push_back(packing.x[i] + shift);
            packing.radius.push_back(packing.radius[i]);
          }
        }
  }

  solver::WorldParams wp;
  wp.law = solver::ContactLaw{10.4e6, 3.82e6, 0.9, 4.1, 0.5, 0.0, 0.0};  // Table 2, beta' = 0
  wp.law_style = &solver::paper_law();  // the kernel the performance numbers were measured on
  wp.density = spec.density;
  wp.damping = 0.0;
  wp.threads = static_cast<int>(o.threads);
  wp.segments = static_cast<int>(o.segments);
  solver::World world = solver::bonded_world(packing, spec, wp);
  solver::measure_packing(world, spec, stats);

  std::mt19937_64 rng(o.seed ^ 0x5eedbe7cull);
  auto unit = [&rng]() { return 2.0 * (static_cast<double>(rng() >> 11) * 0x1.0p-53) - 1.0; };
  const double speed = 0.01;  // m/s
  for (auto& v : world.particles.v) v = speed * solver::Vec3(unit(), unit(), unit());
  const solver::TimeStepEstimate est = solver::choose_time_step(world, 0.8, 0.0);
  world.params.dt = est.chosen_s;
  world.start();
  world.profile = solver::StepProfile{};
  world.params.alternate = alternate;

  const auto t0 = Clock::now();
  run_bench_steps(world, o.steps);
  const double total = std::chrono::duration<double>(Clock::now() - t0).count();
  world.refresh_energy();

  const auto n = static_cast<double>(world.particles.size());
  const auto steps = static_cast<double>(o.steps);
  const auto contacts = static_cast<double>(world.active_contacts());
  const double rss = peak_rss_mb();
  const solver::StepProfile& pr = world.profile;
  const double timed = pr.integrate + pr.neighbours + pr.contacts + pr.walls + pr.coupled;
  auto fraction = [timed](double t) { return timed > 0.0 ? t / timed : 0.0; };

  nlohmann::json j = {
      {"particles", world.particles.size()},
      {"contacts", world.active_contacts()},
      {"bonds", world.intact_bonds()},
      {"contact_pairs_in_loop", world.bonds.size() + world.contacts.size()},
      {"steps", o.steps},
      {"dt_s", est.chosen_s},
      {"limited_by", est.limited_by},
      {"ns_per_contact_step", contacts > 0.0 ? 1e9 * pr.contacts / (contacts * steps) : 0.0},
      {"ns_per_particle_step", 1e9 * total / (n * steps)},
      {"particle_steps_per_s", n * steps / total},
      {"steps_per_s", steps / total},
      {"run_s", total},
      {"packing_s", stats.wall_s},
      {"packing_steps", stats.steps},
      {"packing_passes", stats.passes},
      {"porosity", stats.porosity},
      {"coordination", stats.coordination},
      {"radius_min_m", spec.radius_min * stats.radius_scale},
      {"radius_max_m", spec.radius_max * stats.radius_scale},
      {"genesis_pressure_Pa", spec.genesis_pressure},
      {"peak_rss_MB", rss},
      {"bytes_per_particle", rss * 1024.0 * 1024.0 / n},
      {"state_bytes", world.state_bytes()},
      {"state_bytes_per_particle", static_cast<double>(world.state_bytes()) / n},
      {"neighbour_builds", world.neighbour_builds},
      {"broken_bonds", world.broken_tension + world.broken_shear},
      {"energy_relative_error", world.energy.relative_error()},
      {"profile",
       {{"integrate", fraction(pr.integrate)},
        {"neighbours", fraction(pr.neighbours)},
        {"contacts", fraction(pr.contacts)},
        {"walls", fraction(pr.walls)}}},
      {"seed", o.seed},
      {"threads", o.threads},
      {"segments", o.segments},
      {"tile", o.tile},
  };
  if (alternate.knob != solver::PassAlternation::Knob::none)
    j["alternate"] = solver::alternation_json(alternate, world.profile);
  if (o.json) {
    out << j.dump(2) << "\n";
    return 0;
  }
  out << std::setprecision(4);
  out << "shpb bench: " << j["particles"] << " particles, " << j["contacts"] << " contacts (" << j["bonds"]
      << " bonds), " << o.steps << " steps, dt " << est.chosen_s << " s (" << est.limited_by << ")\n";
  auto row = [&out](const char* name, double v, const char* unit_name) {
    out << "  " << std::left << std::setw(24) << name << std::right << std::setw(12) << v << "  " << unit_name << "\n";
  };
  row("contact loop", j["ns_per_contact_step"].get<double>(), "ns per contact-step");
  row("whole step", j["ns_per_particle_step"].get<double>(), "ns per particle-step");
  row("throughput", j["particle_steps_per_s"].get<double>(), "particle-steps per s");
  row("run", total, "s");
  row("packing", stats.wall_s, "s (genesis)");
  row("porosity", stats.porosity, "");
  row("coordination", stats.coordination, "");
  row("peak memory", rss, "MB");
  row("memory per particle", j["bytes_per_particle"].get<double>(), "bytes (peak RSS, genesis included)");
  row("state per particle", j["state_bytes_per_particle"].get<double>(), "bytes (the world's arrays)");
  row("energy error", world.energy.relative_error(), "relative");
  out << "  profile: integrate " << fraction(pr.integrate) << ", neighbours " << fraction(pr.neighbours)
      << ", contacts " << fraction(pr.contacts) << ", walls " << fraction(pr.walls) << "\n";
  if (j.contains("alternate")) {
    const nlohmann::json& a = j["alternate"];
    out << "  alternate " << a["knob"].get<std::string>() << " " << a["values"][0] << " / " << a["values"][1]
        << ": " << a["passes"][0] << " / " << a["passes"][1] << " timed contact passes, mean pass time ratio ";
    if (a["ratio"].is_number()) out << a["ratio"].get<double>() << " (second value over first)\n";
    else out << "not known (a side has no timed pass)\n";
  }
  return 0;
}

}  // namespace shpb::api
