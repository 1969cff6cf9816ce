// The `shpb` command line (api/cli.cpp over api/cli_flags.cpp) in-process, over the fake solver:
// a typo'd flag, an extra argument or a malformed number is exit 2 with one line naming the flag and
// the value; --help exits 0 with the generated help of every command; and each kind of flag reaches
// the command's flags struct with the value given (or its default).
#include <gtest/gtest.h>

#include <cmath>
#include <sstream>

#include <nlohmann/json.hpp>

#include "api/cli.hpp"
#include "api/cli_flags.hpp"
#include "api/service_cli.hpp"
#include "solver/run_scene.hpp"
#include "tests/fake_scene_ops.hpp"
#include "tests/service_test_util.hpp"
#include "tests/synthetic_run_h5.hpp"

using namespace shpb::api;

namespace {

struct Outcome {
  int code;
  std::string out, err;
};

Outcome run_shpb(const Args& args) {
  std::ostringstream out, err;
  const int code = run_cli(args, out, err, shpb::testing::fake_scene_ops());
  return {code, out.str(), err.str()};
}

// The flags a command's body receives for `args`, through the same registration and parse as `shpb`.
template <class Flags>
Flags received(void (*declare)(CLI::App&, Flags&), Args args) {
  CLI::App root{"", "shpb"};
  configure_root(root);
  Chosen chosen;
  Flags got;
  add_command(
      root, "cmd", "", declare,
      [&got](const Flags& f) {
        got = f;
        return 0;
      },
      chosen);
  args.insert(args.begin(), "cmd");
  std::ostringstream out, err;
  const auto code = parse_command_line(root, args, out, err);
  EXPECT_FALSE(code.has_value()) << err.str();
  if (!code) {
    EXPECT_EQ(chosen.run(), 0);
  }
  EXPECT_EQ(chosen.path, "shpb cmd");
  return got;
}

}  // namespace

TEST(CommandLine, TypoedFlagIsExit2NamingTheFlag) {
  const std::vector<std::pair<Args, std::string>> cases = {
      {{"run", "s.json", "--out", "d", "--thread", "2"},
       "shpb run: unknown flag --thread (expected one of: --help, --out, --static-strength-MPa, --packing-cache, "
       "--start-folder, --threads, --limits, --alternate)\n"},
      {{"study", "submit", "x.json", "--bogus"},
       "shpb study submit: unknown flag --bogus (expected one of: --help, --limits, --new, --data)\n"},
      {{"study", "export", "1", "--format=csv", "--sumary"},
       "shpb study export: unknown flag --sumary (expected one of: --help, --format, --out, --summary, --rate, "
       "--data)\n"},
      {{"worker", "--exit-when-idel"},
       "shpb worker: unknown flag --exit-when-idel (expected one of: --help, --data, --lease, --poll, --max-runs, "
       "--exit-when-idle, --parent, --server, --token-file, --tail-threads)\n"},
      {{"serve", "--prot=80"},
       "shpb serve: unknown flag --prot (expected one of: --help, --port, --bind, --workers, --token-file, "
       "--max-body, --max-upload, --lease, --allow-host, --http-threads, --http-timeout, --data, --input-dir, "
       "--limits)\n"},
      {{"bench", "--tiles", "2"},
       "shpb bench: unknown flag --tiles (expected one of: --help, --particles, --steps, --genesis-pressure-GPa, "
       "--seed, --tile, --threads, --segments, --packing, --alternate, --json)\n"},
      {{"convergence", "s.json", "--scale", "1"},
       "shpb convergence: unknown flag --scale (expected one of: --help, --scales, --dt-factors, "
       "--rate-velocities, --out, --packing-cache, --json, --seeds)\n"},
      {{"pack", "-p", "paper"}, "shpb pack: unknown flag -p (expected one of: --help, --preset, --out)\n"},
      {{"calibrate", "--jsn", "s.json"},
       "shpb calibrate: unknown flag --jsn (expected one of: --help, --json, --packing-cache, --out, --target, "
       "--moduli, "
       "--strain, --tolerance, --max-iterations, --search, --seeds, --jobs)\n"},
  };
  for (const auto& [args, line] : cases) {
    const Outcome r = run_shpb(args);
    EXPECT_EQ(r.code, 2) << line;
    EXPECT_EQ(r.err, line);
    EXPECT_EQ(r.out, "");
  }
}

