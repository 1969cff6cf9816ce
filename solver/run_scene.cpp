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
  json key = scene_to_json(s).at("specimen");
  key["packing_version"] = kPackingVersion;
  key["kn_MN_per_m"] = genesis_kn(s) / 1e6;  // genesis compacts with the contact stiffness
  const std::string prefix = "packing-" + hex64(fnv1a(key.dump())) + "-";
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

std::vector<InputError> admit_scene(json& scene, const FileAccess& files, const CostLimits& limits) {
  std::vector<InputError> errors = inline_wave_file(scene, files);
  if (!errors.empty()) return errors;
  std::vector<InputError> parse_errors;
  const Scene s = parse_scene(scene, parse_errors, files);
  if (!parse_errors.empty()) return errors;  // reported by validate_scene
  return check_cost(estimate_cost(s), limits);
}

json cost_estimate_json(const CostEstimate& e) {
  return {{"particles", std::llround(e.particles)}, {"bar_elements", std::llround(e.bar_elements)},
          {"steps", std::llround(e.steps)},         {"memory_bytes", std::llround(e.memory_bytes)},
          {"simulated_s", e.simulated_s},           {"dt_s", e.dt_s}};
}

json static_reference_scene(const json& scene) {
  Scene s = parse_or_throw(scene);
  if (!*s.kind->static_reference) return nullptr;
  s.kind = find_scene_kind(s.kind->static_reference);
  s.kind_options = default_kind_options(*s.kind);
  s.contact.beta_n_prime = 0.0;  // the static strength of the packing is that of the plain bond
  s.contact.beta_s_prime = 0.0;
  // With beta' = 0 every rate velocity gives the same bits (FilteredBond), so the reference is
  // written with the default law: studies under either law share one static run.
  s.contact.law_name = default_law().name;
  s.contact.law_options.clear();
  for (const LawKey& key : default_law().keys) s.contact.law_options.push_back(key.default_value * key.to_si);
  // The static test at its own default step, whatever step the SHPB run takes: its strength does
  // not depend on it (docs/model.md), and SHPB runs at any dt_safety share one reference.
  s.solver.dt_safety = default_dt_safety(*s.kind);
  s.output = OutputParams{};
  s.loading = StaticLoading{};
  return scene_to_json(s);
}

json run_scene(const json& scene, const RunOptions& options) {
  const Scene requested = parse_or_throw(scene, options.files);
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
  measure_packing(packing, world, s.specimen, stats);
  RunRecord rec = run_kind(s, std::move(world));
  rec.packing = stats;

  json result = result_json(rec, scene_to_json(requested), options.static_strength_MPa * 1e6);
  result["packing"]["cached"] = cached;
  result["cost_estimate"] = cost_estimate_json(estimate);
  result["threads"] = options.threads;
  // A run driven by a lab record carries its comparison with it (solver/records).
  if (json comparison = records::record_comparison(rec, options.out_dir); !comparison.is_null()) {
    result[result_keys::kRecordTransmittedRms] = comparison["transmitted"]["rms_over_measured_peak"];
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
