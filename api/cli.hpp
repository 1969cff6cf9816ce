// api/cli: the `shpb` command line. One CLI11 tree, built by the command table of api/cli.cpp (one
// line per subcommand, the `study` group's included; `shpb --help` lists them): nothing else lists
// the subcommands.
// A subcommand is three things in the file of its body: a plain struct of its flags with their
// defaults, a declare_* function that puts them on its CLI::App (names, types, ranges, help text;
// helpers in api/cli_flags.hpp), and the body, which sees only the struct. The solver-facing ones are
// declared here (bodies in cli_solver.cpp, cli_convergence.cpp, cli_bench.cpp), the study service's in
// api/service_cli.hpp.
//
// Exit codes: 0 success, 1 a failed run, 2 a usage or input error. Every error is one line on stderr,
// "shpb <command>: <reason>", e.g. "shpb run: --threads: 'x' is not an integer in [1, 256]" or
// "shpb study submit: unknown flag --bogus (expected one of: --help, --data)". `--help` on any command
// prints its generated help to stdout and exits 0.
#pragma once

#include <cstdint>
#include <functional>
#include <iosfwd>
#include <limits>
#include <map>
#include <string>
#include <vector>

#include "runner/scene_ops.hpp"
#include "solver/io/scene_json.hpp"
#include "solver/dem/packing.hpp"

namespace CLI {
class App;
}

namespace shpb::api {

using Args = std::vector<std::string>;

// The whole command line; `ops` is the physics behind the study service (solver_scene_ops() in
// `shpb`, the fake solver in tests/fake_shpb_main.cpp).
int run_cli(const Args& args, std::ostream& out, std::ostream& err, const runner::SceneOps& ops);

// A scene file: a regular JSON file under 16 MiB, parsed with the bounded parser (UsageError naming
// the file otherwise); its relative wave and record paths resolve from its folder.
nlohmann::json read_json_file(const std::string& path);
solver::FileAccess scene_file_access(const std::string& scene_path);
// Runs a solver-facing command's body; an invalid scene (solver::SceneError) is an input error, exit 2,
// "shpb NAME: invalid scene: POINTER: MESSAGE; ..." on `err`.
int guarded(std::ostream& err, const std::string& name, const std::function<int()>& body);

// --- solver-facing subcommands (api/cli_solver.cpp; calibrate in api/cli_calibrate.cpp) ---

struct PackFlags {
  std::string scene;   // SCENE.json, or
  std::string preset;  // --preset paper
  std::string out;     // --out FILE.h5|FILE.txt ("" = not saved)
};
void declare_pack(CLI::App& app, PackFlags& f);
int cmd_pack(const PackFlags& f, std::ostream& out, std::ostream& err);

struct RunFlags {
  std::string scene;
  std::string out;                                                        // --out DIR (required)
  double static_strength_MPa = std::numeric_limits<double>::quiet_NaN();  // DIF denominator if known
  std::string packing_cache;                                              // "" = no cache
  std::string start_folder;                                               // "" = no shared starts
  int threads = 0;  // --threads (0, not given: the CPUs this process may use, in a build with threads)
  std::map<std::string, double> limits;  // --limits: raised cost limits by name
  std::string alternate;                 // --alternate KNOB=A,B ("" = none; solver::parse_alternation)
};
void declare_run(CLI::App& app, RunFlags& f);
int cmd_run(const RunFlags& f, std::ostream& out, std::ostream& err);

// `shpb scene defaults KIND`: the resolved scene of {"type": KIND} (with --law, --wave, --resolution-scale),
// every default as the parser fills it in.
struct SceneDefaultsFlags {
  std::string kind;
  std::string law;                // "" = the default law
  std::string wave;               // "" = the default wave; a preset or a shape (half_sine, trapezoid)
  double resolution_scale = 0.0;  // 0 = the default (1)
};
void declare_scene_defaults(CLI::App& app, SceneDefaultsFlags& f);
int cmd_scene_defaults(const SceneDefaultsFlags& f, std::ostream& out, std::ostream& err);

struct CalibrateFlags {
  std::string scene;
  bool json = false;
  std::string packing_cache;
  std::string out;                 // "" = no files
  std::string target;              // --target E_GPa=27.3,nu=0.18,... ("" = measure only)
  std::string moduli = "elastic";  // which E and nu --target calibrates: tangent50|elastic|secant50
  std::string strain = "gauge";    // from which strain: gauge (mid-height) | platen
  std::string tolerance;           // --tolerance E_GPa=0.02,... over the defaults (relative; nu absolute)
  int max_iterations = 10;
  std::string search = "secant+cobyla";  // --search: secant|cobyla|bobyqa|sbplx, or secant+NLOPT
  std::vector<int> seeds;                // --seeds: packings the --target objective averages over
  int jobs = 1;                          // 2: the Brazilian test in a child `shpb run` beside the UCS
};
void declare_calibrate(CLI::App& app, CalibrateFlags& f);
int cmd_calibrate(const CalibrateFlags& f, std::ostream& out, std::ostream& err);

// --- api/cli_convergence.cpp ---

struct ConvergenceFlags {
  std::string scene;
  std::vector<double> scales{2.0, 1.5, 1.0};  // particle size scales s
  std::vector<double> dt_factors{1.0};        // time-step factors, each <= 1
  std::vector<std::string> rate_velocities;   // contact.rate_velocity of each series (declare_convergence: all)
  std::string out = "convergence";            // folder of the table and figure
  std::string packing_cache;
  bool json = false;
  std::vector<int> seeds;  // specimen.seed of each run of a level (empty: the scene's own); means +- s.e.
};
void declare_convergence(CLI::App& app, ConvergenceFlags& f);
int cmd_convergence(const ConvergenceFlags& f, std::ostream& out, std::ostream& err);

// --- api/cli_bench.cpp ---

struct BenchOptions {
  std::int64_t particles = 0;  // 0: the paper specimen as it is
  std::int64_t steps = 2000;
  double genesis_pressure = solver::paper_specimen().genesis_pressure;  // Pa (the flag is in GPa)
  std::uint64_t seed = 1;
  std::int64_t tile = 1;     // K: K x K x K copies of the specimen, side by side (K^3 the particles)
  std::int64_t threads = 1;  // bond-kernel threads (SHPB_THREADS builds)
  std::int64_t segments = 0;  // the threaded pass's segments (0: its default)
  std::string packing;       // "" = genesis every time; else the packing's HDF5 file, made once
  std::string alternate;     // --alternate KNOB=A,B ("" = none; solver::parse_alternation)
  bool json = false;
};
void declare_bench(CLI::App& app, BenchOptions& o);
int cmd_bench(const BenchOptions& o, std::ostream& out, std::ostream& err);

}  // namespace shpb::api
