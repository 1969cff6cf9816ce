// The store and the worker processes under trouble, with real `shpb_fake` processes: read-only, full,
// empty and garbage data folders end commands with the reason; `serve` restarts dying workers with
// growing pauses and says so in /api/health; workers die with their coordinator; identical submissions,
// `study list` filters, retry of parked runs and the export routes.
// The read-only and full folders are small tmpfs mounts (root cannot be kept out by chmod); where mount
// is not permitted those tests are skipped with a message.
#include <gtest/gtest.h>
#include <sys/mount.h>

#include <httplib.h>

#include <algorithm>
#include <mutex>
#include <set>

#include "api/handlers.hpp"
#include "runner/pool.hpp"
#include "runner/store.hpp"
#include "runner/table_writer.hpp"
#include "runner/worker.hpp"
#include "tests/fake_scene_ops.hpp"
#include "tests/service_test_util.hpp"

using nlohmann::json;
using namespace shpb::testing;
using shpb::runner::Store;

namespace {

// Each command's output on its own: the tests read the stdout and stderr of the last one.
struct Env : FakeEnv {
  Env() { fresh_output = true; }
};

// A tmpfs of `size` at `dir` (created), unmounted by the destructor; ok is false where mount is refused.
struct Tmpfs {
  fs::path dir;
  bool ok = false;
  Tmpfs(fs::path d, const std::string& size) : dir(std::move(d)) {
    fs::create_directories(dir);
    ok = mount("tmpfs", dir.c_str(), "tmpfs", 0, ("size=" + size).c_str()) == 0;
  }
  bool remount_read_only() const { return mount("tmpfs", dir.c_str(), "tmpfs", MS_REMOUNT | MS_RDONLY, nullptr) == 0; }
  ~Tmpfs() {
    if (ok) umount2(dir.c_str(), MNT_DETACH);
  }
};

#define SKIP_UNLESS_MOUNTED(t) \
  if (!(t).ok) GTEST_SKIP() << "mount -t tmpfs is not permitted here (needs root or CAP_SYS_ADMIN)"

bool contains(const std::string& text, const std::string& part) { return text.find(part) != std::string::npos; }

json slow_study(int rows, double sleep_s, int max_attempts = 3) {
  std::vector<json> fakes(static_cast<size_t>(rows), json{{"sleep_s", sleep_s}});
  return fake_study(fakes, max_attempts);
}

size_t files_in(const fs::path& dir) {
  std::error_code ec;
  size_t n = 0;
  for (auto it = fs::directory_iterator(dir, ec); !ec && it != fs::directory_iterator(); it.increment(ec)) ++n;
  return n;
}

// The state and ppid fields of /proc/PID/stat ("" and 0 when the process is gone).
std::pair<std::string, pid_t> stat_of(pid_t pid) {
  std::ifstream in("/proc/" + std::to_string(pid) + "/stat");
  std::string line;
  if (!std::getline(in, line)) return {"", 0};
  const auto close = line.rfind(')');
  std::istringstream rest(line.substr(close + 2));
  std::string state;
  pid_t ppid = 0;
  rest >> state >> ppid;
  return {state, ppid};
}
pid_t parent_of(pid_t pid) { return stat_of(pid).second; }
// Running or sleeping; a zombie waiting for a reaper that never comes (pid 1 of a container) is gone.
bool alive(pid_t pid) {
  const std::string state = stat_of(pid).first;
  return !state.empty() && state != "Z" && state != "X";
}
// Whether every process of `pids` has gone (waited for by the tests: workers die with their parent).
template <class Pids>
bool none_alive(const Pids& pids) {
  return std::none_of(pids.begin(), pids.end(), [](pid_t p) { return alive(p); });
}

// Live processes whose parent is `pid` (the coordinator's workers).
std::set<pid_t> children_of(pid_t pid) {
  std::set<pid_t> out;
  for (const auto& e : fs::directory_iterator("/proc")) {
    const std::string name = e.path().filename().string();
    if (name.find_first_not_of("0123456789") != std::string::npos) continue;
    const pid_t p = std::stoi(name);
    if (parent_of(p) == pid) out.insert(p);
  }
  return out;
}

}  // namespace

// --- item: a data folder that cannot be used ends every command with the reason ---

