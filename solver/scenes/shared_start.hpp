// The shared start of an SHPB wave's runs. Runs that differ only in their rate coefficients (beta'_n,
// beta'_s) follow the same trajectory, to the bit, until the first step at which an intact bond
// reaches a static strength: before it no bond's rate term is asked (the fast path takes every
// intact bond as a spring, and a rate strength is never below the static one). The first such run
// keeps a copy of its state every kEvery particle steps in memory, and when the fast path first
// finds a bond at a static strength (World::past_static) it writes the last copy taken before that
// step to `folder`/<key hash>.start. A later run with the same key loads it and steps on from there.
//
// The key (RunContext::start_key, made by run_scene.cpp) is the scene without its rate coefficients,
// whether its law state moves (the filtered law's does not at beta' = 0: a run with a rate term
// cannot begin from such a start, whose filter state is at rest, but a run without one can begin
// from a start of the runs with one, resetting the law state: RunContext::start_key_moving), and
// the identity of the solver build; the file repeats it, and
// carries the byte count and FNV-1a hash of its state, so that a file of another scene, another
// build or a torn write is not loaded (the run then starts from the beginning). The folder keeps
// its most recently used files up to kFolderBytes.
#pragma once

#include <cstddef>
#include <cstdint>
#include <filesystem>
#include <string>

#include "solver/bars/shpb_coupling.hpp"
#include "solver/dem/state_stream.hpp"
#include "solver/dem/world.hpp"

namespace shpb::solver {

struct SharedStart {
  // Particle steps between the in-memory copies: a copy costs about one step of the paper specimen
  // (the state is about 800 bytes a particle), and a later run repeats at most this many steps.
  static constexpr std::int64_t kEvery = 32;
  static constexpr std::uintmax_t kFolderBytes = 2ull << 30;  // 2 GiB of the most recently used files

  static std::filesystem::path file(const std::filesystem::path& folder, const std::string& key);

  // Loads the file of `key` into `world` and `bars` (made from the same scene, started). False, with
  // the world and bars untouched, when there is none, or it is not whole, or not this key's state of
  // this build. Throws StateStreamError if a file that passed those checks does not fit the world
  // (it is then removed).
  static bool restore(const std::filesystem::path& folder, const std::string& key, World& world, SplitBars& bars);

  // The recording side: call before_step before each step and after_step after it.
  SharedStart(std::filesystem::path folder, std::string key) : folder_(std::move(folder)), key_(std::move(key)) {}
  void before_step(const World& world, const SplitBars& bars);
  void after_step(const World& world);

 private:
  void write() const;
  void prune() const;

  std::filesystem::path folder_;
  std::string key_;
  StateWriter copy_;
  bool have_copy_ = false;
  bool done_ = false;
  std::int64_t awake_steps_ = 0;
};

}  // namespace shpb::solver