TEST(CommandLine, ExtraArgumentsAndUnknownCommandsAreExit2) {
  const std::vector<std::pair<Args, std::string>> cases = {
      {{"run", "a.json", "b.json", "--out", "d"}, "shpb run: unexpected argument 'b.json'\n"},
      {{"serve", "8080"}, "shpb serve: unexpected argument '8080'\n"},
      {{"study", "list", "1"}, "shpb study list: unexpected argument '1'\n"},
      {{"frob"},
       "shpb: unknown command 'frob' (expected one of: pack, run, scene, calibrate, convergence, bench, figures, "
       "study, "
       "serve, worker, slurm, record, fit)\n"},
      {{"study", "stat", "1"},
       "shpb study: unknown command 'stat' (expected one of: submit, run, status, export, "
       "cancel, list, retry)\n"},
      {{},
       "shpb: expected a command (one of: pack, run, scene, calibrate, convergence, bench, figures, study, serve, "
       "worker, slurm, record, fit)\n"},
      {{"study"}, "shpb study: expected a command (one of: submit, run, status, export, cancel, list, retry)\n"},
      {{"run", "s.json"}, "shpb run: --out is required\n"},
      {{"run", "--out", "d"}, "shpb run: SCENE is required\n"},
      {{"study", "export", "1"}, "shpb study export: --format is required\n"},
  };
  for (const auto& [args, line] : cases) {
    const Outcome r = run_shpb(args);
    EXPECT_EQ(r.code, 2) << line;
    EXPECT_EQ(r.err, line);
  }
}

// What every refused --alternate says it expected (solver::parse_alternation).
const std::string kAlternateExpected =
    "expected KNOB=A,B with KNOB one of threads, bond_block, row_scatter, prefetch and A, B two different integers "
    "in its range\n";