TEST(StoreTrouble, ReadOnlyDataFolderEndsRunWorkerAndListWithTheReason) {
  Env e;
  Tmpfs fs_(e.data(), "1m");
  SKIP_UNLESS_MOUNTED(fs_);
  ASSERT_EQ(e.run({"study", "submit", e.study(slow_study(2, 0.1)).string()}), 0) << e.stderr_text();
  ASSERT_TRUE(fs_.remount_read_only());
  const auto t0 = std::chrono::steady_clock::now();
  EXPECT_EQ(e.run({"study", "run", e.study(slow_study(2, 0.1)).string()}, 30), 1);
  const double took = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  EXPECT_LT(took, 30.0);
  const std::string err = e.stderr_text();
  EXPECT_TRUE(contains(err, (e.data() / "shpb.sqlite").string())) << err;
  EXPECT_TRUE(contains(err, "read-only") || contains(err, "cannot open")) << err;
  EXPECT_FALSE(contains(err, "will retry")) << err;
  EXPECT_EQ(e.run({"worker", "--poll", "0.05"}, 30), 1);
  EXPECT_TRUE(contains(e.stderr_text(), "read-only") || contains(e.stderr_text(), "cannot open")) << e.stderr_text();
  EXPECT_EQ(e.run({"study", "list"}, 30), 1);
}

// The way a folder usually turns read-only under a store: its database was in use (its -wal and -shm
// files exist), so SQLite still opens and reads it, and only writes fail (SQLITE_READONLY).
TEST(StoreTrouble, ReadOnlyFolderThatStillReadsStopsTheWorkerInsteadOfRetrying) {
  Env e;
  const fs::path live = e.dir.path / "live";
  const pid_t submit = spawn_fake({"study", "submit", e.study(slow_study(2, 0.1)).string(), "--data", live.string()},
                                  e.out(), e.err(), e.env());
  ASSERT_EQ(wait_exit(submit, 30), 0) << e.stderr_text();
  Store open(live, fake_result_schema());  // keeps -wal and -shm beside the file while it is copied
  open.reports().count_runs();
  fs::copy(live, e.data(), fs::copy_options::recursive);
  ASSERT_TRUE(fs::exists(e.data() / "shpb.sqlite-wal"));
  if (mount(e.data().c_str(), e.data().c_str(), nullptr, MS_BIND, nullptr) != 0)
    GTEST_SKIP() << "mount --bind is not permitted here (needs root or CAP_SYS_ADMIN)";
  struct Unmount {
    fs::path p;
    ~Unmount() { umount2(p.c_str(), MNT_DETACH); }
  } unmount{e.data()};
  ASSERT_EQ(mount(nullptr, e.data().c_str(), nullptr, MS_REMOUNT | MS_BIND | MS_RDONLY, nullptr), 0);
  ASSERT_EQ(e.run({"study", "list"}, 30), 0);  // reading still works
  EXPECT_EQ(e.run({"worker", "--poll", "0.05"}, 30), 3);
  std::string err = e.stderr_text();
  EXPECT_TRUE(contains(err, "shpb worker: stopping: sqlite: attempt to write a readonly database")) << err;
  EXPECT_TRUE(contains(err, "is read-only")) << err;
  EXPECT_FALSE(contains(err, "will retry")) << err;
  EXPECT_EQ(e.run({"study", "run", e.study(slow_study(3, 0.1)).string()}, 30), 1);
  err = e.stderr_text();
  EXPECT_TRUE(contains(err, "is read-only")) << err;
}

TEST(StoreTrouble, FullDiskBeforeTheRunEndsWorkerAndRunWithTheReason) {
  Env e;
  Tmpfs fs_(e.data(), "256k");
  SKIP_UNLESS_MOUNTED(fs_);
  ASSERT_EQ(e.run({"study", "submit", e.study(slow_study(2, 0.1)).string()}), 0) << e.stderr_text();
  {
    std::ofstream filler(e.data() / "filler", std::ios::binary);
    const std::string block(4096, 'x');
    while (filler.write(block.data(), static_cast<std::streamsize>(block.size()))) {}
  }
  EXPECT_EQ(e.run({"worker", "--poll", "0.05"}, 30), 1);
  EXPECT_TRUE(contains(e.stderr_text(), "full") || contains(e.stderr_text(), "disk")) << e.stderr_text();
  EXPECT_EQ(e.run({"study", "run", e.study(slow_study(2, 0.1)).string()}, 30), 1);
  EXPECT_TRUE(contains(e.stderr_text(), "full") || contains(e.stderr_text(), "disk")) << e.stderr_text();
}

