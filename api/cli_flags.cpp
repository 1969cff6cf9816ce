// api/cli_flags: see cli_flags.hpp. The numeric readers, and the parse with its error lines: CLI11's
// parse errors are rewritten into one reason each, an unknown flag or an extra argument first (it
// usually explains the rest).
#include "api/cli_flags.hpp"

#include <sched.h>

#include <algorithm>
#include <charconv>
#include <cmath>
#include <cstdlib>
#include <ostream>
#include <sstream>
#include <thread>

#include "solver/dem/world.hpp"

namespace shpb::api {

namespace {

// std::stod on the whole text, finite (what the hand-written parsers accepted).
std::optional<double> parse_number(const std::string& text) {
  std::size_t used = 0;
  double v = 0.0;
  try {
    v = std::stod(text, &used);
  } catch (const std::exception&) {
    return std::nullopt;
  }
  if (used != text.size() || !std::isfinite(v)) return std::nullopt;
  return v;
}

std::string join(const std::vector<std::string>& words, const std::string& sep) {
  std::string text;
  for (const auto& w : words) text += (text.empty() ? "" : sep) + w;
  return text;
}

std::vector<std::string> subcommand_names(const CLI::App& app) {
  std::vector<std::string> names;
  for (const CLI::App* sub : app.get_subcommands([](const CLI::App*) { return true; }))
    names.push_back(sub->get_name());
  return names;
}

std::vector<std::string> flag_names(const CLI::App& app) {
  std::vector<std::string> names;
  for (const CLI::Option* opt : app.get_options())
    for (const auto& name : opt->get_lnames()) names.push_back("--" + name);
  return names;
}

// The chain of selected commands: root, then each selected subcommand.
std::vector<const CLI::App*> selected_chain(const CLI::App& root) {
  std::vector<const CLI::App*> chain{&root};
  while (!chain.back()->get_subcommands().empty()) chain.push_back(chain.back()->get_subcommands().front());
  return chain;
}

// The reason for an argument no command took: an unknown flag, an unknown command or a stray positional.
std::string extra_reason(const CLI::App& app, const std::string& extra) {
  if (extra.rfind("-", 0) == 0)
    return "unknown flag " + extra.substr(0, extra.find('=')) + " (expected one of: " + join(flag_names(app), ", ") +
           ")";
  const auto commands = subcommand_names(app);
  if (!commands.empty()) return "unknown command '" + extra + "' (expected one of: " + join(commands, ", ") + ")";
  return "unexpected argument '" + extra + "'";
}

}  // namespace

CLI::Option* add_alternate(CLI::App& app, std::string& target) {
  return app
      .add_option("--alternate", target,
                  "a measurement within one process: switch KNOB (threads, bond_block, row_scatter, prefetch; "
                  "none changes a result) between A and B every 8 contact passes and time each value's passes "
                  "apart; the first pass after each switch is left out (docs/performance.md)")
      ->type_name("KNOB=A,B");
}

solver::PassAlternation alternation_flag(const std::string& text, int threads) {
  try {
    return solver::parse_alternation(text, threads);
  } catch (const std::invalid_argument& e) {
    throw UsageError(std::string("--alternate: ") + e.what());
  }
}

int usable_cpus() {
  cpu_set_t set;
  CPU_ZERO(&set);
  int n = sched_getaffinity(0, sizeof(set), &set) == 0 ? CPU_COUNT(&set)
                                                       : static_cast<int>(std::thread::hardware_concurrency());
  // A Slurm task's allocation, where its node does not bind tasks to their CPUs (task/none).
  if (const char* slurm = std::getenv("SLURM_CPUS_PER_TASK"))
    if (const auto cap = parse_integer(slurm, 1, 1 << 20)) n = static_cast<int>(std::min<std::int64_t>(n, *cap));
  return std::max(1, n);
}

std::optional<std::int64_t> parse_integer(const std::string& text, std::int64_t lo, std::int64_t hi) {
  std::int64_t v = 0;
  const char* end = text.data() + text.size();
  const auto [ptr, ec] = std::from_chars(text.data(), end, v);
  if (text.empty() || ec != std::errc() || ptr != end || v < lo || v > hi) return std::nullopt;
  return v;
}

CLI::Option* add_number(CLI::App& app, const std::string& name, double& target, NumberKind kind,
                        const std::string& help) {
  return add_number(
      app, name, [&target](double v) { target = v; }, kind, help);
}

CLI::Option* add_number(CLI::App& app, const std::string& name, std::function<void(double)> set, NumberKind kind,
                        const std::string& help) {
  const auto ok = [kind](double v) {
    switch (kind) {
      case NumberKind::any:
        return true;
      case NumberKind::positive:
        return v > 0.0;
      case NumberKind::seconds:
        return v > 0.0 && v < 1e7;
    }
    return false;
  };
  const char* expected = kind == NumberKind::any        ? "a number"
                         : kind == NumberKind::positive ? "a positive number"
                                                        : "a positive number of seconds (below 1e7)";
  return app
      .add_option_function<std::string>(
          name, [set](const std::string& text) { set(*parse_number(text)); }, help)
      ->type_name(kind == NumberKind::seconds ? "SECONDS" : "NUMBER")
      ->check(CLI::Validator(
          [ok, expected](std::string& text) {
            const auto v = parse_number(text);
            return v && ok(*v) ? std::string() : "'" + text + "' is not " + expected;
          },
          ""));
}

const std::vector<std::string> kCostLimitNames = {"particles", "bar_elements", "steps", "memory_bytes"};

CLI::Option* add_limits(CLI::App& app, std::map<std::string, double>& target) {
  const auto read = [](const std::string& text, std::map<std::string, double>& values) -> std::string {
    std::string names;
    for (const auto& n : kCostLimitNames) names += (names.empty() ? "" : ", ") + n;
    std::stringstream in(text);
    std::string item;
    while (std::getline(in, item, ',')) {
      const auto eq = item.find('=');
      const std::string key = item.substr(0, eq);
      if (eq == std::string::npos ||
          std::find(kCostLimitNames.begin(), kCostLimitNames.end(), key) == kCostLimitNames.end())
        return "'" + item.substr(0, 40) + "': expected NAME=N with NAME one of " + names;
      const auto v = parse_number(item.substr(eq + 1));
      if (!v || !(*v > 0.0)) return "'" + item.substr(0, 40) + "': N is not a positive number";
      values[key] = *v;
    }
    return values.empty() ? "'" + text + "' is an empty list" : std::string();
  };
  return app
      .add_option_function<std::string>(
          "--limits", [&target, read](const std::string& text) { read(text, target); },
          "raise the cost limits of a run: particles, bar_elements, steps, memory_bytes (docs/scenes.md, "
          "\"Input limits and trust\")")
      ->type_name("NAME=N,...")
      ->check(CLI::Validator(
          [read](std::string& text) {
            std::map<std::string, double> values;
            return read(text, values);
          },
          ""));
}

CLI::Option* add_seeds(CLI::App& app, std::vector<int>& target, const std::string& help) {
  return app.add_option("--seeds", target, help)->delimiter(',')->check(CLI::Range(0, 1000000000))->type_name("1,2,3");
}

CLI::Option* add_number_list(CLI::App& app, const std::string& name, std::vector<double>& target, double max,
                             const std::string& max_reason, const std::string& help) {
  // The items of a valid list, or the reason it is not one.
  const auto read = [max, max_reason](const std::string& text, std::vector<double>& values) -> std::string {
    std::stringstream in(text);
    std::string item;
    while (std::getline(in, item, ',')) {
      const auto v = parse_number(item);
      if (!v || !(*v > 0.0)) return "'" + item + "' is not a positive number";
      if (*v > max) {
        std::ostringstream bound;
        bound << max;
        return "'" + item + "' > " + bound.str() + " " + max_reason;
      }
      values.push_back(*v);
    }
    return values.empty() ? "'" + text + "' is an empty list" : std::string();
  };
  return app
      .add_option_function<std::string>(
          name,
          [&target, read](const std::string& text) {
            target.clear();
            read(text, target);
          },
          help)
      ->type_name("LIST")
      ->check(CLI::Validator(
          [read](std::string& text) {
            std::vector<double> values;
            return read(text, values);
          },
          ""));
}

CLI::Validator one_of(std::vector<std::string> words) {
  const std::string list = join(words, "|");
  return CLI::Validator(
      [words, list](std::string& text) {
        for (const auto& w : words)
          if (text == w) return std::string();
        return "'" + text + "' is not one of: " + join(words, ", ");
      },
      "{" + list + "}");
}

std::string command_path(const CLI::App& app) {
  return app.get_parent() ? command_path(*app.get_parent()) + " " + app.get_name() : app.get_name();
}

CLI::App* add_group(CLI::App& parent, const std::string& name, const std::string& summary) {
  CLI::App* group = parent.add_subcommand(name, summary);
  group->require_subcommand(1);
  return group;
}

void configure_root(CLI::App& root) {
  root.require_subcommand(1);
  root.option_defaults()->multi_option_policy(CLI::MultiOptionPolicy::TakeLast);
  root.get_formatter()->column_width(34);
}

std::optional<int> parse_command_line(CLI::App& root, const Args& args, std::ostream& out, std::ostream& err) {
  std::vector<std::string> reversed(args.rbegin(), args.rend());  // CLI11 takes them last first
  try {
    root.parse(reversed);
    return std::nullopt;
  } catch (const CLI::ParseError& e) {
    const auto chain = selected_chain(root);
    // --help, also on a line with other errors (CLI11 validates values before it looks at --help).
    const bool help = std::any_of(chain.begin(), chain.end(), [](const CLI::App* app) {
      return app->get_help_ptr() != nullptr && app->get_help_ptr()->count() > 0;
    });
    if (help || e.get_exit_code() == static_cast<int>(CLI::ExitCodes::Success)) {
      out << root.help();
      return 0;
    }
    std::string reason = e.what();
    if (dynamic_cast<const CLI::RequiredError*>(&e) && !subcommand_names(*chain.back()).empty())
      reason = "expected a command (one of: " + join(subcommand_names(*chain.back()), ", ") + ")";
    // An argument that no command took, deepest command first.
    for (auto it = chain.rbegin(); it != chain.rend(); ++it) {
      std::vector<std::string> extras = (*it)->remaining();
      std::erase(extras, std::string("--"));
      if (!extras.empty()) {
        reason = extra_reason(**it, extras.front());
        err << command_path(**it) << ": " << reason << "\n";
        return 2;
      }
    }
    err << command_path(*chain.back()) << ": " << reason << "\n";
    return 2;
  }
}

}  // namespace shpb::api