TEST(CommandLine, MalformedNumberNamesTheFlagAndTheValue) {
  const std::vector<std::pair<Args, std::string>> cases = {
      {{"run", "s.json", "--out", "d", "--threads", "x"}, "shpb run: --threads: 'x' is not an integer in [1, 256]\n"},
      {{"run", "s.json", "--out", "d", "--threads", "2.0"},
       "shpb run: --threads: '2.0' is not an integer in [1, 256]\n"},
      {{"run", "s.json", "--out", "d", "--threads", "0"}, "shpb run: --threads: '0' is not an integer in [1, 256]\n"},
      {{"run", "s.json", "--out", "d", "--static-strength-MPa", "12MPa"},
       "shpb run: --static-strength-MPa: '12MPa' is not a number\n"},
      {{"run", "s.json", "--out", "d", "--static-strength-MPa", "inf"},
       "shpb run: --static-strength-MPa: 'inf' is not a number\n"},
      {{"bench", "--steps", "1e3"}, "shpb bench: --steps: '1e3' is not an integer in [1, 1000000000]\n"},
      {{"bench", "--genesis-pressure-GPa", "-1"},
       "shpb bench: --genesis-pressure-GPa: '-1' is not a positive number\n"},
      {{"bench", "--tile", "9"}, "shpb bench: --tile: '9' is not an integer in [1, 8]\n"},
      {{"convergence", "s.json", "--scales", "2,x,1"}, "shpb convergence: --scales: 'x' is not a positive number\n"},
      {{"convergence", "s.json", "--dt-factors", "1,1.5"},
       "shpb convergence: --dt-factors: '1.5' > 1 would exceed the stable step\n"},
      {{"study", "run", "f.json", "--workers", "0"}, "shpb study run: --workers: '0' is not an integer in [1, 256]\n"},
      {{"study", "run", "f.json", "--lease", "0"},
       "shpb study run: --lease: '0' is not a positive number of seconds (below 1e7)\n"},
      {{"study", "status", "abc"}, "shpb study status: ID: 'abc' is not an integer >= 1\n"},
      {{"study", "export", "1", "--format", "xls"},
       "shpb study export: --format: 'xls' is not one of: csv, md, tex, json, svg\n"},
      {{"study", "export", "1", "--format", "svg", "--rate", "4"},
       "shpb study export: --rate: '4' is not an integer in [1, 3]\n"},
      {{"serve", "--port", "99999"}, "shpb serve: --port: '99999' is not an integer in [1, 65535]\n"},
      {{"worker", "--poll", "soon"}, "shpb worker: --poll: 'soon' is not a positive number of seconds (below 1e7)\n"},
      {{"worker", "--max-runs", "-3"}, "shpb worker: --max-runs: '-3' is not an integer in [1, 1073741824]\n"},
      {{"worker", "--tail-threads", "-1"}, "shpb worker: --tail-threads: '-1' is not an integer in [0, 256]\n"},
      {{"pack", "--preset", "table2"}, "shpb pack: --preset: 'table2' is not one of: paper\n"},
      // --alternate KNOB=A,B: the knob, then each value against the knob's range.
      {{"bench", "--alternate", "rows=1,-1"},
       "shpb bench: --alternate: 'rows=1,-1': 'rows' is not a knob; " + kAlternateExpected},
      {{"bench", "--alternate", "row_scatter"},
       "shpb bench: --alternate: 'row_scatter': no '='; " + kAlternateExpected},
      {{"bench", "--alternate", "row_scatter=1"},
       "shpb bench: --alternate: 'row_scatter=1': not two values; " + kAlternateExpected},
      {{"bench", "--alternate", "row_scatter=1,2"},
       "shpb bench: --alternate: 'row_scatter=1,2': row_scatter 2 is not one of -1 to 1; " + kAlternateExpected},
      {{"bench", "--alternate", "prefetch=0,0"},
       "shpb bench: --alternate: 'prefetch=0,0': the two values are the same; " + kAlternateExpected},
      {{"bench", "--alternate", "prefetch=+0,-1"},
       "shpb bench: --alternate: 'prefetch=+0,-1': '+0' is not an integer; " + kAlternateExpected},
      {{"bench", "--alternate", "bond_block=4,64"},
       "shpb bench: --alternate: 'bond_block=4,64': bond_block 4 is not 0 or one of 8 to 128; " + kAlternateExpected},
      {{"run", "s.json", "--out", "d", "--threads", "1", "--alternate", "threads=1,2"},
       "shpb run: --alternate: 'threads=1,2': threads 2 is not 1 or the run's threads (1); " + kAlternateExpected},
  };
  for (const auto& [args, line] : cases) {
    const Outcome r = run_shpb(args);
    EXPECT_EQ(r.code, 2) << line;
    EXPECT_EQ(r.err, line);
  }
}

// `shpb bench --alternate`: the JSON's alternate block counts the timed passes of each side (41
// passes: start() and 40 steps; every 8th follows a switch and is not timed) and the text says the same.
TEST(CommandLine, BenchAlternateReportsEachSidesTimedPasses) {
  const Args args = {"bench", "--particles", "600", "--genesis-pressure-GPa", "0.5", "--steps", "40", "--alternate",
                     "prefetch=0,-1"};
  Args json_args = args;
  json_args.push_back("--json");
  const Outcome r = run_shpb(json_args);
  ASSERT_EQ(r.code, 0) << r.err;
  const nlohmann::json a = nlohmann::json::parse(r.out)["alternate"];
  EXPECT_EQ(a["knob"], "prefetch");
  EXPECT_EQ(a["values"], nlohmann::json::array({0, -1}));
  EXPECT_EQ(a["every"], 8);
  EXPECT_EQ(a["passes"], nlohmann::json::array({21, 14}));  // calls 1-7, 17-23, 33-39; 9-15, 25-31
  ASSERT_TRUE(a["ratio"].is_number());
  EXPECT_GT(a["ratio"].get<double>(), 0.0);
  const Outcome text = run_shpb(args);
  ASSERT_EQ(text.code, 0) << text.err;
  EXPECT_NE(text.out.find("alternate prefetch 0 / -1: 21 / 14 timed contact passes, mean pass time ratio "),
            std::string::npos)
      << text.out;
}

TEST(CommandLine, InputErrorsFoundByTheBodyHaveTheSameFormat) {
  const Outcome none = run_shpb({"pack"});
  EXPECT_EQ(none.code, 2);
  EXPECT_EQ(none.err, "shpb pack: expected one scene file (or --preset paper)\n");
  const Outcome both = run_shpb({"pack", "s.json", "--preset", "paper"});
  EXPECT_EQ(both.code, 2);
  EXPECT_EQ(both.err, "shpb pack: give a scene file or --preset, not both\n");
  const Outcome missing = run_shpb({"run", "/nonexistent/s.json", "--out", "d"});
  EXPECT_EQ(missing.code, 2);
  EXPECT_EQ(missing.err, "shpb run: cannot read scene file '/nonexistent/s.json'\n");
}