TEST(StoreTrouble, DiskFillingDuringAStudyRunStopsTheWorkersAndTheRun) {
  Env e;
  Tmpfs fs_(e.data(), "512k");
  SKIP_UNLESS_MOUNTED(fs_);
  const pid_t run = e.start({"study", "run", e.study(slow_study(8, 0.3)).string(), "--workers", "1"});
  ASSERT_TRUE(wait_until([&] { return files_in(e.data() / "runs") >= 1; }, 30)) << e.stderr_text();
  {
    std::ofstream filler(e.data() / "filler", std::ios::binary);
    const std::string block(4096, 'x');
    while (filler.write(block.data(), static_cast<std::streamsize>(block.size()))) {}
  }
  const int code = wait_exit(run, 60);
  if (code < 0) kill_and_reap(run);
  EXPECT_EQ(code, 1);
  const std::string err = e.stderr_text();
  EXPECT_TRUE(contains(err, "shpb worker: stopping:")) << err;
  EXPECT_TRUE(contains(err, "full")) << err;
  EXPECT_TRUE(contains(err, "the workers stopped")) << err;
}

TEST(StoreTrouble, EmptyDatabaseFileIsRefusedAndLeftAlone) {
  Env e;
  fs::create_directories(e.data() / "runs");
  write_text(e.data() / "shpb.sqlite", "");
  write_text(e.data() / "runs" / "0123456789abcdef.h5", "h5");
  for (const std::vector<std::string>& cmd : {std::vector<std::string>{"study", "list"},
                                              {"study", "submit", e.study(slow_study(1, 0)).string()},
                                              {"worker", "--exit-when-idle"},
                                              {"serve", "--port", std::to_string(free_port()), "--workers", "0"}}) {
    EXPECT_EQ(e.run(cmd, 30), 1) << cmd[0];
    const std::string err = e.stderr_text();
    EXPECT_TRUE(contains(err, (e.data() / "shpb.sqlite").string() + " is empty (0 bytes)")) << err;
    EXPECT_TRUE(contains(err, "restore it from a backup")) << err;
    EXPECT_TRUE(contains(err, "1 run files")) << err;
    EXPECT_EQ(e.stdout_text(), "");
  }
  EXPECT_EQ(fs::file_size(e.data() / "shpb.sqlite"), 0u);
}

TEST(StoreTrouble, GarbageDatabaseFileIsRefusedAndLeftAlone) {
  Env e;
  fs::create_directories(e.data());
  std::string garbage(8192, '\0');
  for (size_t i = 0; i < garbage.size(); ++i) garbage[i] = static_cast<char>((i * 7919 + 13) % 251);
  write_text(e.data() / "shpb.sqlite", garbage);
  EXPECT_EQ(e.run({"study", "list"}, 30), 1);
  const std::string err = e.stderr_text();
  EXPECT_TRUE(contains(err, (e.data() / "shpb.sqlite").string())) << err;
  EXPECT_TRUE(contains(err, "not a database")) << err;
  EXPECT_TRUE(contains(err, "restore it from a backup")) << err;
  EXPECT_EQ(slurp(e.data() / "shpb.sqlite"), garbage);
}

TEST(StoreTrouble, MissingDatabaseBesideRunFilesIsRefused) {
  Env e;
  fs::create_directories(e.data() / "runs");
  write_text(e.data() / "runs" / "0123456789abcdef.h5", "h5");
  EXPECT_EQ(e.run({"study", "list"}, 30), 1);
  EXPECT_TRUE(contains(e.stderr_text(), "is missing but")) << e.stderr_text();
  EXPECT_FALSE(fs::exists(e.data() / "shpb.sqlite"));
}

TEST(StoreTrouble, ManyProcessesCreatingOneNewStoreAgreeOnIt) {
  Env e;
  std::vector<pid_t> pids;
  for (int i = 0; i < 6; ++i)
    pids.push_back(spawn_fake({"study", "list", "--data", e.data().string()}, e.dir.path / ("o" + std::to_string(i)),
                              e.dir.path / ("e" + std::to_string(i)), e.env()));
  for (size_t i = 0; i < pids.size(); ++i)
    EXPECT_EQ(wait_exit(pids[i], 60), 0) << slurp(e.dir.path / ("e" + std::to_string(i)));
  EXPECT_GT(fs::file_size(e.data() / "shpb.sqlite"), 0u);
  for (const auto& f : fs::directory_iterator(e.data()))
    EXPECT_FALSE(contains(f.path().filename().string(), ".new-")) << f.path();
}

// --- item: workers die with their coordinator ---

