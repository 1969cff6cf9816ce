// api/solver_ops: the real solver behind runner::SceneOps, for the study service. Linked into the
// `shpb` executable only, so that the service tests run the same commands over a fake solver. (The
// solver-facing commands, cli_solver.cpp, cli_convergence.cpp and cli_bench.cpp, call the solver
// directly and are part of shpb_api.)
#include "api/service_cli.hpp"
#include "solver/io/result_keys.hpp"
#include "solver/run_scene.hpp"

namespace shpb::api {

namespace {

using nlohmann::json;

// The DIF table's labels of a resolved scene: the wave (its preset, else its shape, else "custom"),
// beta'_n, beta'_s, the packing seed and the scene type.
json scene_labels(const json& s) {
  json l = json::object();
  const auto get = [&](const char* ptr) -> json {
    const json::json_pointer p(ptr);
    return s.contains(p) ? s.at(p) : json();
  };
  json wave = get("/wave/preset");
  if (wave.is_null()) wave = get("/wave/shape");
  if (wave.is_null() && s.contains("wave")) wave = "custom";
  l["wave"] = wave;
  l["beta_n"] = get("/contact/beta_n");
  l["beta_s"] = get("/contact/beta_s");
  l["seed"] = get("/specimen/seed");
  l["type"] = get("/type");
  return l;
}

// The keys of solver::run_scene's result JSON that the runner stores (solver/run_output.cpp writes them).
runner::ResultSchema solver_result_schema() { return runner::result_keys_schema(); }

}  // namespace

runner::SceneOps solver_scene_ops() {
  runner::SceneOps ops;
  ops.solver_version = solver::kSolverVersion;
  ops.validate = [](const nlohmann::json& scene) {
    std::vector<runner::PathError> out;
    for (const auto& e : solver::validate_scene(scene)) out.push_back({e.path, e.message});
    return out;
  };
  ops.resolve = [](const nlohmann::json& scene) { return solver::resolve_scene(scene); };
  ops.static_reference = [](const nlohmann::json& scene) { return solver::static_reference_scene(scene); };
  ops.compute = [](const nlohmann::json& scene, const runner::ComputeContext& ctx) {
    solver::RunOptions o;
    o.out_dir = ctx.out_dir;
    o.packing_cache = ctx.packing_cache;
    o.static_strength_MPa = ctx.static_strength_MPa;
    return solver::run_scene(scene, o);
  };
  ops.admit = [](nlohmann::json& scene, const runner::InputPolicy& policy) {
    solver::FileAccess files{policy.base_dir, policy.root, policy.files_allowed, policy.refusal};
    solver::CostLimits limits;
    for (const auto& [name, value] : policy.limits) solver::set_cost_limit(limits, name, value);
    std::vector<runner::PathError> out;
    for (const auto& e : solver::admit_scene(scene, files, limits)) out.push_back({e.path, e.message});
    return out;
  };
  ops.labels = scene_labels;
  ops.results = solver_result_schema();
  return ops;
}

}  // namespace shpb::api
