// The JSON entry points of the solver (run_scene.hpp): validation, resolution, the static reference
// of an SHPB scene, and a full run with its packing taken from (or added to) the packing cache.
#include "solver/run_scene.hpp"

#include <cerrno>
#include <cmath>
#include <cstdio>
#include <fstream>
#include <optional>
#include <fcntl.h>
#include <sys/file.h>
#include <unistd.h>

#include "solver/fnv1a.hpp"
#include "solver/io/result_keys.hpp"
#include "solver/input_file.hpp"
#include "solver/dem/packing.hpp"
#include "solver/io/packing_file.hpp"
#include "solver/io/run_output.hpp"
#include "solver/io/scene_json.hpp"
#include "solver/records/record_scene.hpp"
#include "solver/scenes/scene_run.hpp"

namespace shpb::solver {

using nlohmann::json;

namespace {

// Version of the genesis algorithm: part of the packing cache key.
constexpr int kPackingVersion = 1;

Scene parse_or_throw(const json& scene, const FileAccess& files = {}) {
  std::vector<InputError> errors;
  Scene s = parse_scene(scene, errors, files);
  if (!errors.empty()) throw SceneError(std::move(errors));
  return s;
}

// Cache files are named packing-KEY-CONTENT.h5: KEY hashes what makes the packing (specimen, kn,
// genesis version), CONTENT the file's own bytes. A file whose bytes no longer hash to its name
// (changed, truncated, corrupt) is never used; the packing is made again and saved beside it.
constexpr std::size_t kMaxPackingFileBytes = std::size_t(1) << 30;

// What makes a packing, field by field of the effective scene (resolution scale applied): every
// specimen field genesis reads, the stiffness it compacts with and the genesis version. The bits
// of each value, so two scenes share a packing exactly when genesis would make the same one.
std::uint64_t packing_key(const Scene& s) {
  const SpecimenSpec& p = s.specimen;
  Fnv1a h;
  h.add("shpb-packing\n");
  const auto add = [&](const auto& v) { h.add(&v, sizeof v); };
  add(kPackingVersion);
  for (const double v : {p.diameter, p.thickness, p.radius_min, p.radius_max, p.density, p.genesis_pressure,
                         p.gap_tolerance, p.pressure_tolerance, p.scale_tolerance, genesis_kn(s)})
    add(v);
  add(p.seed);
  add(p.max_steps);
  return h.value();
}

// An exclusive flock on a file, released when it goes out of scope or the process dies (so a killed
// worker never leaves a stale lock behind).
class FileLock {
 public:
  explicit FileLock(const std::filesystem::path& file) : fd_(::open(file.c_str(), O_RDWR | O_CREAT | O_CLOEXEC, 0644)) {
    if (fd_ >= 0)
      while (::flock(fd_, LOCK_EX) != 0 && errno == EINTR) {}
  }
  ~FileLock() {
    if (fd_ >= 0) ::close(fd_);
  }
  FileLock(const FileLock&) = delete;
  FileLock& operator=(const FileLock&) = delete;