TEST(Coordinator, KilledStudyRunTakesItsWorkersWithIt) {
  Env e;
  const pid_t run = e.start({"study", "run", e.study(slow_study(4, 30)).string(), "--workers", "2"});
  std::set<pid_t> workers;
  ASSERT_TRUE(wait_until([&] { return (workers = children_of(run)).size() == 2; }, 20));
  kill_and_reap(run);
  EXPECT_TRUE(wait_until([&] { return none_alive(workers); }, 15));
}

// --- item: serve keeps its workers, with backoff, and /api/health tells ---

namespace {

struct Server {
  Env e;
  int port = free_port();
  pid_t pid = -1;
  ~Server() {
    if (pid > 0) kill_and_reap(pid);
  }
  bool start(int workers) {
    pid = e.start({"serve", "--port", std::to_string(port), "--workers", std::to_string(workers)});
    return wait_until([&] { return health().contains("status"); }, 20);
  }
  json health() const {
    httplib::Client c("127.0.0.1", port);
    c.set_connection_timeout(std::chrono::seconds(2));
    const auto r = c.Get("/api/health");
    if (!r || r->status != 200) return json::object();
    return json::parse(r->body);
  }
};

}  // namespace

TEST(Supervisor, KilledWorkersAreRestartedWithGrowingPausesAndHealthSaysSo) {
  Server s;
  ASSERT_TRUE(s.start(1));
  json h;
  ASSERT_TRUE(wait_until([&] { return (h = s.health())["workers"]["alive"] == 1; }, 20)) << h.dump();
  EXPECT_EQ(h["status"], "ok");
  EXPECT_EQ(h["workers"]["restarts"], 0);
  std::vector<double> gaps;
  for (int round = 1; round <= 3; ++round) {
    const pid_t w = h["workers"]["pids"][0];
    kill(w, SIGKILL);
    const auto killed = std::chrono::steady_clock::now();
    // While it is down: degraded, with the last exit's reason.
    ASSERT_TRUE(wait_until([&] { return (h = s.health())["workers"]["alive"] == 0; }, 10)) << h.dump();
    EXPECT_EQ(h["status"], "degraded");
    EXPECT_EQ(h["workers"]["last_exit"]["pid"], w);
    EXPECT_TRUE(contains(h["workers"]["last_exit"]["reason"], "killed by signal 9")) << h.dump();
    EXPECT_EQ(h["workers"]["exits_in_a_row"], round);
    EXPECT_DOUBLE_EQ(h["workers"]["backoff_s"].get<double>(), std::pow(2.0, round - 1));  // 1, 2, 4 s
    ASSERT_TRUE(wait_until([&] { return (h = s.health())["workers"]["alive"] == 1; }, 20)) << h.dump();
    gaps.push_back(std::chrono::duration<double>(std::chrono::steady_clock::now() - killed).count());
    EXPECT_NE(h["workers"]["pids"][0], w);
    EXPECT_EQ(h["workers"]["restarts"], round);
    EXPECT_EQ(h["status"], "ok");
  }
  // The pause before each restart: at least 1, 2 and 4 s (the health poll adds a little).
  ASSERT_EQ(gaps.size(), 3u);
  EXPECT_GE(gaps[0], 0.95);
  EXPECT_GE(gaps[1], 1.95);
  EXPECT_GE(gaps[2], 3.95);
}

TEST(Supervisor, KilledServeTakesItsWorkersWithIt) {
  Server s;
  ASSERT_TRUE(s.start(2));
  json h;
  ASSERT_TRUE(wait_until([&] { return (h = s.health())["workers"]["alive"] == 2; }, 20)) << h.dump();
  const std::vector<pid_t> workers = h["workers"]["pids"];
  kill_and_reap(s.pid);
  s.pid = -1;
  EXPECT_TRUE(wait_until([&] { return none_alive(workers); }, 15));
}

// --- item: identical submissions, study list ---