TEST(CommandLine, HelpExits0WithTheGeneratedHelpOfEachCommand) {
  const std::vector<Args> commands = {{},
                                      {"pack"},
                                      {"run"},
                                      {"scene"},
                                      {"scene", "defaults"},
                                      {"calibrate"},
                                      {"convergence"},
                                      {"bench"},
                                      {"study"},
                                      {"study", "submit"},
                                      {"study", "run"},
                                      {"study", "status"},
                                      {"study", "export"},
                                      {"study", "cancel"},
                                      {"study", "list"},
                                      {"serve"},
                                      {"worker"},
                                      {"fit"}};
  for (const auto& command : commands) {
    std::string path = "shpb";
    for (const auto& word : command) path += " " + word;
    for (const char* help : {"--help", "-h"}) {
      Args args = command;
      args.push_back(help);
      const Outcome r = run_shpb(args);
      EXPECT_EQ(r.code, 0) << path;
      EXPECT_EQ(r.err, "") << path;
      EXPECT_NE(r.out.find("Usage: " + path + " [OPTIONS]"), std::string::npos) << path << "\n" << r.out;
    }
  }
  EXPECT_NE(run_shpb({"run", "--help"}).out.find("--threads INT:[1, 256]=the CPUs this process may use"),
            std::string::npos);
  EXPECT_NE(run_shpb({"help"}).out.find("Exit codes: 0 success, 1 a failed run, 2 a usage or input error"),
            std::string::npos);
  // --help wins over anything else wrong on the line.
  for (const Args& args : {Args{"run", "--threads", "x", "--help"}, Args{"study", "export", "1", "--bogus", "-h"}}) {
    const Outcome r = run_shpb(args);
    EXPECT_EQ(r.code, 0) << args[0];
    EXPECT_EQ(r.err, "");
    EXPECT_NE(r.out.find("Usage: shpb " + args[0]), std::string::npos);
  }
}

