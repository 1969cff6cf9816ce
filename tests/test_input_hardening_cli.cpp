// Inputs from outside, at the command line and over HTTP: a scene path that is a folder, a number out
// of range and a cost over the limits are input errors (exit 2, one line naming the field); a wave
// CSV path resolves from the scene file's folder; `shpb serve` accepts a file path only inside its
// --input-dir (no symlink escape) and refuses every file path without one (400, naming the field).
#include <gtest/gtest.h>

#include <sys/stat.h>
#include <unistd.h>

#include <chrono>
#include <filesystem>
#include <fstream>
#include <sstream>

#include "tests/service_test_util.hpp"
#include "api/cli.hpp"
#include "api/handlers.hpp"
#include "api/service_cli.hpp"
#include "runner/store.hpp"
#include "runner/study.hpp"

using nlohmann::json;
namespace fs = std::filesystem;
using shpb::api::Args;

namespace {

using shpb::testing::TempDir;  // a fresh folder under /tmp, removed with its contents

void write(const fs::path& p, const std::string& text) { std::ofstream(p, std::ios::binary) << text; }

struct Outcome {
  int code;
  std::string out, err;
};

Outcome shpb_cli(const Args& args) {
  std::ostringstream out, err;
  const int code = shpb::api::run_cli(args, out, err, shpb::api::solver_scene_ops());
  return {code, out.str(), err.str()};
}

const std::string kPulse = "0,0\n40,120\n80,0\n";

}  // namespace

TEST(CliInputs, SceneFolderIsAnInputError) {
  TempDir dir;
  const Outcome r = shpb_cli({"run", dir.path.string(), "--out", (dir.path / "out").string()});
  EXPECT_EQ(r.code, 2);
  EXPECT_NE(r.err.find("shpb run: '" + dir.path.string() + "' is a folder, expected a scene JSON file"),
            std::string::npos)
      << r.err;
}

TEST(CliInputs, AStartFolderThatIsAFileIsAnInputError) {
  TempDir dir;
  write(dir.path / "s.json", R"({"type": "shpb_brazilian"})");
  write(dir.path / "starts", "a file");
  const Outcome r = shpb_cli({"run", (dir.path / "s.json").string(), "--out", (dir.path / "out").string(),
                              "--start-folder", (dir.path / "starts").string()});
  EXPECT_EQ(r.code, 2);
  EXPECT_NE(r.err.find("--start-folder: '" + (dir.path / "starts").string() + "' is a file, expected a folder"),
            std::string::npos)
      << r.err;
  EXPECT_FALSE(fs::exists(dir.path / "out"));
}

// shpb convergence reads its scene file by the same rules as run: a folder or a FIFO is refused at
// once (a FIFO would block the open forever), with exit 2.
TEST(CliInputs, ConvergenceSceneFolderOrFifoIsAnInputError) {
  TempDir dir;
  Outcome r = shpb_cli({"convergence", dir.path.string()});
  EXPECT_EQ(r.code, 2);
  EXPECT_NE(r.err.find("shpb convergence: '" + dir.path.string() + "' is a folder"), std::string::npos) << r.err;
  const auto fifo = dir.path / "scene.json";
  ASSERT_EQ(::mkfifo(fifo.c_str(), 0600), 0);
  r = shpb_cli({"convergence", fifo.string()});
  EXPECT_EQ(r.code, 2);
  EXPECT_NE(r.err.find("not a regular file"), std::string::npos) << r.err;
}

TEST(CliInputs, OutOfRangeNumberAndDuplicateKeyAreInputErrors) {
  TempDir dir;
  write(dir.path / "big.json", R"({"type": "static_ucs", "solver": {"dt_s": 1e309}})");
  Outcome r = shpb_cli({"run", (dir.path / "big.json").string(), "--out", (dir.path / "out").string()});
  EXPECT_EQ(r.code, 2);
  EXPECT_NE(r.err.find("/solver/dt_s: number out of range"), std::string::npos) << r.err;
  write(dir.path / "dup.json", R"({"type": "static_ucs", "specimen": {"seed": 1, "seed": 2}})");
  r = shpb_cli({"run", (dir.path / "dup.json").string(), "--out", (dir.path / "out").string()});
  EXPECT_EQ(r.code, 2);
  EXPECT_NE(r.err.find("/specimen/seed: duplicate key"), std::string::npos) << r.err;
}