TEST(Submissions, IdenticalStudyIsAnsweredWithTheStoredOneUnlessANewOneIsAsked) {
  Env e;
  const fs::path file = e.study(slow_study(2, 0));
  ASSERT_EQ(e.run({"study", "submit", file.string()}), 0);
  EXPECT_EQ(json::parse(e.stdout_text())["id"], 1);
  // The same JSON with other spacing and key order is the same study.
  json reordered = json::parse(slurp(file));
  const std::string rows = reordered["rows"].dump(2);
  reordered.erase("rows");  // written first below (a key given twice is refused)
  write_text(e.dir.path / "same.json", "{\n  \"rows\": " + rows + ", " + reordered.dump().substr(1));
  ASSERT_EQ(e.run({"study", "submit", (e.dir.path / "same.json").string()}), 0) << e.stderr_text();
  json again = json::parse(e.stdout_text());
  EXPECT_EQ(again["id"], 1);
  EXPECT_EQ(again["duplicate_of"], 1);
  EXPECT_EQ(again["new_runs"], 0);
  ASSERT_EQ(e.run({"study", "submit", file.string(), "--new"}), 0);
  EXPECT_EQ(json::parse(e.stdout_text())["id"], 2);
  EXPECT_FALSE(json::parse(e.stdout_text()).contains("duplicate_of"));
  // A cancelled study is not answered: submitting it again stores a new one and requeues its runs.
  ASSERT_EQ(e.run({"study", "cancel", "2"}), 0);
  ASSERT_EQ(e.run({"study", "cancel", "1"}), 0);
  ASSERT_EQ(e.run({"study", "submit", file.string()}), 0);
  again = json::parse(e.stdout_text());
  EXPECT_EQ(again["id"], 3);
  EXPECT_EQ(again["requeued"], 3);
}

TEST(Submissions, TwoHundredIdenticalPostsStoreOneStudy) {
  TempDir dir;
  Store store(dir.path, fake_result_schema());
  shpb::api::ServiceContext ctx{store, fake_scene_ops(), "", 1 << 20};
  const std::string body = slow_study(2, 0).dump();
  int created = 0, answered = 0;
  for (int i = 0; i < 200; ++i) {
    const auto r = shpb::api::dispatch(ctx, {"POST", "/api/studies", {}, body, ""});
    if (r.status == 201) ++created;
    if (r.status == 200 && json::parse(r.body)["duplicate_of"] == 1) ++answered;
  }
  EXPECT_EQ(created, 1);
  EXPECT_EQ(answered, 199);
  EXPECT_EQ(store.catalog().list().size(), 1u);
  const auto fresh = shpb::api::dispatch(ctx, {"POST", "/api/studies", {{"resubmit", "1"}}, body, ""});
  EXPECT_EQ(fresh.status, 201);
  EXPECT_EQ(json::parse(fresh.body)["id"], 2);
  const auto bad = shpb::api::dispatch(ctx, {"POST", "/api/studies", {{"resubmit", "maybe"}}, body, ""});
  EXPECT_EQ(bad.status, 400);
  EXPECT_EQ(json::parse(bad.body)["errors"][0]["path"], "resubmit");
  EXPECT_EQ(store.catalog().list().size(), 2u);
}

TEST(Submissions, StudyListFiltersByNameStateAndLimit) {
  Env e;
  for (int i = 0; i < 4; ++i) {
    json s = slow_study(1, 0);
    s["name"] = i % 2 ? "beta-" + std::to_string(i) : "alpha-" + std::to_string(i);
    s["rows"][0]["contact.beta_n"] = 100 * i;
    ASSERT_EQ(e.run({"study", "submit", e.study(s).string()}), 0);
  }
  ASSERT_EQ(e.run({"study", "cancel", "3"}), 0);
  const auto ids = [&](std::vector<std::string> args) {
    args.insert(args.begin(), {"study", "list"});
    std::vector<int64_t> out;
    if (e.run(args) != 0) return std::vector<int64_t>{-1};
    for (const auto& s : json::parse(e.stdout_text())) out.push_back(s["id"]);
    return out;
  };
  EXPECT_EQ(ids({}), (std::vector<int64_t>{1, 2, 3, 4}));
  EXPECT_EQ(ids({"--name", "beta"}), (std::vector<int64_t>{2, 4}));
  EXPECT_EQ(ids({"--limit", "2"}), (std::vector<int64_t>{3, 4}));
  EXPECT_EQ(ids({"--state", "cancelled"}), (std::vector<int64_t>{3}));
  EXPECT_EQ(ids({"--state", "active", "--limit", "2"}), (std::vector<int64_t>{2, 4}));
  EXPECT_EQ(e.run({"study", "list", "--state", "sleeping"}), 2);
  EXPECT_TRUE(contains(e.stderr_text(), "--state")) << e.stderr_text();
  // The same filters over HTTP (GET /api/studies?name=&state=&limit=); a bad one is a 400 naming it.
  Store store(e.data(), fake_result_schema());
  shpb::api::ServiceContext ctx{store, fake_scene_ops(), "", 1 << 20};
  const auto http_ids = [&](std::map<std::string, std::string> query) {
    const auto r = shpb::api::dispatch(ctx, {"GET", "/api/studies", std::move(query), "", ""});
    std::vector<int64_t> out;
    if (r.status != 200) return std::vector<int64_t>{-r.status};
    for (const auto& s : json::parse(r.body)) out.push_back(s["id"]);
    return out;
  };
  EXPECT_EQ(http_ids({}), (std::vector<int64_t>{1, 2, 3, 4}));
  EXPECT_EQ(http_ids({{"name", "beta"}}), (std::vector<int64_t>{2, 4}));
  EXPECT_EQ(http_ids({{"state", "active"}, {"limit", "2"}}), (std::vector<int64_t>{2, 4}));
  EXPECT_EQ(http_ids({{"state", "cancelled"}}), (std::vector<int64_t>{3}));
  EXPECT_EQ(http_ids({{"state", "sleeping"}}), (std::vector<int64_t>{-400}));
  EXPECT_EQ(http_ids({{"limit", "0"}}), (std::vector<int64_t>{-400}));
  EXPECT_EQ(http_ids({{"limit", "2x"}}), (std::vector<int64_t>{-400}));
  EXPECT_EQ(http_ids({{"colour", "red"}}), (std::vector<int64_t>{-400}));
}

