// The solver version string (part of every run hash and output file) and the error types of run_scene.hpp.
#include "solver/version.hpp"

#include <fstream>
#include <vector>

#include "solver/errors.hpp"
#include "solver/fnv1a.hpp"

namespace shpb::solver {

const char* const kSolverVersion = SHPB_SOLVER_VERSION;

const std::string& build_identity() {
  static const std::string id = [] {
    std::ifstream in("/proc/self/exe", std::ios::binary);
    if (!in) return std::string();
    Fnv1a h;
    std::vector<char> buf(1 << 20);
    while (in) {
      in.read(buf.data(), static_cast<std::streamsize>(buf.size()));
      h.add(buf.data(), static_cast<std::size_t>(in.gcount()));
    }
    return in.bad() ? std::string() : hex64(h.value());
  }();
  return id;
}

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