TEST(CliInputs, CostOverTheLimitIsRefusedFastAndRaisedByTheFlag) {
  TempDir dir;
  write(dir.path / "dt.json", R"({"type": "shpb_brazilian", "solver": {"dt_s": 1e-300}})");
  const auto t0 = std::chrono::steady_clock::now();
  const Outcome r = shpb_cli({"run", (dir.path / "dt.json").string(), "--out", (dir.path / "out").string()});
  EXPECT_LT(std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count(), 1.0);
  EXPECT_EQ(r.code, 2);
  EXPECT_NE(r.err.find("/solver/dt_s: the run would need about"), std::string::npos) << r.err;
  EXPECT_NE(r.err.find("steps"), std::string::npos) << r.err;
  EXPECT_NE(r.err.find("the limit is 2e+07"), std::string::npos) << r.err;
  EXPECT_FALSE(fs::exists(dir.path / "out"));
  // A bad --limits is a usage error naming the flag.
  const Outcome bad = shpb_cli({"run", (dir.path / "dt.json").string(), "--out", "o", "--limits", "stepz=5"});
  EXPECT_EQ(bad.code, 2);
  EXPECT_NE(bad.err.find("--limits"), std::string::npos) << bad.err;
  EXPECT_NE(bad.err.find("particles, bar_elements, steps, memory_bytes"), std::string::npos) << bad.err;
}

TEST(CliInputs, WavePathResolvesFromTheSceneFolder) {
  TempDir dir;
  fs::create_directories(dir.path / "scenes");
  write(dir.path / "scenes" / "pulse.csv", kPulse);
  write(dir.path / "scenes" / "s.json",
        R"({"type": "shpb_brazilian", "specimen": {"resolution_scale": 6},
            "wave": {"shape": "csv", "file": "pulse.csv"}})");
  const fs::path cwd = fs::current_path();
  fs::current_path(dir.path);  // the file is not in the current folder
  const Outcome r = shpb_cli({"pack", (dir.path / "scenes" / "s.json").string()});
  fs::current_path(cwd);
  EXPECT_EQ(r.code, 0) << r.err;
  EXPECT_GT(json::parse(r.out)["particles"].get<int>(), 100);
}

// --- shpb serve: file paths only inside --input-dir ---

namespace {

shpb::api::HttpResponse submit(const fs::path& data, const shpb::api::ServeFlags& flags, const json& study) {
  shpb::runner::Store store(data, shpb::api::solver_scene_ops().results);
  shpb::api::ServiceContext ctx{store, shpb::api::served_scene_ops(flags, shpb::api::solver_scene_ops()), "", 1 << 20};
  return shpb::api::handle_submit(ctx, study.dump());
}

json csv_study(const std::string& file) {
  return {{"base",
           {{"type", "shpb_brazilian"},
            {"specimen", {{"resolution_scale", 6}}},
            {"wave", {{"shape", "csv"}, {"file", file}}}}}};
}

}  // namespace

TEST(ServeInputs, FilePathsNeedAnInputDir) {
  TempDir dir;
  write(dir.path / "pulse.csv", kPulse);
  shpb::api::ServeFlags flags;
  const auto r = submit(dir.path / "data", flags, csv_study((dir.path / "pulse.csv").string()));
  EXPECT_EQ(r.status, 400);
  const json body = json::parse(r.body);
  EXPECT_EQ(body["errors"][0]["path"], "/base/wave/file");
  const std::string m = body["errors"][0]["message"];
  EXPECT_NE(m.find("--input-dir"), std::string::npos) << m;
  EXPECT_NE(m.find("samples"), std::string::npos) << m;
  // Inline samples need no file.
  json inline_study = csv_study("");
  inline_study["base"]["wave"] = {{"shape", "csv"}, {"samples", {{0, 0}, {40, 120}, {80, 0}}}};
  EXPECT_EQ(submit(dir.path / "data", flags, inline_study).status, 201);
}

TEST(ServeInputs, InputDirAcceptsItsFilesOnly) {
  TempDir dir;
  fs::create_directories(dir.path / "in");
  write(dir.path / "in" / "pulse.csv", kPulse);
  write(dir.path / "secret.csv", "DB_PASSWORD=x,1\n");
  fs::create_symlink(dir.path / "secret.csv", dir.path / "in" / "link.csv");
  shpb::api::ServeFlags flags;
  flags.input_dir = (dir.path / "in").string();
  EXPECT_EQ(submit(dir.path / "data", flags, csv_study("pulse.csv")).status, 201);  // relative to the folder
  EXPECT_EQ(submit(dir.path / "data", flags, csv_study((dir.path / "in" / "pulse.csv").string())).status, 201);
  for (const std::string& escape :
       {std::string("../secret.csv"), std::string("link.csv"), std::string("/etc/passwd")}) {
    const auto r = submit(dir.path / "data", flags, csv_study(escape));
    EXPECT_EQ(r.status, 400) << escape;
    const json body = json::parse(r.body);
    EXPECT_EQ(body["errors"][0]["path"], "/base/wave/file") << escape;
    const std::string m = body["errors"][0]["message"];
    EXPECT_EQ(m, "expected the name of a readable file inside the input folder (--input-dir)") << escape;
    EXPECT_EQ(m.find("DB_PASSWORD"), std::string::npos) << m;
  }
}

