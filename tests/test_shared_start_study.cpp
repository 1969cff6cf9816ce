// The shared start through the study service: a worker gives its runs the data folder's starts/
// folder, so the second run of a wave begins where the first stored its state, and its stored result
// is the one it would have had from the beginning (solver/scenes/shared_start.hpp).
#include <gtest/gtest.h>

#include <cstdlib>

#include <filesystem>
#include <fstream>
#include <map>
#include <sstream>

#include "solver/io/h5_file.hpp"
#include "solver/run_scene.hpp"
#include "tests/service_test_util.hpp"

using nlohmann::json;
namespace fs = std::filesystem;

TEST(SharedStartStudy, TheSecondRunOfAWaveBeginsAtTheFirstsStartWithTheSameResult) {
  shpb::testing::TempDir dir;
  const json base = {{"type", "shpb_brazilian"},
                     {"specimen", {{"resolution_scale", 3.0}, {"seed", 3}}},
                     {"wave", {{"preset", "wave1"}}}};
  const json study = {{"name", "shared"},
                      {"base", base},
                      {"rows",
                       {{{"contact.beta_n", 254000}, {"contact.beta_s", 254000}},
                        {{"contact.beta_n", 127000}, {"contact.beta_s", 127000}}}}};
  std::ofstream(dir.path / "study.json") << study.dump();
  const fs::path data = dir.path / "data";
  // The `shpb` executable itself: `study run` starts its workers as copies of the running program.
  const std::string command = std::string(SHPB_EXE) + " study run " + (dir.path / "study.json").string() + " --data " +
                              data.string() + " --workers 1 > " + (dir.path / "out.txt").string() + " 2>&1";
  ASSERT_EQ(std::system(command.c_str()), 0) << shpb::testing::slurp(dir.path / "out.txt");
  std::size_t starts = 0;
  for (const auto& e : fs::directory_iterator(data / "starts")) starts += e.path().extension() == ".start";
  EXPECT_EQ(starts, 1u);
  // Each dynamic run's stored result, by its beta'_n.
  std::map<double, json> results;
  for (const auto& e : fs::directory_iterator(data / "runs")) {
    const json r = json::parse(shpb::solver::h5::File::open_read(e.path().string()).attr_string("/", "result"));
    if (r["type"] == "shpb_brazilian") results[r["scene"]["contact"]["beta_n"].get<double>()] = r;
  }
  ASSERT_EQ(results.size(), 2u);
  // The queue hands out the costlier run first (particles x (1 + beta'_n / 3.18e5)): it stored the
  // start, the other took it.
  EXPECT_FALSE(results[254000].contains("shared_start_us"));
  ASSERT_TRUE(results[127000].contains("shared_start_us"));
  shpb::solver::RunOptions alone;
  alone.static_strength_MPa = results[127000]["static_strength_MPa"].get<double>();
  const json fresh =
      shpb::solver::run_scene(results[127000]["scene"], alone);  // its resolved scene, from the beginning
  for (const char* key : {"dynamic_strength_MPa", "DIF", "strain_rate_1_per_s", "strain_rate_2_per_s",
                          "strain_rate_3_per_s", "loading_rate_GPa_per_s", "equilibrium_error", "steps",
                          "bonds_broken_tension", "bonds_broken_shear", "energy_error"})
    EXPECT_EQ(results[127000][key], fresh[key]) << key;
}
