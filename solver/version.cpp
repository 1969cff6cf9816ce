// The solver version string (part of every run hash and output file) and the error types of run_scene.hpp.
#include "solver/version.hpp"

#include "solver/errors.hpp"

namespace shpb::solver {

const char* const kSolverVersion = SHPB_SOLVER_VERSION;

namespace {
std::string join_errors(const std::vector<InputError>& errors) {
  std::string text;
  for (const auto& e : errors) {
    if (!text.empty()) text += "; ";
    text += (e.path.empty() ? std::string("/") : e.path) + ": " + e.message;
  }
  return text;
}
}  // namespace

SceneError::SceneError(std::vector<InputError> errors)
    : std::runtime_error(join_errors(errors)), errors_(std::move(errors)) {}

}  // namespace shpb::solver
