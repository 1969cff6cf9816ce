// api/cli_flags: what every subcommand of `shpb` uses to declare its flags on its CLI11 App, and the one
// parse that turns a command line into a chosen command or an exit code (api/cli_flags.cpp).
//
// Numbers are read here, not by CLI11: its integers are read with base 0 ("010" is 8) and its doubles
// through long double (rounded twice), so add_integer / add_number check and convert the text
// themselves (std::from_chars, std::stod as before). A bad value is a CLI::ValidationError whose text
// names the flag, the value and what was expected: "--threads: 'x' is not an integer in [1, 256]".
//
// Errors: one line "shpb <command>: <reason>" on stderr and exit 2 for anything the parse refuses (an
// unknown flag, an extra positional, a missing or malformed value) and for UsageError thrown by a body
// once it has its flags (a check that needs more than one flag, a file name of the wrong kind).
#pragma once

#include <CLI/CLI.hpp>

#include <cstdint>
#include <functional>
#include <iosfwd>
#include <map>
#include <memory>
#include <optional>
#include <stdexcept>
#include <string>
#include <vector>

namespace shpb::solver {
// solver/dem/world.hpp, not included here: files that include httplib (whose <resolv.h> defines the
// macro _res) before this header would then compile Eigen after it, and Eigen names a parameter _res.
struct PassAlternation;
}

namespace shpb::api {

using Args = std::vector<std::string>;

// An input error found by a command body after parsing: exit 2 with its text as the reason.
class UsageError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

// The CPUs this process may run on (its affinity mask: a taskset's, a Slurm task's; at most
// $SLURM_CPUS_PER_TASK where that is set), at least 1: the threads a lone run takes by default
// (`shpb run`, a worker's tail run).
int usable_cpus();

// `--alternate KNOB=A,B` of `shpb bench` and `shpb run`: the flag, read as text into `target`, and
// its parse once the run's `threads` are known (solver::parse_alternation; a UsageError naming the
// flag otherwise).
CLI::Option* add_alternate(CLI::App& app, std::string& target);
solver::PassAlternation alternation_flag(const std::string& text, int threads);

// The text as a base-10 integer in [lo, hi], whole string (no sign '+', no spaces); nullopt otherwise.
std::optional<std::int64_t> parse_integer(const std::string& text, std::int64_t lo, std::int64_t hi);

// An integer flag (or positional, for a name without dashes) read into `target`, range [lo, hi].
template <class Int>
CLI::Option* add_integer(CLI::App& app, const std::string& name, Int& target, std::int64_t lo, std::int64_t hi,
                         const std::string& help);

// What a floating-point flag accepts; each is finite.
enum class NumberKind {
  any,       // a number
  positive,  // > 0
  seconds,   // > 0 and < 1e7 (leases, polls)
};
CLI::Option* add_number(CLI::App& app, const std::string& name, double& target, NumberKind kind,
                        const std::string& help);
// The same, handing the value to `set` (a flag in other units than its target).
CLI::Option* add_number(CLI::App& app, const std::string& name, std::function<void(double)> set, NumberKind kind,
                        const std::string& help);
// "2,1.5,1": comma-separated numbers, each > 0 and <= max.
CLI::Option* add_number_list(CLI::App& app, const std::string& name, std::vector<double>& target, double max,
                             const std::string& max_reason, const std::string& help);
// --seeds 1,2,3: packing seeds (specimen.seed values, 0 to 1e9), comma-separated.
CLI::Option* add_seeds(CLI::App& app, std::vector<int>& target, const std::string& help);
// --limits NAME=N,...: raised cost limits of the runs a command admits (docs/scenes.md, "Input limits
// and trust"); NAME one of kCostLimitNames (the solver's CostLimits), N a positive number.
extern const std::vector<std::string> kCostLimitNames;
CLI::Option* add_limits(CLI::App& app, std::map<std::string, double>& target);
// A word from a fixed list ("csv", "md", ...).
CLI::Validator one_of(std::vector<std::string> words);

// "shpb study run" for the App of `study run`.
std::string command_path(const CLI::App& app);

// The command a parse chose: its path for error lines, and its body bound to its parsed flags.
struct Chosen {
  std::string path;
  std::function<int()> run;
};

// Registers a subcommand of `parent`: `declare(app, flags)` puts its flags on its App; when the parse
// selects it, `chosen` gets `body(flags)`. The flags live as long as the App tree.
template <class Flags, class Body>
CLI::App* add_command(CLI::App& parent, const std::string& name, const std::string& summary,
                      void (*declare)(CLI::App&, Flags&), Body body, Chosen& chosen) {
  CLI::App* app = parent.add_subcommand(name, summary);
  auto flags = std::make_shared<Flags>();
  declare(*app, *flags);
  app->callback([app, flags, body, &chosen] {
    chosen.path = command_path(*app);
    chosen.run = [flags, body] { return body(static_cast<const Flags&>(*flags)); };
  });
  return app;
}

// A group of subcommands (`shpb study ...`): one of them is required.
CLI::App* add_group(CLI::App& parent, const std::string& name, const std::string& summary);

// The root App `shpb` with the settings every subcommand inherits (a repeated flag: the last wins).
void configure_root(CLI::App& root);

// Parses `args` (without the program name) into the tree under `root`. nullopt: parsed, run the chosen
// command. Otherwise the exit code: 0 after printing --help to `out`, 2 after one error line on `err`.
std::optional<int> parse_command_line(CLI::App& root, const Args& args, std::ostream& out, std::ostream& err);

// --- template definitions ---

template <class Int>
CLI::Option* add_integer(CLI::App& app, const std::string& name, Int& target, std::int64_t lo, std::int64_t hi,
                         const std::string& help) {
  const auto read = [&target, lo, hi](const std::string& text) {
    target = static_cast<Int>(*parse_integer(text, lo, hi));  // checked below first
  };
  const std::string range = std::to_string(lo) + ", " + std::to_string(hi);
  const std::string expected =
      hi == INT64_MAX ? "an integer >= " + std::to_string(lo) : "an integer in [" + range + "]";
  return app.add_option_function<std::string>(name, read, help)
      ->type_name("INT")
      ->check(CLI::Validator(
          [lo, hi, expected](std::string& text) {
            return parse_integer(text, lo, hi) ? std::string() : "'" + text + "' is not " + expected;
          },
          hi == INT64_MAX ? ">= " + std::to_string(lo) : "[" + range + "]"));
}

}  // namespace shpb::api
