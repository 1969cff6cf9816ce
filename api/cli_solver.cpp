// Solver-facing subcommands of `shpb`: pack, run, scene defaults (calibrate, convergence and bench have files
// of their own). Each is a declare_* function that puts its flags on its CLI::App (api/cli.hpp) and a body that
// reads a scene file and prints JSON where scripts read it. An invalid scene is an input error (exit 2)
// listing every error by its JSON pointer.
#include <algorithm>
#include <cstdlib>
#include <cmath>
#include <filesystem>
#include <iostream>
#include <map>


#include <nlohmann/json.hpp>

#include "api/cli.hpp"
#include "api/cli_flags.hpp"
#include "runner/bounded_json.hpp"
#include "solver/dem/packing.hpp"
#include "solver/io/packing_file.hpp"
#include "solver/scenes/kind_names.hpp"
#include "solver/input_file.hpp"
#include "solver/run_scene.hpp"
#include "solver/io/scene_json.hpp"
#include "solver/scenes/scene_run.hpp"

namespace shpb::api {

// Scene files: regular files up to this size (a scene with the most inline samples is ~2 MB).
constexpr std::size_t kMaxSceneFileBytes = 16 * 1024 * 1024;

nlohmann::json read_json_file(const std::string& path) {
  std::error_code ec;
  if (std::filesystem::is_directory(path, ec))
    throw UsageError("'" + path + "' is a folder, expected a scene JSON file");
  if (!std::filesystem::exists(path, ec)) throw UsageError("cannot read scene file '" + path + "'");
  std::string text;
  try {
    text = solver::read_input_file(path, kMaxSceneFileBytes);
  } catch (const solver::InputFileError& e) {
    throw UsageError(std::string("cannot read scene file: ") + e.what());
  }
  try {
    return runner::parse_bounded_json(text);
  } catch (const nlohmann::json::parse_error& e) {
    throw UsageError(path + ": invalid JSON: " + e.what());
  } catch (const runner::JsonTooDeep& e) {
    throw UsageError(path + ": refused: " + e.what());
  }
}

// A scene file's wave CSV path resolves from the scene file's folder.
solver::FileAccess scene_file_access(const std::string& scene_path) {
  solver::FileAccess files;
  files.base_dir = std::filesystem::path(scene_path).parent_path().string();
  return files;
}

namespace {

using nlohmann::json;

solver::CostLimits cost_limits(const std::map<std::string, double>& raised) {
  solver::CostLimits limits;
  for (const auto& [name, value] : raised) solver::set_cost_limit(limits, name, value);
  return limits;
}

std::string error_list(const std::vector<solver::InputError>& errors) {
  std::string text;
  for (const auto& e : errors) text += (text.empty() ? "" : "; ") + e.path + ": " + e.message;
  return text;
}

}  // namespace

int guarded(std::ostream& err, const std::string& name, const std::function<int()>& body) {
  try {
    return body();
  } catch (const solver::SceneError& e) {
    err << "shpb " << name << ": invalid scene: " << error_list(e.errors()) << "\n";
    return 2;
  }
}

void declare_pack(CLI::App& app, PackFlags& f) {
  app.add_option("SCENE", f.scene, "scene file (JSON); its 'specimen' block and contact kn are used");
  app.add_option("--preset", f.preset, "the paper's specimen (Table 2) instead of a scene file")
      ->check(one_of({"paper"}));
  app.add_option("--out", f.out, "save the packing: HDF5 (/packing/x, /packing/radius) or 'x y z r' text (m)")
      ->type_name("FILE.h5|FILE.txt");
  app.footer(
      "Generates the scene's bonded specimen and prints particles, bonds, porosity, coordination,\n"
      "seed, wall_s and the genesis details as JSON.");
}

int cmd_pack(const PackFlags& f, std::ostream& out, std::ostream& err) {
  return guarded(err, "pack", [&] {
    json scene;
    if (!f.preset.empty()) {
      if (!f.scene.empty()) throw UsageError("give a scene file or --preset, not both");
      scene = {{"type", solver::kind_names::kStaticBrazilian}, {"specimen", {{"preset", "paper"}}}};
    } else {
      if (f.scene.empty()) throw UsageError("expected one scene file (or --preset paper)");
      scene = read_json_file(f.scene);
    }
    std::vector<solver::InputError> errors;
    const solver::Scene parsed = solver::parse_scene(scene, errors, scene_file_access(f.scene));
    if (!errors.empty()) throw solver::SceneError(errors);
    errors = solver::check_cost(solver::estimate_cost(parsed), solver::CostLimits{});
    if (!errors.empty()) throw solver::SceneError(errors);
    // The packing `shpb run` makes of this scene: resolution scale applied (radii and kn).
    const solver::Scene s = solver::effective(parsed);
    std::string out_file;
    if (!f.out.empty()) {
      out_file = f.out;
      const bool ok = out_file.ends_with(".h5") || out_file.ends_with(".txt");
      if (!ok) throw UsageError("--out '" + out_file + "': expected a .h5 or .txt file name");
    }
    const solver::SpecimenSpec& spec = s.specimen;
    solver::PackingStats stats;
    const solver::Packing packing = solver::scene_genesis(s, &stats);
    solver::WorldParams params;
    params.law = s.contact.law();
    params.density = spec.density;
    const solver::World world = solver::bonded_world(packing, spec, params);
    solver::measure_packing(world, spec, stats);
    if (out_file.ends_with(".h5")) solver::save_packing_h5(packing, spec, out_file);
    else if (!out_file.empty()) solver::save_packing_text(packing, out_file);
    const json j = {{"particles", stats.particles},
                    {"bonds", stats.bonds},
                    {"porosity", stats.porosity},
                    {"coordination", stats.coordination},
                    {"seed", stats.seed},
                    {"wall_s", stats.wall_s},
                    {"radius_scale", stats.radius_scale},
                    {"genesis_pressure_reached_GPa", stats.pressure / 1e9},
                    {"genesis_steps", stats.steps},
                    {"genesis_passes", stats.passes}};
    out << j.dump(2) << "\n";
    return 0;
  });
}

void declare_scene_defaults(CLI::App& app, SceneDefaultsFlags& f) {
  std::vector<std::string> kinds, laws;
  for (const solver::SceneKind* k : solver::scene_kinds()) kinds.emplace_back(k->name);
  for (const solver::LawStyle* l : solver::law_table()) laws.emplace_back(l->name);
  app.add_option("KIND", f.kind, "scene kind")->required()->check(one_of(kinds));
  app.add_option("--law", f.law, "contact law (default " + laws.front() + ")")->check(one_of(laws));
  std::vector<std::string> waves = solver::preset_names();
  waves.insert(waves.end(), {"half_sine", "trapezoid"});
  app.add_option("--wave", f.wave,
                 "SHPB kinds: a preset or a shape, with its own defaults (default " +
                     std::string(solver::kDefaultWavePreset) + ")")
      ->check(one_of(waves));
  add_number(app, "--resolution-scale", f.resolution_scale, NumberKind::positive,
             "specimen.resolution_scale: the contact kn, ks, nb, sb defaults depend on it (default 1)");
  app.footer(
      "Prints the scene {\"type\": KIND} as the solver resolves it: every key with the default the scene\n"
      "reader fills in (the canonical form a run's hash covers). Keys in a scene file override these.");
}

int cmd_scene_defaults(const SceneDefaultsFlags& f, std::ostream& out, std::ostream& err) {
  return guarded(err, "scene defaults", [&] {
    json scene = {{"type", f.kind}};
    if (!f.law.empty()) scene["contact"] = {{"law", f.law}};
    if (f.wave == "half_sine" || f.wave == "trapezoid") scene["wave"] = {{"shape", f.wave}};
    else if (!f.wave.empty()) scene["wave"] = {{"preset", f.wave}};
    if (f.resolution_scale > 0.0) scene["specimen"] = {{"resolution_scale", f.resolution_scale}};
    out << solver::resolve_scene(scene).dump(2) << "\n";
    return 0;
  });
}

void declare_run(CLI::App& app, RunFlags& f) {
  app.add_option("SCENE", f.scene, "scene file (JSON)")->required();
  app.add_option("--out", f.out, "folder for result.json and run.h5")->required()->type_name("DIR");
  add_number(app, "--static-strength-MPa", f.static_strength_MPa, NumberKind::any,
             "static strength of the same packing: the DIF denominator of an SHPB scene");
  app.add_option("--packing-cache", f.packing_cache, "folder of packings shared between runs")->type_name("DIR");
  app.add_option("--start-folder", f.start_folder,
                 "folder of SHPB shared starts: a run begins where an earlier run of the same scene but its "
                 "beta' left its state before any bond reached a static strength, or leaves one there "
                 "(the same result to the bit; docs/performance.md)")
      ->type_name("DIR");
  add_integer(app, "--threads", f.threads, 1, 256,
              "threads inside the run (-DSHPB_THREADS=ON builds); the results do not change. Several runs "
              "side by side on one machine: --threads 1 each")
      ->default_str("the CPUs this process may use");
  add_limits(app, f.limits);
  add_alternate(app, f.alternate);
  std::string kinds;
  for (const solver::SceneKind* k : solver::scene_kinds())
    kinds += "\n  " + std::string(k->name) +
             std::string(18 - std::min<std::size_t>(17, std::string(k->name).size()), ' ') + k->summary;
  app.footer(
      "Runs one scene, writes DIR/result.json and DIR/run.h5 and prints result.json (without the scene).\n"
      "Scene kinds (\"type\", solver/scenes/kinds/):" +
      kinds +
      "\nA key a scene leaves out takes its default: `shpb scene defaults KIND` prints them all (docs/scenes.md).");
}

int cmd_run(const RunFlags& f, std::ostream& out, std::ostream& err) {
  return guarded(err, "run", [&] {
    solver::RunOptions options;
    options.out_dir = f.out;
    options.static_strength_MPa = f.static_strength_MPa;
    options.packing_cache = f.packing_cache;
    options.start_folder = f.start_folder;
    if (std::error_code ec; !f.start_folder.empty() && std::filesystem::exists(f.start_folder, ec) &&
                            !std::filesystem::is_directory(f.start_folder, ec))
      throw UsageError("--start-folder: '" + f.start_folder + "' is a file, expected a folder (made when missing)");
    if (f.threads > 1 && !solver::threads_available())
      throw UsageError("--threads: " + std::to_string(f.threads) +
                       ", this build has no threads (configure with -DSHPB_THREADS=ON); expected 1");
    options.threads = f.threads > 0 ? f.threads : solver::threads_available() ? usable_cpus() : 1;
    if (!f.alternate.empty()) options.alternate = alternation_flag(f.alternate, options.threads);
    options.files = scene_file_access(f.scene);
    options.limits = cost_limits(f.limits);
    const json result = solver::run_scene(read_json_file(f.scene), options);
    json summary = result;
    summary.erase("scene");
    out << summary.dump(2) << "\n";
    return 0;
  });
}

}  // namespace shpb::api