TEST(CommandLineFlags, EachKindOfFlagReachesTheCommand) {
  // Text, integer, number and the defaults.
  const RunFlags run =
      received(declare_run, {"s.json", "--out", "out dir", "--threads", "010", "--static-strength-MPa", "10.05"});
  EXPECT_EQ(run.scene, "s.json");
  EXPECT_EQ(run.out, "out dir");
  EXPECT_EQ(run.threads, 10);                              // base 10, not octal
  EXPECT_EQ(run.static_strength_MPa, std::stod("10.05"));  // bit for bit what std::stod reads
  EXPECT_EQ(run.packing_cache, "");
  const RunFlags run_defaults = received(declare_run, {"s.json", "--out=d"});
  EXPECT_EQ(run_defaults.out, "d");
  EXPECT_EQ(run_defaults.threads, 0);  // not given: cmd_run takes usable_cpus()
  const int cpus = usable_cpus();
  EXPECT_GE(cpus, 1);
  // Inside a Slurm task, at most its --cpus-per-task (a node without CPU binding shows every CPU).
  ASSERT_EQ(setenv("SLURM_CPUS_PER_TASK", "1", 1), 0);
  EXPECT_EQ(usable_cpus(), 1);
  ASSERT_EQ(setenv("SLURM_CPUS_PER_TASK", "4096", 1), 0);
  EXPECT_EQ(usable_cpus(), cpus);
  unsetenv("SLURM_CPUS_PER_TASK");
  EXPECT_TRUE(std::isnan(run_defaults.static_strength_MPa));
  // A repeated flag: the last one wins.
  EXPECT_EQ(received(declare_run, {"s.json", "--out", "a", "--out", "b"}).out, "b");

  // Switch and seconds.
  const WorkerFlags worker = received(declare_worker, {"--exit-when-idle", "--lease", "2.5", "--poll", "0.05",
                                                       "--max-runs", "7", "--data", "/tmp/d", "--tail-threads", "4"});
  EXPECT_TRUE(worker.options.exit_when_idle);
  EXPECT_EQ(worker.options.lease_s, 2.5);
  EXPECT_EQ(worker.options.poll_s, 0.05);
  EXPECT_EQ(worker.options.max_runs, 7);
  EXPECT_EQ(worker.data, "/tmp/d");
  EXPECT_EQ(worker.tail_threads, 4);
  const WorkerFlags worker_defaults = received(declare_worker, {});
  EXPECT_FALSE(worker_defaults.options.exit_when_idle);
  EXPECT_EQ(worker_defaults.options.lease_s, 30.0);
  EXPECT_EQ(worker_defaults.options.max_runs, -1);
  EXPECT_EQ(worker_defaults.tail_threads, 0);  // the CPUs the worker may use

  // Lists.
  const ConvergenceFlags conv = received(declare_convergence, {"s.json", "--scales", "3,1.5", "--dt-factors", "0.5,1"});
  EXPECT_EQ(conv.scales, (std::vector<double>{3.0, 1.5}));
  EXPECT_EQ(conv.dt_factors, (std::vector<double>{0.5, 1.0}));
  EXPECT_EQ(conv.out, "convergence");
  const ConvergenceFlags conv_defaults = received(declare_convergence, {"s.json", "--json"});
  EXPECT_EQ(conv_defaults.scales, (std::vector<double>{2.0, 1.5, 1.0}));
  EXPECT_EQ(conv_defaults.dt_factors, (std::vector<double>{1.0}));
  EXPECT_EQ(conv_defaults.rate_velocities, (std::vector<std::string>{"filtered", "instantaneous"}));
  EXPECT_EQ(received(declare_convergence, {"s.json", "--rate-velocities", "instantaneous"}).rate_velocities,
            (std::vector<std::string>{"instantaneous"}));
  EXPECT_TRUE(conv_defaults.json);

  // An integer positional, a word from a list, and a switch.
  const StudyFlags exp =
      received(declare_study_export, {"7", "--format", "svg", "--rate", "3", "--summary", "--out", "t.svg"});
  EXPECT_EQ(exp.id, 7);
  EXPECT_EQ(exp.format, "svg");
  EXPECT_EQ(exp.rate, 3);
  EXPECT_TRUE(exp.summary);
  EXPECT_EQ(exp.out, "t.svg");
  const StudyFlags run_study = received(declare_study_run, {"f.json", "--workers", "3", "--lease", "2"});
  EXPECT_EQ(run_study.file, "f.json");
  EXPECT_EQ(run_study.workers, 3);
  EXPECT_EQ(run_study.lease_s, 2.0);
  EXPECT_EQ(run_study.exports, "");

  // An unsigned size, and the serve defaults.
  const ServeFlags serve = received(declare_serve, {"--max-body", "4096", "--port", "9000", "--workers", "0"});
  EXPECT_EQ(serve.options.max_body, 4096u);
  EXPECT_EQ(serve.options.port, 9000);
  EXPECT_EQ(serve.options.workers, 0);
  EXPECT_EQ(serve.options.bind, "127.0.0.1");
  EXPECT_EQ(serve.token_file, "");

  // A flag in other units than its field (GPa into Pa), 64-bit integers.
  const BenchOptions bench = received(declare_bench, {"--genesis-pressure-GPa", "2", "--seed", "9007199254740993",
                                                      "--particles", "5000", "--tile", "2"});
  EXPECT_EQ(bench.genesis_pressure, 2e9);
  EXPECT_EQ(bench.seed, 9007199254740993u);
  EXPECT_EQ(bench.particles, 5000);
  EXPECT_EQ(bench.tile, 2);
  EXPECT_EQ(bench.steps, 2000);
  EXPECT_EQ(received(declare_bench, {}).genesis_pressure, shpb::solver::paper_specimen().genesis_pressure);

  const PackFlags pack = received(declare_pack, {"--preset", "paper", "--out", "p.h5"});
  EXPECT_EQ(pack.preset, "paper");
  EXPECT_EQ(pack.out, "p.h5");
  EXPECT_EQ(pack.scene, "");
  const CalibrateFlags cal = received(declare_calibrate, {"s.json", "--json", "--packing-cache", "c"});
  EXPECT_TRUE(cal.json);
  EXPECT_EQ(cal.packing_cache, "c");
}