// --- item: retry of parked runs, exports of HTTP studies ---

TEST(Retry, ParkedRunsAreQueuedAgainFromTheCommandLineAndComputedAgain) {
  Env e;
  const fs::path file = e.study(fake_study({json::object(), {{"throw", true}}}, /*max_attempts=*/1));
  EXPECT_EQ(e.run({"study", "run", file.string(), "--workers", "1"}, 60), 1);
  Store store(e.data(), fake_result_schema());
  const json st = *store.catalog().status(1);
  ASSERT_EQ(st["counts"]["failed"], 1);
  int64_t failed = 0;
  for (const auto& row : store.reports().table_rows(1))
    if (row.state == "failed") failed = row.run_id;
  ASSERT_GT(failed, 0);
  EXPECT_EQ(e.run({"study", "retry", "1", "--run", "1"}), 1);  // the static reference: done, not failed
  EXPECT_TRUE(contains(e.stderr_text(), "is done, not failed")) << e.stderr_text();
  EXPECT_EQ(e.run({"study", "retry", "1", "--run", "999"}), 1);
  EXPECT_TRUE(contains(e.stderr_text(), "run 999 is not a run of study 1")) << e.stderr_text();
  EXPECT_EQ(e.run({"study", "retry", "7"}), 1);
  EXPECT_TRUE(contains(e.stderr_text(), "no study with id 7")) << e.stderr_text();
  ASSERT_EQ(e.run({"study", "retry", "1"}), 0) << e.stderr_text();
  const json r = json::parse(e.stdout_text());
  EXPECT_EQ(r["requeued"], 1);
  EXPECT_EQ(r["runs"], json::array({failed}));
  EXPECT_EQ(store.reports().run_state(failed), "queued");
  EXPECT_EQ((*store.reports().run_info(failed))["attempts"], 0);
  EXPECT_EQ(e.run({"study", "retry", "1"}), 1);  // queued now: nothing failed
  EXPECT_TRUE(contains(e.stderr_text(), "has no failed runs")) << e.stderr_text();
  const size_t before = lines_of(e.log()).size();
  EXPECT_EQ(e.run({"worker", "--exit-when-idle", "--poll", "0.05"}, 60), 0);
  EXPECT_EQ(lines_of(e.log()).size(), before + 1);  // computed once more (and it throws again)
  EXPECT_EQ(store.reports().run_state(failed), "failed");
  EXPECT_EQ((*store.reports().run_info(failed))["attempts"], 1);
}

