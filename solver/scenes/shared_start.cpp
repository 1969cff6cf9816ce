// The shared start of an SHPB wave's runs (shared_start.hpp).
#include "solver/scenes/shared_start.hpp"

#include <algorithm>
#include <chrono>
#include <fstream>
#include <iterator>
#include <string_view>
#include <system_error>
#include <unistd.h>
#include <vector>

#include "solver/fnv1a.hpp"

namespace shpb::solver {

namespace fs = std::filesystem;

namespace {

constexpr char kMagic[] = "shpb shared start 1\n";
constexpr std::size_t kMagicBytes = sizeof kMagic - 1;

}  // namespace

fs::path SharedStart::file(const fs::path& folder, const std::string& key) {
  return folder / (hex64(fnv1a(key)) + ".start");
}

bool SharedStart::restore(const fs::path& folder, const std::string& key, World& world, SplitBars& bars) {
  const fs::path path = file(folder, key);
  std::ifstream in(path, std::ios::binary);
  if (!in) return false;  // none for this key yet
  const std::string bytes((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  if (bytes.compare(0, kMagicBytes, kMagic) != 0) return false;  // not a shared start file
  StateReader header(bytes.data() + kMagicBytes, bytes.size() - kMagicBytes);
  std::string stored_key;
  std::uint64_t size = 0, hash = 0;
  try {
    header.get(stored_key);
    header.get(size);
    header.get(hash);
  } catch (const StateStreamError&) {
    return false;  // it ends inside its header
  }
  // Another scene's or build's start, or a state cut short, lengthened or damaged.
  if (stored_key != key || size != header.remaining()) return false;
  const char* const payload = bytes.data() + (bytes.size() - size);
  if (fnv1a(std::string_view(payload, size)) != hash) return false;
  StateReader state(payload, size);
  try {
    world.load_state(state);
    bars.load_state(state);
    if (!state.done()) throw StateStreamError("bytes are left after the state");
  } catch (const StateStreamError& e) {
    std::error_code ec;
    fs::remove(path, ec);
    throw StateStreamError(path.string() + " does not fit this run (" + e.what() + "); it was removed");
  }
  std::error_code ec;
  fs::last_write_time(path, fs::file_time_type::clock::now(), ec);  // recently used: pruned last
  return true;
}

void SharedStart::before_step(const World& world, const SplitBars& bars) {
  if (done_ || !world.particles_awake) return;
  if (world.past_static > 0) {
    done_ = true;  // a bond reached a static strength before the copies began: nothing to share
    return;
  }
  if (awake_steps_++ % kEvery != 0) return;
  copy_.clear();
  world.save_state(copy_);
  bars.save_state(copy_);
  have_copy_ = true;
}

void SharedStart::after_step(const World& world) {
  if (done_ || world.past_static == 0) return;
  done_ = true;
  if (have_copy_) write();
  copy_ = StateWriter{};
}

void SharedStart::write() const {
  std::error_code ec;
  fs::create_directories(folder_, ec);
  const fs::path path = file(folder_, key_);
  // Written beside the file and renamed over it: a reader sees a whole file or none.
  const fs::path tmp = path.string() + ".tmp" + std::to_string(::getpid());
  {
    StateWriter header;
    header.put(key_);
    header.put(static_cast<std::uint64_t>(copy_.bytes().size()));
    header.put(fnv1a(copy_.bytes()));
    std::ofstream out(tmp, std::ios::binary | std::ios::trunc);
    out.write(kMagic, static_cast<std::streamsize>(kMagicBytes));
    out.write(header.bytes().data(), static_cast<std::streamsize>(header.bytes().size()));
    out.write(copy_.bytes().data(), static_cast<std::streamsize>(copy_.bytes().size()));
    out.close();
    if (!out) {  // a full disk costs the later runs their shortcut, not this run its result
      fs::remove(tmp, ec);
      return;
    }
  }
  fs::rename(tmp, path, ec);
  if (ec) {
    fs::remove(tmp, ec);
    return;
  }
  prune();
}

void SharedStart::prune() const {
  struct Entry {
    fs::path path;
    fs::file_time_type used;
    std::uintmax_t bytes;
  };
  std::vector<Entry> files;
  std::error_code ec;
  for (const auto& e : fs::directory_iterator(folder_, ec)) {
    std::error_code e1, e2;
    const auto used = fs::last_write_time(e.path(), e1);
    // A copy left by a writer that died before its rename.
    if (e.path().filename().string().find(".start.tmp") != std::string::npos) {
      if (!e1 && used < fs::file_time_type::clock::now() - std::chrono::hours(1)) fs::remove(e.path(), e2);
      continue;
    }
    if (e.path().extension() != ".start") continue;
    const auto bytes = fs::file_size(e.path(), e2);
    if (!e1 && !e2) files.push_back({e.path(), used, bytes});
  }
  std::sort(files.begin(), files.end(), [](const Entry& a, const Entry& b) { return a.used > b.used; });
  const fs::path mine = file(folder_, key_);
  std::uintmax_t kept = 0;
  for (const auto& f : files) {
    kept += f.bytes;
    if (kept > kFolderBytes && f.path != mine) fs::remove(f.path, ec);
  }
}

}  // namespace shpb::solver