TEST(CommandLine, FiguresWritesARunsFiguresAndNamesBadInput) {
  shpb::testing::TempDir d;
  shpb::testing::write_synthetic_run_h5(d.path / "run.h5", {});
  const Outcome ok = run_shpb({"figures", d.path.string(), "--out", (d.path / "f").string()});
  ASSERT_EQ(ok.code, 0) << ok.err;
  const auto listed = nlohmann::json::parse(ok.out)["figures"];
  ASSERT_EQ(listed.size(), 4u);
  EXPECT_EQ(listed[2]["name"], "stress");
  for (const auto& f : listed) EXPECT_TRUE(std::filesystem::exists(f["file"].get<std::string>())) << f.dump();

  const std::vector<std::pair<Args, std::string>> bad = {
      {{"figures"}, "shpb figures: give either RUN (a run folder, run.h5 or run id) or --study ID\n"},
      {{"figures", "no-such-run"},
       "shpb figures: RUN: 'no-such-run' is neither a file, a folder nor a run id (an integer >= 1)\n"},
      {{"figures", "42", "--data", (d.path / "data").string()},
       "shpb figures: RUN: no run with id 42 in " + (d.path / "data").string() + "\n"},
      {{"figures", "--study", "3", "--data", (d.path / "data").string()},
       "shpb figures: --study: no study with id 3\n"},
  };
  for (const auto& [args, message] : bad) {
    const Outcome o = run_shpb(args);
    EXPECT_EQ(o.code, 2) << o.err;
    EXPECT_EQ(o.err, message);
  }
  const Outcome format = run_shpb({"figures", d.path.string(), "--format", "jpg"});
  EXPECT_EQ(format.code, 2);
  EXPECT_NE(format.err.find("--format"), std::string::npos) << format.err;
  EXPECT_NE(format.err.find("jpg"), std::string::npos) << format.err;
  std::filesystem::create_directories(d.path / "bad");
  std::ofstream(d.path / "bad" / "run.h5") << "token 1\n";
  const Outcome text = run_shpb({"figures", (d.path / "bad").string()});
  EXPECT_EQ(text.code, 2);  // the file given is bad input
  EXPECT_EQ(text.err, "shpb figures: RUN: " + (d.path / "bad" / "run.h5").string() + " is not an HDF5 file\n");
}

// calibrate --target: an unknown key, a value that is no number, a key given twice are usage
// errors naming the key and the value, found before the scene file is read.
TEST(CommandLine, CalibrateTargetErrorsNameTheKeyAndTheValue) {
  const auto err = [](const std::string& target) {
    const Outcome r = run_shpb({"calibrate", "/nonexistent/s.json", "--target", target});
    EXPECT_EQ(r.code, 2) << target;
    return r.err;
  };
  EXPECT_EQ(err("E_GPa=27.3,poisson=0.2"),
            "shpb calibrate: --target: unknown key 'poisson' in 'poisson=0.2' (expected one of E_GPa, nu, UCS_MPa, "
            "TS_MPa)\n");
  EXPECT_EQ(err("E_GPa=abc"), "shpb calibrate: --target: E_GPa='abc' is not a number\n");
  EXPECT_EQ(err("nu=0.18,nu=0.2"), "shpb calibrate: --target: nu given twice (second: 'nu=0.2')\n");
  EXPECT_EQ(err("UCS_MPa"),
            "shpb calibrate: --target: 'UCS_MPa': expected KEY=VALUE with KEY one of E_GPa, nu, UCS_MPa, TS_MPa\n");
  const Outcome tol = run_shpb({"calibrate", "/nonexistent/s.json", "--target", "nu=0.2", "--tolerance", "nu=-1"});
  EXPECT_EQ(tol.code, 2);
  EXPECT_EQ(tol.err, "shpb calibrate: --tolerance: nu=-1: expected > 0\n");
  EXPECT_EQ(run_shpb({"calibrate", "s.json", "--moduli", "chord"}).code, 2);
}

