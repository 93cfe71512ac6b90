// Several processes on one Redis (issue 24's guarantees): front ends
// (volseg-server --store redis://... --workers 0) and workers (volseg-worker),
// each a real process on loopback, a redis-server with AOF that the test
// starts, kills and restarts, driven by the `volseg` command line and REST.
#include <gtest/gtest.h>

#include <fstream>
#include <nlohmann/json.hpp>

#include "redis_cluster.h"
#include "rest_support.h"
#include "test_support.h"
#include "volseg/fixtures.h"
#include "volseg/io.h"

namespace volseg {
namespace {

namespace fs = std::filesystem;
using test::FrontEnd;
using test::Worker;
using test::eventually;
using test::submit_detached;

constexpr uint64_t kSmall = 3000;  // about a second
constexpr uint64_t kLong = 60000;  // a few seconds: long enough to kill or cancel mid-job

class RedisE2E : public ::testing::Test {
 protected:
  void SetUp() override {
    if (!test::have_redis_server()) GTEST_SKIP() << "redis-server not installed (scripts/install-deps.sh installs it)";
    dir_ = test::temp_dir();
    redis_ = std::make_unique<test::RedisServer>(dir_ / "redis");
    input_ = (dir_ / "sphere.drc").string();
    ASSERT_TRUE(write_mesh(input_, fixtures::sphere_with_cap(25, 3)).ok());
  }
  std::unique_ptr<FrontEnd> front(const std::string& name) {
    return std::make_unique<FrontEnd>(redis_->url(), dir_ / (name + ".log"));
  }
  std::unique_ptr<Worker> worker(const std::string& name) {
    return std::make_unique<Worker>(redis_->url(), dir_ / (name + ".log"));
  }
  bool ends(const FrontEnd& f, const std::string& id, const std::string& state, double seconds = 60) {
    return eventually([&] { return f.state(id) == state; }, seconds, test::kClusterPoll);
  }

