// The shared start of an SHPB wave's runs (solver/scenes/shared_start.hpp): a run that begins from
// the state an earlier run of the same scene with other rate coefficients stored is that run from
// the beginning, to the bit, in every result field and every run.h5 dataset; so is a run without a
// rate term begun from the start of the runs with one. A start whose law state stood still (a zero
// rate term) is not taken by a run with a rate term, nor a start of another wave, nor a damaged or
// foreign file.
#include <gtest/gtest.h>

#include <algorithm>
#include <filesystem>
#include <fstream>
#include <set>
#include <string>

#include "solver/io/h5_file.hpp"
#include "solver/io/run_layout.hpp"
#include "solver/run_scene.hpp"
#include "solver/scenes/shared_start.hpp"

using namespace shpb::solver;
using nlohmann::json;
namespace fs = std::filesystem;

namespace {

// A coarse Brazilian disk (resolution scale 3: about 2,000 particles) or cylinder under wave 1.
json scene(const std::string& type, double beta_n, double beta_s) {
  return {{"type", type},
          {"specimen", {{"resolution_scale", 3.0}, {"seed", 2}}},
          {"wave", {{"preset", "wave1"}}},
          {"contact", {{"beta_n", beta_n}, {"beta_s", beta_s}}}};
}

struct Dirs {
  fs::path root;
  explicit Dirs(const std::string& tag = "")
      : root(fs::temp_directory_path() /
             ("shpb_shared_start_" + std::to_string(::testing::UnitTest::GetInstance()->random_seed()) + "_" +
              ::testing::UnitTest::GetInstance()->current_test_info()->name() + tag)) {
    fs::remove_all(root);
    fs::create_directories(root);
  }
  ~Dirs() { fs::remove_all(root); }
  fs::path packings() const { return root / "packings"; }
  fs::path starts() const { return root / "starts"; }
};

json run(const json& s, const Dirs& d, const std::string& out, bool share, int threads = 1) {
  RunOptions o;
  o.out_dir = d.root / out;
  o.packing_cache = d.packings();
  if (share) o.start_folder = d.starts();
  o.static_strength_MPa = 10.0;
  o.threads = threads_available() ? threads : 1;
  return run_scene(s, o);
}

std::size_t start_files(const Dirs& d) {
  std::size_t n = 0;
  if (fs::exists(d.starts()))
    for (const auto& e : fs::directory_iterator(d.starts())) n += e.path().extension() == ".start";
  return n;
}

// Every result field but the timings, the packing's cache flag, the thread count and the shared
// start's own fields: equal.
void expect_same_result(const json& a, const json& b) {
  static const std::set<std::string> skip = {"wall_s",  "profile_s",       "packing",
                                             "threads", "shared_start_us", "shared_start_steps"};
  std::set<std::string> keys;
  for (const auto& [k, v] : a.items()) keys.insert(k);
  for (const auto& [k, v] : b.items()) keys.insert(k);
  for (const auto& k : keys) {
    if (skip.count(k)) continue;
    ASSERT_TRUE(a.contains(k) && b.contains(k)) << k;
    EXPECT_EQ(a[k], b[k]) << k;
  }
}

void expect_same_datasets(const fs::path& a, const fs::path& b) {
  namespace L = run_layout;
  const h5::File fa = h5::File::open_read(a.string()), fb = h5::File::open_read(b.string());
  for (const char* name : {L::kGaugesTime, L::kGaugesIncidentStrain, L::kGaugesTransmissionStrain, L::kGaugesFaceAForce,
                           L::kGaugesFaceBForce, L::kWavesIncidentStrain, L::kWavesReflectedStrain,
                           L::kWavesTransmittedStrain, L::kFaceAForce, L::kFaceBForce, L::kFaceATime})
    EXPECT_EQ(fa.read(name), fb.read(name)) << name;
  for (const char* name : {"/specimen/stress", "/cracks/time", "/cracks/position"})
    EXPECT_EQ(fa.read(name), fb.read(name)) << name;
}

}  // namespace

TEST(SharedStart, ARunFromTheSharedStartIsThatRunFromTheBeginning) {
  for (const char* type : {"shpb_brazilian", "shpb_compression"}) {
    SCOPED_TRACE(type);
    const Dirs d;
    const json producer = run(scene(type, 127000, 127000), d, "producer", true);
    EXPECT_FALSE(producer.contains("shared_start_us"));
    ASSERT_EQ(start_files(d), 1u);
    const json alone = run(scene(type, 318000, 1590000), d, "alone", false);
    const json shared = run(scene(type, 318000, 1590000), d, "shared", true, 2);
    ASSERT_TRUE(shared.contains("shared_start_steps"));
    // Before the producer's first break (which comes at or after its first bond at a static
    // strength), and within the run.
    const double start_s = shared["shared_start_us"].get<double>() * 1e-6;
    const auto steps = shared["shared_start_steps"].get<std::int64_t>();
    const std::vector<double> cracks =
        h5::File::open_read((d.root / "producer" / "run.h5").string()).read("/cracks/time");
    ASSERT_FALSE(cracks.empty());
    EXPECT_LE(start_s, *std::min_element(cracks.begin(), cracks.end()));
    EXPECT_GT(steps, 0);
    EXPECT_LT(steps, alone["steps"].get<std::int64_t>());
    expect_same_result(alone, shared);
    expect_same_datasets(d.root / "alone" / "run.h5", d.root / "shared" / "run.h5");
    EXPECT_GT(alone["bonds_broken_tension"].get<std::int64_t>(), 0);  // a breaking run, not an elastic one
    EXPECT_EQ(start_files(d), 1u);                                    // the consumer stored none of its own
  }
}