 private:
  int fd_;
};

// The packing of a scene: loaded from the cache when this specimen and seed were made before. The
// genesis of one packing runs once: a worker that needs a packing another is building waits on its
// lock file and then loads it instead of building it again.
Packing scene_packing(const Scene& s, const std::filesystem::path& cache, PackingStats& stats, bool& cached) {
  const std::string prefix = "packing-" + hex64(packing_key(s)) + "-";
  cached = false;
  const auto find_cached = [&]() -> std::optional<Packing> {
    std::error_code ec;
    if (cache.empty() || !std::filesystem::is_directory(cache, ec)) return std::nullopt;
    for (const auto& entry : std::filesystem::directory_iterator(cache, ec)) {
      const std::string name = entry.path().filename().string();
      if (name.size() != prefix.size() + 16 + 3 || name.rfind(prefix, 0) != 0 || !name.ends_with(".h5")) continue;
      try {
        if (hex64(fnv1a(read_input_file(entry.path().string(), kMaxPackingFileBytes))) !=
            name.substr(prefix.size(), 16))
          continue;
        Packing packing = load_packing_h5(entry.path().string());
        cached = true;
        stats.seed = s.specimen.seed;
        return packing;
      } catch (const std::exception&) {
        continue;  // unreadable: made again below
      }
    }
    return std::nullopt;
  };
  if (auto p = find_cached()) return std::move(*p);
  std::optional<FileLock> lock;
  if (!cache.empty()) {
    std::filesystem::create_directories(cache);
    lock.emplace(cache / (prefix + "lock"));
    if (auto p = find_cached()) return std::move(*p);  // made while this one waited
  }
  Packing packing = scene_genesis(s, &stats);
  if (!cache.empty()) {
    const std::filesystem::path tmp = cache / (prefix + "tmp" + std::to_string(::getpid()));
    save_packing_h5(packing, s.specimen, tmp.string());
    const std::string content = hex64(fnv1a(read_input_file(tmp.string(), kMaxPackingFileBytes)));
    std::filesystem::rename(tmp, cache / (prefix + content + ".h5"));  // atomic: no reader sees half a file
  }
  return packing;
}

}  // namespace

std::vector<InputError> validate_scene(const json& scene, const FileAccess& files) {
  std::vector<InputError> errors;
  parse_scene(scene, errors, files);
  return errors;
}

json resolve_scene(const json& scene, const FileAccess& files) { return scene_to_json(parse_or_throw(scene, files)); }

json cost_estimate_json(const CostEstimate& e) {
  return {{"particles", std::llround(e.particles)}, {"bar_elements", std::llround(e.bar_elements)},
          {"steps", std::llround(e.steps)},         {"memory_bytes", std::llround(e.memory_bytes)},
          {"simulated_s", e.simulated_s},           {"dt_s", e.dt_s}};
}

std::optional<Scene> static_reference(const Scene& scene) {
  if (!*scene.kind->static_reference) return std::nullopt;
  Scene s = scene;
  s.kind = find_scene_kind(s.kind->static_reference);
  s.kind_options = default_kind_options(*s.kind);
  s.contact.beta_n_prime = 0.0;  // the static strength of the packing is that of the plain bond
  s.contact.beta_s_prime = 0.0;
  // With beta' = 0 every rate velocity gives the same bits (FilteredBond), so the reference is
  // written with the default law: studies under either law share one static run.
  s.contact.law_name = default_law().name;
  s.contact.law_options = default_options(default_law().keys);
  // The static test at its own default step, whatever step the SHPB run takes: its strength does
  // not depend on it (docs/model.md), and SHPB runs at any dt_safety share one reference.
  s.solver.dt_safety = default_dt_safety(*s.kind);
  s.output = OutputParams{};
  s.loading = StaticLoading{};
  s.shpb = ShpbSetup{};  // a static test has no bars: nothing of the dynamic rig is carried over
  return s;
}

json static_reference_scene(const json& scene) {
  const std::optional<Scene> ref = static_reference(parse_or_throw(scene));
  return ref ? scene_to_json(*ref) : json(nullptr);
}

json scene_labels(const Scene& s) {
  json l = json::object();
  if (s.kind->rig == TestRig::bars) {
    // As the resolved scene names its wave: a preset or a shape by its name, a lab record "custom".
    const bool record = s.shpb.wave_name.rfind(records::kRecordWavePrefix, 0) == 0;
    l["wave"] = record ? std::string("custom") : s.shpb.wave_name;
  } else {
    l["wave"] = nullptr;
  }
  l["beta_n"] = s.contact.beta_n_prime;
  l["beta_s"] = s.contact.beta_s_prime;
  l["seed"] = s.specimen.seed;
  l["type"] = s.kind->name;
  return l;
}

ScenePlan plan_scene(json scene, const FileAccess& files, const CostLimits& limits) {
  ScenePlan plan;
  plan.errors = inline_wave_file(scene, files);
  if (!plan.errors.empty()) {
    plan.admitted = false;
    return plan;
  }
  // The admitted scene names no file left to read but a lab record, whose path inline_wave_file
  // checked under `files` and replaced by the one allowed: read from there as it is.
  plan.scene = parse_scene(scene, plan.errors);
  if (!plan.errors.empty()) return plan;
  plan.cost = estimate_cost(plan.scene);
  plan.errors = check_cost(plan.cost, limits);
  if (!plan.errors.empty()) {
    plan.admitted = false;
    return plan;
  }
  plan.resolved = scene_to_json(plan.scene);
  plan.labels = scene_labels(plan.scene);
  if (const std::optional<Scene> ref = static_reference(plan.scene)) {
    std::vector<InputError> errors = validate(*ref);
    records::check_scene_against_record(*ref, errors);
    if (!errors.empty()) throw SceneError(std::move(errors));
    plan.static_reference = scene_to_json(*ref);
  }
  return plan;
}

std::string shared_start_key(const Scene& scene, bool law_state_moves) {
  if (scene.kind->rig != TestRig::bars || build_identity().empty()) return "";
  json key = scene_to_json(scene);
  json& contact = key["contact"];
  contact.erase("beta_n");
  contact.erase("beta_s");
  return json{
      {"scene", key}, {"law_state_moves", law_state_moves}, {"solver", kSolverVersion}, {"build", build_identity()}}
      .dump();
}

json run_scene(const json& scene, const RunOptions& options) {
  return run_scene(parse_or_throw(scene, options.files), options);
}

json run_scene(const Scene& requested, const RunOptions& options) {
  const CostEstimate estimate = estimate_cost(requested);
  if (options.limits) {
    std::vector<InputError> over = check_cost(estimate, *options.limits);
    if (!over.empty()) throw SceneError(std::move(over));
  }
  const Scene s = effective(requested);
  PackingStats stats;
  bool cached = false;
  const Packing packing = scene_packing(s, options.packing_cache, stats, cached);
  World world = scene_world(s, packing);
  world.params.threads = options.threads;
  world.params.alternate = options.alternate;
  measure_packing(packing, world, s.specimen, stats);
  RunContext context;
  if (!options.start_folder.empty()) {
    context.start_folder = options.start_folder;
    const bool moves = world.params.law_style->state_moves(world.params);
    context.start_key = shared_start_key(requested, moves);
    // A run whose law state stands still may also begin from the start of the runs whose state
    // moves: the state it would have is the law's initial one (RunContext::start_key_moving).
    if (!moves && world.params.law_style->bond_state > 0) context.start_key_moving = shared_start_key(requested, true);
  }
  RunRecord rec = run_kind(s, std::move(world), context);
  rec.packing = stats;

  json result = result_json(rec, scene_to_json(requested), options.static_strength_MPa * 1e6);
  result["packing"]["cached"] = cached;
  result["cost_estimate"] = cost_estimate_json(estimate);
  result["threads"] = options.threads;
  // A run driven by a lab record carries its comparison with it (solver/records).
  if (json comparison = records::record_comparison(rec, options.out_dir); !comparison.is_null()) {
    if (const json& rms = comparison["transmitted"]["rms_over_measured_peak"]; rms.is_number())
      result[result_keys::kRecordTransmittedRms] = rms;
    result["record_comparison"] = std::move(comparison);
  }
  if (!options.out_dir.empty()) {
    std::filesystem::create_directories(options.out_dir);
    write_run_h5(rec, result, options.out_dir / "run.h5");
    if (!rec.snapshots.empty()) write_xdmf(rec, options.out_dir / "run.h5", options.out_dir / "run.xdmf");
    const std::filesystem::path tmp = options.out_dir / "result.json.tmp";
    {
      std::ofstream out(tmp);
      out << result.dump(2) << "\n";
      if (!out) throw std::runtime_error("cannot write " + tmp.string());
    }
    std::filesystem::rename(tmp, options.out_dir / "result.json");
  }
  return result;
}

}  // namespace shpb::solver