  fs::path dir_;
  std::string input_;
  std::unique_ptr<test::RedisServer> redis_;
};

// SSE ids on one front end: "id: N" lines of the job's event stream (ends at the final event).
std::vector<std::string> event_ids(const FrontEnd& f, const std::string& id, const std::string& last_event_id) {
  httplib::Headers h;
  if (!last_event_id.empty()) h.emplace("Last-Event-ID", last_event_id);
  auto [status, body] = f.get("/v1/jobs/" + id + "/events", h);
  EXPECT_EQ(status, 200) << body;
  std::vector<std::string> ids;
  std::istringstream in(body);
  for (std::string line; std::getline(in, line);)
    if (line.rfind("id: ", 0) == 0) ids.push_back(line.substr(4));
  return ids;
}

TEST(RedisPrograms, HelpDescribesTheStoreAndTheWorker) {
  const fs::path dir = test::temp_dir();
  Process s({VOLSEG_SERVER_PATH, "--help"}, dir / "s.txt");
  const std::string server_help = s.read_all(10);
  EXPECT_EQ(s.wait(10), 0);
  for (const char* f : {"--store", "redis://", "--visibility-s", "front end"})
    EXPECT_NE(server_help.find(f), std::string::npos) << f;
  Process w({VOLSEG_WORKER_PATH, "--help"}, dir / "w.txt");
  const std::string worker_help = w.read_all(10);
  EXPECT_EQ(w.wait(10), 0);
  for (const char* f : {"--store", "--workers", "--visibility-s", "SIGTERM", "hands them back"})
    EXPECT_NE(worker_help.find(f), std::string::npos) << f;
  Process none({VOLSEG_WORKER_PATH}, dir / "n.txt");
  EXPECT_EQ(none.wait(10), 2);
  Process bad({VOLSEG_WORKER_PATH, "--store", "http://x:1"}, dir / "b.txt");
  EXPECT_EQ(bad.wait(10), 2);
  EXPECT_NE(bad.stderr_text().find("redis://"), std::string::npos) << bad.stderr_text();
}

TEST_F(RedisE2E, AJobSubmittedOnOneFrontEndIsWatchedAndFetchedOnAnother) {
  auto a = front("a"), b = front("b");
  auto w = worker("w");
  const std::string id = submit_detached(input_, a->grpc(), kSmall);
  ASSERT_FALSE(id.empty());
  CliRun watch = volseg_cli("jobs watch " + id + " -q --server " + b->grpc());
  EXPECT_EQ(watch.code, 0) << watch.err;
  const fs::path out = dir_ / "out";
  CliRun fetch = volseg_cli("jobs fetch " + id + " -o " + out.string() + " --server " + b->grpc());
  ASSERT_EQ(fetch.code, 0) << fetch.err;
  auto report = nlohmann::json::parse(slurp(out / "report.json"), nullptr, false);
  ASSERT_TRUE(report.is_object());
  EXPECT_TRUE(report["quality"]["verified"].get<bool>());
  EXPECT_TRUE(fs::exists(out / "assembly.3mf"));
  // The event stream resumes on either front end: the same ids, and Last-Event-ID skips what was seen.
  const auto all_a = event_ids(*a, id, "0"), all_b = event_ids(*b, id, "0");
  ASSERT_GE(all_a.size(), 3u);  // QUEUED, RUNNING, SUCCEEDED
  EXPECT_EQ(all_a, all_b);
  const auto rest = event_ids(*b, id, all_a[0]);
  ASSERT_EQ(rest.size(), all_a.size() - 1);
  EXPECT_EQ(rest.front(), all_a[1]);
  EXPECT_NE(w->log().find("\"job.succeeded\""), std::string::npos);
  CliRun list = volseg_cli("jobs list --server " + b->grpc());
  EXPECT_NE(list.out.find(id), std::string::npos) << list.out;
}

TEST_F(RedisE2E, EveryFrontEndReportsTheSharedQueueDepth) {
  auto a = front("a"), b = front("b");
  for (int i = 0; i < 3; ++i) ASSERT_FALSE(submit_detached(input_, a->grpc(), kSmall).empty());
  // No worker yet: the autoscaler's gauge is the same on both front ends.
  EXPECT_EQ(metric(a->get("/metrics").second, "volseg_queue_depth"), 3);
  EXPECT_EQ(metric(b->get("/metrics").second, "volseg_queue_depth"), 3);
  EXPECT_EQ(metric(b->get("/metrics").second, "volseg_workers"), 0);
  auto w = worker("w");
  EXPECT_TRUE(eventually([&] { return metric(b->get("/metrics").second, "volseg_queue_depth") == 0; }, 60,
                         test::kClusterPoll));
}

TEST_F(RedisE2E, AKilledWorkersJobIsFinishedByAnother) {
  auto a = front("a");
  auto w1 = worker("w1");
  const std::string id = submit_detached(input_, a->grpc(), kLong);
  ASSERT_TRUE(ends(*a, id, "RUNNING", 30));
  w1->process().signal(SIGKILL);
  EXPECT_EQ(w1->process().wait(10), -SIGKILL);
  auto w2 = worker("w2");
  ASSERT_TRUE(ends(*a, id, "SUCCEEDED", 120)) << a->state(id) << "\n" << w2->log();
  EXPECT_NE(w2->log().find("\"job.succeeded\""), std::string::npos);
  auto [status, body] = a->get("/v1/jobs/" + id + "/events", {{"Last-Event-ID", "0"}});
  EXPECT_NE(body.find("stopped heartbeating"), std::string::npos) << body;
}

TEST_F(RedisE2E, RestartingEveryFrontEndAndWorkerLosesNoAcceptedJob) {
  std::vector<std::string> ids;
  {
    auto a = front("a1"), b = front("b1");
    auto w = worker("w1");
    for (int i = 0; i < 4; ++i) ids.push_back(submit_detached(input_, (i % 2 ? a : b)->grpc(), kLong));
    ASSERT_TRUE(ends(*a, ids[0], "RUNNING", 30));
    for (Process* p : {&a->process(), &b->process(), &w->process()}) p->signal(SIGKILL);  // a crash, not a shutdown
  }
  auto a = front("a2");
  CliRun list = volseg_cli("jobs list --server " + a->grpc());
  for (const auto& id : ids) EXPECT_NE(list.out.find(id), std::string::npos) << id << "\n" << list.out;
  auto w1 = worker("w2"), w2 = worker("w3");
  for (const auto& id : ids) EXPECT_TRUE(ends(*a, id, "SUCCEEDED", 180)) << id << " " << a->state(id);
}

TEST_F(RedisE2E, ARedisRestartLosesNoAcceptedJob) {
  auto a = front("a");
  auto w = worker("w");
  std::vector<std::string> ids;
  // One worker busy with a long job, two small ones queued behind it: Redis dies
  // with a job running and jobs waiting, however fast this machine runs them.
  ids.push_back(submit_detached(input_, a->grpc(), kLong));
  ASSERT_TRUE(ends(*a, ids.front(), "RUNNING", 30));
  for (int i = 0; i < 2; ++i) ids.push_back(submit_detached(input_, a->grpc(), kSmall));
  ASSERT_EQ(a->state(ids.back()), "QUEUED");
  redis_->stop_hard();  // SIGKILL; appendfsync always: every acknowledged write is in the AOF
  // Meanwhile: not ready, submits refused as UNAVAILABLE, nobody exits.
  EXPECT_TRUE(eventually([&] { return a->get("/readyz").first == 503; }, 5, test::kClusterPoll));
  EXPECT_NE(a->get("/readyz").second.find("STORE_UNAVAILABLE"), std::string::npos);
  CliRun r = volseg_cli("submit " + input_ + " --server " + a->grpc() + " --detach -q");
  EXPECT_NE(r.code, 0);
  EXPECT_NE(r.err.find("UNAVAILABLE"), std::string::npos) << r.err;
  // gRPC health follows the store on the janitor's next pass (at most a second later).
  EXPECT_TRUE(eventually([&] { return volseg_cli("health -q --server " + a->grpc()).code != 0; }, 5,
                         test::kClusterPoll));
  redis_->restart();
  EXPECT_TRUE(eventually([&] { return a->get("/readyz").first == 200; }, 15, test::kClusterPoll));
  for (const auto& id : ids) EXPECT_TRUE(ends(*a, id, "SUCCEEDED", 120)) << id << " " << a->state(id);
  EXPECT_EQ(a->process().wait(0), -1000);  // still running
  EXPECT_EQ(w->process().wait(0), -1000);
}

TEST_F(RedisE2E, CancelOnOneFrontEndStopsTheJobOnAWorkerProcess) {
  auto a = front("a"), b = front("b");
  auto w = worker("w");
  const std::string id = submit_detached(input_, a->grpc(), 2'000'000 / 4);
  ASSERT_TRUE(ends(*a, id, "RUNNING", 30));
  CliRun c = volseg_cli("jobs cancel " + id + " --server " + b->grpc());
  EXPECT_EQ(c.code, 0) << c.err;
  ASSERT_TRUE(ends(*a, id, "CANCELLED", 20)) << a->state(id);
  EXPECT_TRUE(eventually([&] { return w->log().find("\"job.cancelled\"") != std::string::npos; }, 5,
                         test::kClusterPoll))
      << w->log();
  // The worker is free again.
  const std::string next = submit_detached(input_, b->grpc(), kSmall);
  EXPECT_TRUE(ends(*a, next, "SUCCEEDED", 60));
}

TEST_F(RedisE2E, SigtermLetsAWorkerFinishItsJobAndASecondOneHandsItBack) {
  auto a = front("a");
  auto w1 = worker("w1");
  const std::string first = submit_detached(input_, a->grpc(), kLong);
  ASSERT_TRUE(ends(*a, first, "RUNNING", 30));
  w1->process().signal(SIGTERM);
  EXPECT_EQ(w1->process().wait(120), 0);
  EXPECT_EQ(a->state(first), "SUCCEEDED");

  auto w2 = worker("w2");
  const std::string second = submit_detached(input_, a->grpc(), kLong);
  ASSERT_TRUE(ends(*a, second, "RUNNING", 30));
  w2->process().signal(SIGTERM);
  std::this_thread::sleep_for(std::chrono::milliseconds(200));
  w2->process().signal(SIGTERM);
  EXPECT_EQ(w2->process().wait(60), 0);
  EXPECT_EQ(a->state(second), "QUEUED");
  EXPECT_NE(w2->log().find("\"job.handed_back\""), std::string::npos) << w2->log();
  auto w3 = worker("w3");
  EXPECT_TRUE(ends(*a, second, "SUCCEEDED", 120));
}

}  // namespace
}  // namespace volseg
