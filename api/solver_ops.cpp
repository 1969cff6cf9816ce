// api/solver_ops: the real solver behind runner::SceneOps. The only api/ file that calls the solver's
// entry points (solver/run_scene.hpp), and so linked into the `shpb` executable only: the libraries
// and the service tests build without the physics.
#include "api/service_cli.hpp"
#include "solver/run_scene.hpp"

namespace shpb::api {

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
  return ops;
}

}  // namespace shpb::api