TEST(Retry, OverHttpWithItsErrorsAndTheExportRoutes) {
  TempDir dir;
  Store store(dir.path, fake_result_schema());
  shpb::api::ServiceContext ctx{store, fake_scene_ops(), "", 1 << 20};
  const auto call = [&](const std::string& method, const std::string& path, const std::string& body = "",
                        std::map<std::string, std::string> query = {}) {
    return shpb::api::dispatch(ctx, {method, path, std::move(query), body, ""});
  };
  ASSERT_EQ(call("POST", "/api/studies", fake_study({json::object(), {{"throw", true}}}, 1).dump()).status, 201);
  shpb::runner::WorkerOptions o;
  o.exit_when_idle = true;
  o.poll_s = 0.01;
  std::ostringstream log;
  shpb::runner::run_worker(store.queue(), store.files(), ctx.ops, o, log);
  int64_t failed = 0;
  for (const auto& row : store.reports().table_rows(1))
    if (row.state == "failed") failed = row.run_id;
  ASSERT_GT(failed, 0);

  EXPECT_EQ(call("POST", "/api/studies/9/retry").status, 404);
  EXPECT_EQ(call("GET", "/api/studies/1/retry").status, 405);
  const auto bad = call("POST", "/api/studies/1/retry", R"({"run": "two"})");
  EXPECT_EQ(bad.status, 400);
  EXPECT_EQ(json::parse(bad.body)["errors"][0]["path"], "/run");
  EXPECT_EQ(json::parse(call("POST", "/api/studies/1/retry", R"({"runs": 1})").body)["errors"][0]["path"], "/runs");
  EXPECT_EQ(call("POST", "/api/studies/1/retry", R"({"run": 999})").status, 404);
  EXPECT_EQ(call("POST", "/api/studies/1/retry", R"({"run": 1})").status, 409);  // done
  EXPECT_EQ(store.reports().run_state(failed), "failed");                        // refusals change nothing
  const auto ok = call("POST", "/api/studies/1/retry", json{{"run", failed}}.dump());
  ASSERT_EQ(ok.status, 200) << ok.body;
  EXPECT_EQ(json::parse(ok.body)["runs"], json::array({failed}));
  EXPECT_EQ(store.reports().run_state(failed), "queued");
  EXPECT_EQ(call("POST", "/api/studies/1/retry").status, 409);  // nothing failed now

  // Exports: listed, and each the same bytes as the renderer (`shpb study export`) gives.
  const json formats = json::parse(call("GET", "/api/studies/1/export").body)["formats"];
  ASSERT_GE(formats.size(), 4u);
  EXPECT_EQ(formats[0]["url"], "/api/studies/1/export/" + formats[0]["format"].get<std::string>());
  for (const char* f : {"csv", "md", "tex", "json"}) {
    const auto r = call("GET", std::string("/api/studies/1/export/") + f);
    ASSERT_EQ(r.status, 200) << f << r.body;
    const auto* w = shpb::runner::find_table_writer(f);
    EXPECT_EQ(r.body, shpb::runner::render(*w, {1, "study 1", store.reports().table_rows(1)}));
    EXPECT_EQ(r.content_type, w->content_type());
    EXPECT_EQ(r.headers.at("Content-Disposition"), "attachment; filename=\"study-1." + w->extension() + "\"");
  }
  EXPECT_EQ(call("GET", "/api/studies/1/export/xls").status, 400);
  EXPECT_EQ(call("GET", "/api/studies/1/export/csv", "", {{"rate", "7"}}).status, 400);
  EXPECT_EQ(call("GET", "/api/studies/5/export/csv").status, 404);
}

// --- the worker's loop over a queue in trouble (no processes: a queue that throws) ---

namespace {

class TroubledQueue : public shpb::runner::RunQueue {
 public:
  bool permanent = false;
  int claims = 0;
  std::optional<shpb::runner::Claim> claim(const std::string&, double) override {
    ++claims;
    if (permanent) throw shpb::runner::QueueFailure("sqlite: database or disk is full; free space");
    throw shpb::runner::QueueUnavailable("sqlite: database is locked");
  }
  bool heartbeat(const shpb::runner::Claim&, double) override { return false; }
  bool complete(const shpb::runner::Claim&, const json&, const fs::path&) override { return false; }
  bool fail(const shpb::runner::Claim&, const std::string&, std::optional<int>) override { return false; }
  bool release(const shpb::runner::Claim&) override { return false; }
  bool has_unfinished() override { return true; }
};

}  // namespace

TEST(WorkerTrouble, PermanentQueueFailureStopsAtTheFirstClaimWithTheReason) {
  TempDir dir;
  const shpb::runner::DataDir local(dir.path);
  TroubledQueue q;
  q.permanent = true;
  std::ostringstream log;
  EXPECT_EQ(shpb::runner::run_worker(q, local, fake_scene_ops(), {}, log), shpb::runner::kWorkerQueueFailure);
  EXPECT_EQ(q.claims, 1);
  EXPECT_EQ(log.str(), "shpb worker: stopping: sqlite: database or disk is full; free space\n");
}

