// api/solver_ops: the real solver behind runner::SceneOps, for the study service. Linked into the
// `shpb` executable only, so that the service tests run the same commands over a fake solver. (The
// solver-facing commands, cli_solver.cpp, cli_convergence.cpp and cli_bench.cpp, call the solver
// directly and are part of shpb_api.)
#include "api/service_cli.hpp"
#include "solver/dem/world.hpp"
#include "solver/io/result_keys.hpp"
#include "solver/run_scene.hpp"

namespace shpb::api {

namespace {

using nlohmann::json;

std::vector<runner::PathError> path_errors(const std::vector<solver::InputError>& errors) {
  std::vector<runner::PathError> out;
  for (const auto& e : errors) out.push_back({e.path, e.message});
  return out;
}

// The runner's plan of a scene from the solver's (run_scene.hpp plan_scene): one parse.
runner::PlannedScene plan_solver_scene(nlohmann::json scene, const runner::InputPolicy& policy) {
  const solver::FileAccess files{policy.base_dir, policy.root, policy.files_allowed, policy.refusal};
  solver::CostLimits limits;
  for (const auto& [name, value] : policy.limits) solver::set_cost_limit(limits, name, value);
  solver::ScenePlan p = solver::plan_scene(std::move(scene), files, limits);
  runner::PlannedScene out;
  out.errors = path_errors(p.errors);
  out.admitted = p.admitted;
  if (!out.errors.empty()) return out;
  out.resolved = std::move(p.resolved);
  out.labels = std::move(p.labels);
  out.static_reference = std::move(p.static_reference);
  out.cost_estimate = solver::cost_estimate_json(p.cost);
  return out;
}

}  // namespace

runner::SceneOps solver_scene_ops() {
  runner::SceneOps ops;
  ops.solver_version = solver::kSolverVersion;
  ops.plan = plan_solver_scene;
  ops.compute = [](const nlohmann::json& scene, const runner::ComputeContext& ctx) {
    solver::RunOptions o;
    o.out_dir = ctx.out_dir;
    o.packing_cache = ctx.packing_cache;
    o.start_folder = ctx.start_folder;
    o.static_strength_MPa = ctx.static_strength_MPa;
    o.threads = solver::threads_available() ? ctx.threads : 1;
    return solver::run_scene(scene, o);
  };
  ops.results = runner::result_keys_schema();
  return ops;
}

}  // namespace shpb::api