// A scene nested 10^5 deep is an input error (exit 2) found while it is parsed, not a crash.
TEST(CommandLine, DeeplyNestedSceneIsRefused) {
  shpb::testing::TempDir d;
  const std::string file = (d.path / "deep.json").string();
  std::ofstream(file) << R"({"type": "shpb_brazilian", "contact": )" << std::string(100000, '[')
                      << std::string(100000, ']') << "}";
  const Outcome r = run_shpb({"run", file, "--out", (d.path / "out").string()});
  EXPECT_EQ(r.code, 2);
  EXPECT_EQ(r.err, "shpb run: " + file + ": refused: nested deeper than 64 levels\n");
  EXPECT_FALSE(std::filesystem::exists(d.path / "out"));
}

// `shpb scene defaults KIND` prints what the scene reader fills in for {"type": KIND}: the resolved
// scene itself (so it cannot drift from the parser), which reads back unchanged; a bad kind, law or
// scale is exit 2 naming it.
TEST(CommandLine, SceneDefaultsPrintsTheResolvedSceneOfEachKind) {
  for (const shpb::solver::SceneKind* kind : shpb::solver::scene_kinds()) {
    const Outcome r = run_shpb({"scene", "defaults", kind->name});
    ASSERT_EQ(r.code, 0) << kind->name << r.err;
    const nlohmann::json printed = nlohmann::json::parse(r.out);
    EXPECT_EQ(printed, shpb::solver::resolve_scene({{"type", kind->name}})) << kind->name;
    EXPECT_EQ(shpb::solver::resolve_scene(printed), printed);
    EXPECT_EQ(printed["contact"]["rate_velocity"], "filtered") << kind->name;  // the default law
  }
  const nlohmann::json ucs = nlohmann::json::parse(run_shpb({"scene", "defaults", "static_ucs"}).out);
  EXPECT_DOUBLE_EQ(ucs["solver"]["dt_safety"].get<double>(), shpb::solver::kStaticDtSafety);
  const nlohmann::json bz = nlohmann::json::parse(run_shpb({"scene", "defaults", "shpb_brazilian"}).out);
  EXPECT_DOUBLE_EQ(bz["solver"]["dt_safety"].get<double>(), shpb::solver::kDynamicDtSafety);
  const nlohmann::json paper =
      nlohmann::json::parse(run_shpb({"scene", "defaults", "static_ucs", "--law", "linear_bond"}).out);
  EXPECT_EQ(paper["contact"]["rate_velocity"], "instantaneous");
  EXPECT_FALSE(paper["contact"].contains("rate_time_us"));
  // The contact defaults follow the resolution scale (the calibration table, docs/calibration.md).
  const nlohmann::json coarse =
      nlohmann::json::parse(run_shpb({"scene", "defaults", "static_ucs", "--resolution-scale", "3"}).out);
  EXPECT_DOUBLE_EQ(coarse["contact"]["kn_MN_per_m"].get<double>(), shpb::solver::default_contact(3.0).kn / 1e6);
  const nlohmann::json pulse =
      nlohmann::json::parse(run_shpb({"scene", "defaults", "shpb_compression", "--wave", "half_sine"}).out);
  EXPECT_DOUBLE_EQ(pulse["wave"]["amplitude_MPa"].get<double>(), 100.0);
  EXPECT_DOUBLE_EQ(pulse["wave"]["duration_us"].get<double>(), 100.0);
  EXPECT_EQ(bz["wave"]["preset"], shpb::solver::kDefaultWavePreset);
  EXPECT_EQ(run_shpb({"scene", "defaults", "static_ucs", "--wave", "wave1"}).code, 2);  // no wave in a static test
  EXPECT_NE(run_shpb({"run", "--help"}).out.find("shpb scene defaults KIND"), std::string::npos);

  const Outcome bad = run_shpb({"scene", "defaults", "static_uc"});
  EXPECT_EQ(bad.code, 2);
  EXPECT_NE(bad.err.find("shpb scene defaults: "), std::string::npos) << bad.err;
  EXPECT_NE(bad.err.find("static_uc"), std::string::npos) << bad.err;
  EXPECT_NE(bad.err.find("static_ucs"), std::string::npos) << bad.err;
  const Outcome scale = run_shpb({"scene", "defaults", "static_ucs", "--resolution-scale", "50"});
  EXPECT_EQ(scale.code, 2);
  EXPECT_NE(scale.err.find("/specimen/resolution_scale"), std::string::npos) << scale.err;
  EXPECT_EQ(run_shpb({"scene", "defaults"}).code, 2);
}