// A lab record named by a posted study is held to the rule of a wave file: inside --input-dir or
// refused before anything is read, with one answer whether the file is missing, elsewhere or reached
// by a link out (so the server says nothing about which files exist), and none of its bytes.
TEST(ServeInputs, ARecordPathIsConfinedLikeAWaveFile) {
  TempDir dir;
  fs::create_directories(dir.path / "in");
  write(dir.path / "secret.json", "{\"DB_PASSWORD\": 1}\n");
  fs::create_symlink(dir.path / "secret.json", dir.path / "in" / "link.json");
  const auto record_study = [](const std::string& file) {
    return json{
        {"base", {{"type", "shpb_brazilian"}, {"specimen", {{"resolution_scale", 6}}}, {"wave", {{"record", file}}}}}};
  };
  shpb::api::ServeFlags flags;
  flags.input_dir = (dir.path / "in").string();
  for (const std::string& file :
       {std::string("/etc/passwd"), std::string("/etc/no-such-file"), std::string("../secret.json"),
        std::string("link.json"), std::string("missing.json")}) {
    const auto r = submit(dir.path / "data", flags, record_study(file));
    EXPECT_EQ(r.status, 400) << file;
    const json body = json::parse(r.body);
    ASSERT_EQ(body["errors"].size(), 1u) << r.body;
    EXPECT_EQ(body["errors"][0]["path"], "/base/wave/record") << file;
    EXPECT_EQ(body["errors"][0]["message"],
              "expected the name of a readable file inside the input folder (--input-dir)")
        << file;
    EXPECT_EQ(r.body.find("root:"), std::string::npos) << r.body;
    EXPECT_EQ(r.body.find("DB_PASSWORD"), std::string::npos) << r.body;
  }
  shpb::api::ServeFlags no_dir;  // no --input-dir: no file at all
  const auto r = submit(dir.path / "data", no_dir, record_study("/etc/passwd"));
  EXPECT_EQ(r.status, 400);
  EXPECT_EQ(json::parse(r.body)["errors"][0]["path"], "/base/wave/record");
  EXPECT_NE(r.body.find("file paths are not accepted here"), std::string::npos) << r.body;
  shpb::runner::Store store(dir.path / "data", shpb::api::solver_scene_ops().results);
  EXPECT_EQ(store.catalog().list().size(), 0u) << "nothing stored";
}

TEST(ServeInputs, OutOfRangeNumberAndDuplicateKeyAre400NamingTheKey) {
  TempDir dir;
  shpb::runner::Store store(dir.path / "data", shpb::api::solver_scene_ops().results);
  shpb::api::ServiceContext ctx{store, shpb::api::served_scene_ops({}, shpb::api::solver_scene_ops()), "", 1 << 20};
  for (const auto& [body, path] : std::vector<std::pair<std::string, std::string>>{
           {R"({"base": {"type": "static_ucs", "solver": {"dt_s": 1e309}}})", "/base/solver/dt_s"},
           {R"({"base": {"type": "static_ucs"}, "base": {"type": "static_brazilian"}})", "/base"}}) {
    const auto r = shpb::api::handle_submit(ctx, body);
    EXPECT_EQ(r.status, 400) << body;
    EXPECT_EQ(json::parse(r.body)["errors"][0]["path"], path) << r.body;
  }
  EXPECT_EQ(store.catalog().list().size(), 0u) << "nothing stored";
}

// The run identity of a planned scene is pinned: an SHPB Brazilian run at scale 3, beta' 12.7e4, and
// its static reference hash as they did before the scene was planned with one parse (the hashes the
// store holds must keep naming the same runs). A change of a default, of the resolved form or of the
// solver version moves them, and must then say so here.
TEST(RunIdentity, APlannedScenesHashesArePinned) {
  const nlohmann::json study = {{"name", "h"},
                                {"base",
                                 {{"type", "shpb_brazilian"},
                                  {"specimen", {{"resolution_scale", 3}}},
                                  {"contact", {{"beta_n", 127000}, {"beta_s", 127000}}}}}};
  const shpb::runner::StudyParse p = shpb::runner::plan_study(study, shpb::api::solver_scene_ops());
  ASSERT_TRUE(p.plan) << (p.errors.empty() ? "" : p.errors[0].path + ": " + p.errors[0].message);
  ASSERT_EQ(p.plan->runs.size(), 1u);
  ASSERT_EQ(p.plan->statics.size(), 1u);
  EXPECT_EQ(p.plan->runs[0].hash, "dccc7d85ac45a28a");
  EXPECT_EQ(p.plan->statics[0].hash, "0158bcdf9516d172");
}