TEST(WorkerTrouble, AnUnavailableQueueIsRetriedWithGrowingPausesForABoundedTime) {
  TempDir dir;
  const shpb::runner::DataDir local(dir.path);
  TroubledQueue q;
  shpb::runner::WorkerOptions o;
  o.poll_s = 0.02;
  o.unavailable_limit_s = 0.5;
  std::ostringstream log;
  const auto t0 = std::chrono::steady_clock::now();
  EXPECT_EQ(shpb::runner::run_worker(q, local, fake_scene_ops(), o, log), shpb::runner::kWorkerQueueFailure);
  const double took = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  // Pauses 0.02, 0.04, 0.08, 0.16, 0.32 s: the sixth claim (at 0.62 s) finds the limit spent.
  EXPECT_EQ(q.claims, 6);
  EXPECT_GE(took, 0.6);
  EXPECT_LT(took, 5.0);
  const std::string text = log.str();
  EXPECT_TRUE(contains(text, "will retry in 0.02 s")) << text;
  EXPECT_TRUE(contains(text, "will retry in 0.32 s")) << text;
  EXPECT_TRUE(contains(text, "stopping: the queue has been unavailable for 1 s (6 claims in a row)")) << text;
}

// --- the supervisor's backoff: capped, and reset by a worker that stayed up (a fake spawner) ---

namespace {

class FakeSpawner : public shpb::runner::WorkerSpawner {
 public:
  int spawn() override {
    std::lock_guard<std::mutex> lock(mu_);
    alive_.push_back(++last_);
    return last_;
  }
  std::optional<std::pair<int, int>> wait_any(double timeout_s) override {
    {
      std::lock_guard<std::mutex> lock(mu_);
      if (!exits_.empty()) {
        const int id = exits_.front();
        exits_.erase(exits_.begin());
        alive_.erase(std::remove(alive_.begin(), alive_.end(), id), alive_.end());
        return std::make_pair(id, 128 + SIGKILL);
      }
    }
    std::this_thread::sleep_for(std::chrono::duration<double>(timeout_s));
    return std::nullopt;
  }
  void stop_all() override {
    std::lock_guard<std::mutex> lock(mu_);
    exits_ = alive_;
  }
  void kill_one(int id) {
    std::lock_guard<std::mutex> lock(mu_);
    exits_.push_back(id);
  }

 private:
  std::mutex mu_;
  int last_ = 0;
  std::vector<int> alive_, exits_;
};

}  // namespace

TEST(Supervisor, BackoffIsCappedAndResetByAWorkerThatStayedUp) {
  FakeSpawner spawner;
  shpb::runner::SupervisorOptions o;
  o.backoff_min_s = 0.05;
  o.backoff_max_s = 0.2;
  o.stable_s = 0.5;
  o.poll_s = 0.005;
  shpb::runner::WorkerSupervisor sup(spawner, 1, o);
  sup.start();
  shpb::runner::WorkerHealth h;
  const auto up = [&](int pid) {
    return wait_until(
        [&] {
          h = sup.health();
          return h.alive == 1 && h.pids[0] == pid;
        },
        10);
  };
  ASSERT_TRUE(up(1));
  const std::vector<double> expected = {0.05, 0.1, 0.2, 0.2};  // doubling, capped at backoff_max_s
  for (size_t i = 0; i < expected.size(); ++i) {
    spawner.kill_one(static_cast<int>(i) + 1);
    ASSERT_TRUE(up(static_cast<int>(i) + 2));
    EXPECT_DOUBLE_EQ(h.backoff_s, expected[i]) << i;
    EXPECT_EQ(h.exits_in_a_row, static_cast<int>(i) + 1);
    EXPECT_EQ(h.restarts, static_cast<long>(i) + 1);
  }
  // Worker 5 stays up past stable_s: its exit starts the count again.
  std::this_thread::sleep_for(std::chrono::duration<double>(o.stable_s + 0.1));
  spawner.kill_one(5);
  ASSERT_TRUE(up(6));
  EXPECT_EQ(h.exits_in_a_row, 1);
  EXPECT_DOUBLE_EQ(h.backoff_s, 0.05);
  ASSERT_TRUE(h.last_exit);
  EXPECT_EQ(h.last_exit->pid, 5);
  EXPECT_GE(h.last_exit->uptime_s, o.stable_s);
  EXPECT_EQ(h.last_exit->reason, "killed by signal 9 (Killed)");
  sup.stop();
  EXPECT_EQ(sup.health().alive, 0);
}