TEST(SharedStart, ARunWithARateTermTakesNoZeroRateStartNorAnotherWaves) {
  const Dirs d;
  run(scene("shpb_brazilian", 0, 0), d, "zero", true);
  ASSERT_EQ(start_files(d), 1u);
  const json a = run(scene("shpb_brazilian", 254000, 254000), d, "rate", true);
  EXPECT_FALSE(a.contains("shared_start_us"));  // the zero-rate run's start has the filter state at rest
  EXPECT_EQ(start_files(d), 2u);
  json other = scene("shpb_brazilian", 254000, 254000);
  other["wave"]["preset"] = "wave2";
  EXPECT_FALSE(run(other, d, "wave2", true).contains("shared_start_us"));
  EXPECT_EQ(start_files(d), 3u);
  EXPECT_TRUE(run(scene("shpb_brazilian", 127000, 254000), d, "again", true).contains("shared_start_us"));
  EXPECT_TRUE(run(scene("shpb_brazilian", 0, 0), d, "zero again", true).contains("shared_start_us"));
  EXPECT_EQ(start_files(d), 3u);
}

// A zero-rate run of the filtered law, whose filter state stands still, begins from the start a run
// with a rate term stored (its filter state moved) and is that run from the beginning. (It puts its
// filter state back to the initial one, which no result shows: at beta' = 0 the strength tests
// multiply the filtered speeds by zero.) Under the instantaneous law, which has no law state, runs
// with and without a rate term share one start either way round.
TEST(SharedStart, AZeroRateRunBeginsFromTheStartOfTheRunsWithARateTerm) {
  const Dirs d;
  run(scene("shpb_brazilian", 127000, 127000), d, "producer", true);
  ASSERT_EQ(start_files(d), 1u);
  const json alone = run(scene("shpb_brazilian", 0, 0), d, "alone", false);
  const json shared = run(scene("shpb_brazilian", 0, 0), d, "shared", true);
  ASSERT_TRUE(shared.contains("shared_start_steps"));
  expect_same_result(alone, shared);
  expect_same_datasets(d.root / "alone" / "run.h5", d.root / "shared" / "run.h5");
  EXPECT_GT(alone["bonds_broken_tension"].get<std::int64_t>(), 0);
  EXPECT_EQ(start_files(d), 1u);  // it stored none of its own

  const auto instantaneous = [](double beta) {
    json s = scene("shpb_brazilian", beta, beta);
    s["contact"]["rate_velocity"] = "instantaneous";
    return s;
  };
  for (const bool zero_first : {true, false}) {
    SCOPED_TRACE(zero_first ? "instantaneous, beta' = 0 first" : "instantaneous, beta' > 0 first");
    const Dirs e(zero_first ? "_instantaneous_zero" : "_instantaneous_rate");
    const double first = zero_first ? 0.0 : 254000.0, second = zero_first ? 254000.0 : 0.0;
    EXPECT_FALSE(run(instantaneous(first), e, "first", true).contains("shared_start_us"));
    ASSERT_EQ(start_files(e), 1u);
    const json second_alone = run(instantaneous(second), e, "second alone", false);
    const json second_shared = run(instantaneous(second), e, "second shared", true);
    ASSERT_TRUE(second_shared.contains("shared_start_steps"));
    expect_same_result(second_alone, second_shared);
    expect_same_datasets(e.root / "second alone" / "run.h5", e.root / "second shared" / "run.h5");
    EXPECT_GT(second_alone["bonds_broken_tension"].get<std::int64_t>(), 0);
    EXPECT_EQ(start_files(e), 1u);
  }
}

TEST(SharedStart, ADamagedOrForeignFileIsNotLoadedAndTheRunStartsFromTheBeginning) {
  const Dirs d;
  const json producer = run(scene("shpb_brazilian", 127000, 127000), d, "producer", true);
  ASSERT_EQ(start_files(d), 1u);
  const fs::path file = fs::directory_iterator(d.starts())->path();
  std::string bytes;
  {
    std::ifstream in(file, std::ios::binary);
    bytes.assign(std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>());
  }
  const auto put = [&](const std::string& content) {
    std::ofstream out(file, std::ios::binary | std::ios::trunc);
    out << content;
  };
  const json alone = run(scene("shpb_brazilian", 254000, 254000), d, "alone", false);
  std::string flipped = bytes;
  flipped[flipped.size() / 2] ^= 1;  // one bit of a particle's state
  const std::string damaged[] = {flipped, bytes.substr(0, bytes.size() - 8), bytes.substr(0, 10), "not a start",
                                 bytes + "x"};
  for (const std::string& content : damaged) {
    put(content);
    const json r = run(scene("shpb_brazilian", 254000, 254000), d, "damaged", true);
    EXPECT_FALSE(r.contains("shared_start_us"));
    expect_same_result(alone, r);
  }
  // Each refused run ran from the beginning and stored a whole start over the damaged file.
  put(flipped);
  const json again = run(scene("shpb_brazilian", 254000, 254000), d, "again", true);
  EXPECT_FALSE(again.contains("shared_start_us"));  // the flipped copy was refused, and rewritten
  const json last = run(scene("shpb_brazilian", 254000, 254000), d, "last", true);
  EXPECT_TRUE(last.contains("shared_start_us"));
  expect_same_result(alone, last);
  // A file of another key under this key's name (renamed by hand) is refused by its stored key.
  fs::path other = d.starts() / "other";
  run(scene("shpb_compression", 127000, 127000), d, "compression", true);
  for (const auto& e : fs::directory_iterator(d.starts()))
    if (e.path() != file) other = e.path();
  fs::copy_file(other, file, fs::copy_options::overwrite_existing);
  EXPECT_FALSE(run(scene("shpb_brazilian", 254000, 254000), d, "foreign", true).contains("shared_start_us"));
}
