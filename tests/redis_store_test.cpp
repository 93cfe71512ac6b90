// RedisJobStore against real redis-server processes (tests/redis_process.h):
// the JobStore guarantees (job_store.h) with two stores on one Redis standing
// for two processes, plus what only a shared store has: takeover of a dead
// worker's job, hand-back, cancel through the heartbeat, a Redis restart.
#include <gtest/gtest.h>

#include <atomic>
#include <chrono>
#include <map>
#include <thread>

#include "redis_codec.h"
#include "redis_job_store.h"
#include "redis_process.h"
#include "test_support.h"
#include "volseg/fixtures.h"
#include "volseg/v1/service.pb.h"

namespace volseg::server {
namespace {

using namespace std::chrono_literals;

class RedisStoreTest : public ::testing::Test {
 protected:
  void SetUp() override {
    if (!test::have_redis_server()) GTEST_SKIP() << "redis-server not installed (scripts/install-deps.sh installs it)";
    redis_ = std::make_unique<test::RedisServer>(test::temp_dir() / "redis");
  }

  std::unique_ptr<RedisJobStore> store(StoreOptions so = {}, double visibility_s = 10, uint64_t chunk = 4 << 20) {
    RedisStoreOptions o;
    o.store = so;
    o.address = redis_->address();
    o.visibility_s = visibility_s;
    o.chunk_bytes = chunk;
    o.timeout_s = 1;
    auto s = RedisJobStore::open(o);
    EXPECT_TRUE(s.ok()) << s.error().to_string();
    return std::move(s.value());
  }

  static JobSpec spec(const std::string& key = "", uint32_t seed = 1) {
    JobSpec s;
    s.idempotency_key = key;
    s.client_label = "label";
    s.input_name = "sphere.drc";
    v1::SegmentOptions o;
    o.mutable_discretize()->set_target_tets(3000);
    o.set_seed(seed);
    o.SerializeToString(&s.options_wire);
    s.input = std::make_shared<const AttributedMesh>(fixtures::sphere_with_cap(25, 2));
    s.input_faces = s.input->mesh.num_faces();
    s.input_bytes = 1234;
    return s;
  }

  static JobOutcome success() {
    auto r = std::make_shared<JobResult>();
    r->report_json = "{\"ok\":true}";
    r->tets = 42;
    r->verified = true;
    for (uint32_t i = 0; i < 2; ++i) {
      PartData p;
      p.index = i;
      p.label = i + 1;
      p.file_name = "part-" + std::to_string(i) + ".stl";
      p.draco = std::string(3000 + i, static_cast<char>('a' + i));
      p.sha256[0] = static_cast<uint8_t>(i + 7);
      r->parts.push_back(p);
    }
    JobOutcome o;
    o.result = r;
    return o;
  }

  static JobOutcome failure(ErrorCode code, const std::string& message) {
    JobOutcome o;
    o.error = Error{code, message};
    return o;
  }

  // The queue group's consumers: name -> pending messages.
  std::map<std::string, long long> consumers() const {
    RedisConnection c(redis_->address(), 1);
    auto r = c.command({"XINFO", "CONSUMERS", "volseg:queue", "workers"});
    std::map<std::string, long long> out;
    if (!r || r->error()) return out;
    for (const auto& e : r->elements) {
      std::string name;
      long long pending = -1;
      for (size_t i = 0; i + 1 < e.elements.size(); i += 2) {
        if (e.elements[i].str == "name") name = e.elements[i + 1].str;
        if (e.elements[i].str == "pending") pending = e.elements[i + 1].as_int();
      }
      out[name] = pending;
    }
    return out;
  }

  std::unique_ptr<test::RedisServer> redis_;
};

using test::eventually;

TEST(RedisUrl, ParsesHostPortAndDatabase) {
  auto a = parse_redis_url("redis://10.0.0.5:6380/3");
  ASSERT_TRUE(a.ok());
  EXPECT_EQ(a->host, "10.0.0.5");
  EXPECT_EQ(a->port, 6380);
  EXPECT_EQ(a->db, 3);
  EXPECT_EQ(parse_redis_url("redis://h:1")->db, 0);
  for (const char* bad : {"http://h:1", "redis://h", "redis://:1", "redis://h:0", "redis://h:70000", "redis://h:1/x",
                          "redis://h:1/16", "redis://h:port"}) {
    auto r = parse_redis_url(bad);
    ASSERT_FALSE(r.ok()) << bad;
    EXPECT_NE(r.error().message.find(bad), std::string::npos) << r.error().message;
  }
}

TEST(RedisCodec, MeshAndResultRoundTripExactly) {
  const AttributedMesh m = fixtures::sphere_with_cap(25, 2);
  auto back = decode_mesh(encode_mesh(m));
  ASSERT_TRUE(back.ok());
  EXPECT_EQ(back->mesh.positions, m.mesh.positions);
  EXPECT_EQ(back->mesh.triangles, m.mesh.triangles);
  EXPECT_EQ(back->mesh.face_labels, m.mesh.face_labels);
  ASSERT_EQ(back->palette.entries.size(), m.palette.entries.size());
  const std::string bytes = encode_mesh(m);
  auto cut = decode_mesh(std::string_view(bytes).substr(0, bytes.size() / 2));
  ASSERT_FALSE(cut.ok());
  EXPECT_NE(cut.error().message.find("damaged"), std::string::npos);
  EXPECT_FALSE(decode_result("garbage").ok());
}

TEST_F(RedisStoreTest, JobSubmittedOnOneStoreIsSeenRunAndFetchedOnAnother) {
  auto a = store(), b = store({}, 10, 1024);  // b: 1 KiB chunks, so the upload is read in many
  auto snap = a->submit(spec());
  ASSERT_TRUE(snap.ok()) << snap.error().message;
  EXPECT_EQ(snap->state, JobState::kQueued);
  auto seen = b->get(snap->id);
  ASSERT_TRUE(seen.ok());
  EXPECT_EQ(seen->spec.client_label, "label");
  EXPECT_EQ(seen->spec.input_faces, snap->spec.input_faces);
  ASSERT_EQ(b->list({}).jobs.size(), 1u);

  // Wake-ups may coalesce several changes; after the last change there is always one more.
  std::atomic<int> changes{0};
  std::atomic<int> seen_state{-1};
  const uint64_t token = a->subscribe(snap->id, [&] {
    changes++;
    seen_state = static_cast<int>(a->get(snap->id)->state);
  });
  ASSERT_NE(token, 0u);
  auto job = b->claim();
  ASSERT_TRUE(job);
  EXPECT_EQ(job->id, snap->id);
  EXPECT_EQ(job->spec.input->mesh.positions, spec().input->mesh.positions);
  EXPECT_EQ(job->spec.options.discretize.target_tets, 3000u);
  EXPECT_EQ(a->get(snap->id)->state, JobState::kRunning);
  b->progress(job->id, "tetrahedralize", 0.5);
  EXPECT_TRUE(eventually([&] { return a->get(snap->id)->stage == "tetrahedralize"; }, 2));
  b->finish(job->id, success());
  auto done = a->get(snap->id);
  ASSERT_TRUE(done.ok());
  EXPECT_EQ(done->state, JobState::kSucceeded);
  ASSERT_TRUE(done->result);
  ASSERT_EQ(done->result->parts.size(), 2u);
  EXPECT_EQ(done->result->parts[1].draco, std::string(3001, 'b'));
  EXPECT_EQ(done->result->parts[1].sha256[0], 8);
  EXPECT_EQ(done->transitions.size(), 3u);
  EXPECT_EQ(done->transitions.back().version, done->version);
  EXPECT_TRUE(eventually([&] { return seen_state.load() == static_cast<int>(JobState::kSucceeded); }, 2));
  a->unsubscribe(token);
  const int after = changes.load();
  EXPECT_EQ(a->stats().retained, 1u);
  EXPECT_GT(a->stats().retained_bytes, 6000u);
  std::this_thread::sleep_for(300ms);
  EXPECT_EQ(changes.load(), after);
  EXPECT_EQ(a->subscribe("j-no-such", [] {}), 0u);
}

TEST_F(RedisStoreTest, IdempotencyKeysAndTheQueueLimitHoldAcrossStores) {
  StoreOptions so;
  so.queue_size = 2;
  auto a = store(so), b = store(so);
  auto first = a->submit(spec("k1"));
  ASSERT_TRUE(first.ok());
  auto again = b->submit(spec("k1"));
  ASSERT_TRUE(again.ok());
  EXPECT_EQ(again->id, first->id);
  auto other = b->submit(spec("k1", 2));
  ASSERT_FALSE(other.ok());
  EXPECT_EQ(std::get<ServiceCode>(other.error().code), ServiceCode::kAlreadyExists);
  auto found = b->find_by_key("k1", spec("k1").options_wire);
  ASSERT_TRUE(found.ok() && found.value());
  EXPECT_EQ(found.value()->id, first->id);
  EXPECT_FALSE(b->find_by_key("k2", "").value());
  ASSERT_TRUE(b->submit(spec()).ok());
  auto full = a->submit(spec());
  ASSERT_FALSE(full.ok());
  EXPECT_EQ(std::get<ServiceCode>(full.error().code), ServiceCode::kQueueFull);
  EXPECT_EQ(a->stats().queued, 2u);
  // Paging in creation order, filtered by state.
  ListQuery q;
  q.page_size = 1;
  ListPage p1 = b->list(q);
  ASSERT_EQ(p1.jobs.size(), 1u);
  EXPECT_EQ(p1.jobs[0].id, first->id);
  ASSERT_NE(p1.next_after_seq, 0u);
  q.after_seq = p1.next_after_seq;
  ListPage p2 = b->list(q);
  ASSERT_EQ(p2.jobs.size(), 1u);
  EXPECT_EQ(p2.next_after_seq, 0u);
  EXPECT_EQ(p2.jobs[0].queue_position, 1u);
  q = {};
  q.states = {JobState::kRunning};
  EXPECT_TRUE(b->list(q).jobs.empty());
}

TEST_F(RedisStoreTest, CancelReachesTheWorkerInAnotherStoreWithinOneSecond) {
  auto front = store(), worker = store();
  auto running = front->submit(spec());
  auto queued = front->submit(spec());
  ASSERT_TRUE(running.ok() && queued.ok());
  auto job = worker->claim();
  ASSERT_TRUE(job);
  ASSERT_EQ(job->id, running->id);
  auto c = front->cancel(queued->id);
  ASSERT_TRUE(c.ok());
  EXPECT_EQ(c->state, JobState::kCancelled);
  EXPECT_EQ(c->error->message, "cancelled by CancelJob while queued");
  const auto t0 = std::chrono::steady_clock::now();
  c = front->cancel(running->id);
  ASSERT_TRUE(c.ok());
  EXPECT_TRUE(c->cancel_requested);
  EXPECT_TRUE(eventually([&] { return job->context->cancelled(); }, 1.0));
  const double waited = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  EXPECT_LE(waited, 1.0);
  worker->finish(job->id, failure(ErrorCode::kCancelled, "cancelled"));
  auto end = front->get(running->id);
  EXPECT_EQ(end->state, JobState::kCancelled);
  EXPECT_EQ(end->error->message, "cancelled by CancelJob while running");
  auto missing = front->cancel("j-000999-deadbeef");
  ASSERT_FALSE(missing.ok());
  EXPECT_EQ(std::get<ServiceCode>(missing.error().code), ServiceCode::kNotFound);
}

TEST_F(RedisStoreTest, AJobWhoseWorkerStoppedHeartbeatingRunsAgainElsewhere) {
  auto front = store({}, 1);
  auto snap = front->submit(spec());
  ASSERT_TRUE(snap.ok());
  {
    auto dying = store({}, 1);
    auto job = dying->claim();
    ASSERT_TRUE(job);
    // The store goes away without finishing: its heartbeat stops, as when the process is killed.
  }
  auto rescuer = store({}, 1);
  auto job = rescuer->claim();  // after the 1 s visibility timeout
  ASSERT_TRUE(job);
  EXPECT_EQ(job->id, snap->id);
  auto s = front->get(snap->id);
  ASSERT_GE(s->transitions.size(), 3u);
  EXPECT_NE(s->transitions.back().message.find("stopped heartbeating"), std::string::npos) << s->transitions.back().message;
  rescuer->finish(job->id, success());
  EXPECT_EQ(front->get(snap->id)->state, JobState::kSucceeded);
  EXPECT_EQ(front->stats().running, 0u);
}

// What /metrics reports as volseg_jobs{state}: counted inside Redis, for every front end.
TEST_F(RedisStoreTest, StatsCountTheJobsOfEveryStateAcrossStores) {
  auto front = store(), worker = store();
  std::vector<std::string> ids;
  for (const char* k : {"ok", "bad", "cancelled", "running", "queued"}) {
    auto s = front->submit(spec(k));
    ASSERT_TRUE(s.ok());
    ids.push_back(s->id);
  }
  auto claim = [&](const std::string& id) {
    auto job = worker->claim();
    EXPECT_TRUE(job);
    EXPECT_EQ(job ? job->id : std::string(), id);
    return job;
  };
  ASSERT_TRUE(front->cancel(ids[2]).ok());  // QUEUED -> CANCELLED at once, before anyone claims it
  auto a = claim(ids[0]);
  worker->finish(a->id, success());
  auto b = claim(ids[1]);
  worker->finish(b->id, failure(ErrorCode::kPartitionFailed, "no split"));
  auto running = claim(ids[3]);
  const StoreStats st = store()->stats();  // a third process, which ran nothing
  EXPECT_EQ(st.by_state[static_cast<size_t>(JobState::kQueued)], 1u);
  EXPECT_EQ(st.by_state[static_cast<size_t>(JobState::kRunning)], 1u);
  EXPECT_EQ(st.by_state[static_cast<size_t>(JobState::kSucceeded)], 1u);
  EXPECT_EQ(st.by_state[static_cast<size_t>(JobState::kFailed)], 1u);
  EXPECT_EQ(st.by_state[static_cast<size_t>(JobState::kCancelled)], 1u);
  EXPECT_EQ(st.retained, 3u);
  worker->finish(running->id, success());
}

// Every worker process has its own consumer name: without removal the group
// grows by one per restart, and XINFO/XPENDING with it.
TEST_F(RedisStoreTest, AWorkerNameLeavesTheGroupWhenItHoldsNothing) {
  auto front = store();
  ASSERT_TRUE(front->submit(spec("a")).ok());
  ASSERT_TRUE(front->submit(spec("b")).ok());
  std::string clean, holder;
  {
    auto w = store();
    clean = w->consumer();
    auto job = w->claim();
    ASSERT_TRUE(job);
    w->finish(job->id, success());
    EXPECT_EQ(consumers().count(clean), 1u);
  }
  EXPECT_EQ(consumers().count(clean), 0u) << "a worker that stopped cleanly left its name behind";
  {
    auto w = store({}, 1);
    holder = w->consumer();
    ASSERT_TRUE(w->claim());
    // Gone while holding the message, as a killed worker or one that could not store its outcome.
  }
  ASSERT_EQ(consumers().count(holder), 1u) << "a name that holds a message was removed: the job would be lost";
  EXPECT_EQ(consumers()[holder], 1);

  RedisStoreOptions o;
  o.address = redis_->address();
  o.visibility_s = 1;
  o.timeout_s = 1;
  o.consumer_reap_s = 0.3;
  auto rescuer = RedisJobStore::open(o);
  ASSERT_TRUE(rescuer.ok());
  auto job = (*rescuer)->claim();  // takes the held message over after the visibility timeout
  ASSERT_TRUE(job);
  std::this_thread::sleep_for(400ms);
  EXPECT_GE((*rescuer)->reap_consumers(false), 1u);
  auto left = consumers();
  EXPECT_EQ(left.count(holder), 0u) << "the dead worker's name, now holding nothing, stayed";
  ASSERT_EQ(left.count((*rescuer)->consumer()), 1u) << "the live worker holding a job lost its name";
  EXPECT_EQ(left[(*rescuer)->consumer()], 1);
  (*rescuer)->finish(job->id, success());
  EXPECT_EQ(front->get(job->id)->state, JobState::kSucceeded);
}

TEST_F(RedisStoreTest, ARunningJobHandedBackIsQueuedAgainForAnotherWorker) {
  auto front = store(), w1 = store(), w2 = store();
  auto snap = front->submit(spec());
  auto job = w1->claim();
  ASSERT_TRUE(job);
  w1->cancel_all("shutting down", /*running=*/true);
  EXPECT_TRUE(job->context->cancelled());
  w1->finish(job->id, failure(ErrorCode::kCancelled, "cancelled"));
  auto s = front->get(snap->id);
  EXPECT_EQ(s->state, JobState::kQueued);
  EXPECT_NE(s->transitions.back().message.find("handed back"), std::string::npos);
  auto again = w2->claim();
  ASSERT_TRUE(again);
  EXPECT_EQ(again->id, snap->id);
  w2->finish(again->id, failure(ErrorCode::kPartitionFailed, "no split"));
  s = front->get(snap->id);
  EXPECT_EQ(s->state, JobState::kFailed);
  EXPECT_EQ(s->error->message, "no split");
  EXPECT_EQ(std::get<ErrorCode>(s->error->code), ErrorCode::kPartitionFailed);
}

TEST_F(RedisStoreTest, EvictedJobsLeaveATombstone) {
  StoreOptions so;
  so.retention_s = 0.2;
  auto a = store(so);
  auto snap = a->submit(spec("key"));
  auto job = a->claim();
  a->finish(job->id, success());
  ASSERT_EQ(a->get(snap->id)->state, JobState::kSucceeded);
  std::this_thread::sleep_for(300ms);
  a->evict(Clock::now());
  auto gone = a->get(snap->id);
  ASSERT_FALSE(gone.ok());
  EXPECT_EQ(std::get<ServiceCode>(gone.error().code), ServiceCode::kEvicted);
  EXPECT_NE(gone.error().message.find("--retention-s"), std::string::npos) << gone.error().message;
  EXPECT_FALSE(a->find_by_key("key", spec("key").options_wire).value());
  EXPECT_EQ(a->stats().retained_bytes, 0u);
  EXPECT_EQ(a->stats().evicted, 1u);
}

TEST_F(RedisStoreTest, ARedisRestartLosesNoAcceptedJobAndTheStoreReconnects) {
  auto a = store();
  std::vector<std::string> ids;
  for (int i = 0; i < 3; ++i) ids.push_back(a->submit(spec()).value().id);
  redis_->stop_hard();  // SIGKILL: only the AOF (fsync always) survives
  auto down = a->get(ids[0]);
  ASSERT_FALSE(down.ok());
  EXPECT_EQ(std::get<ServiceCode>(down.error().code), ServiceCode::kStoreUnavailable);
  EXPECT_TRUE(eventually([&] { return a->unavailable().has_value(); }, 3));
  EXPECT_FALSE(a->submit(spec()).ok());
  EXPECT_TRUE(a->list({}).error);
  redis_->restart();
  EXPECT_TRUE(eventually([&] { return !a->unavailable() && a->get(ids[0]).ok(); }, 10));
  for (const auto& id : ids) EXPECT_EQ(a->get(id)->state, JobState::kQueued) << id;
  auto job = a->claim();
  ASSERT_TRUE(job);
  EXPECT_EQ(job->id, ids[0]);
  EXPECT_EQ(job->spec.input->mesh.triangles, spec().input->mesh.triangles);
}

TEST_F(RedisStoreTest, ClaimWaitsForWorkAndEndsWhenWorkersClose) {
  auto a = store();
  std::thread closer([&] {
    std::this_thread::sleep_for(200ms);
    a->close_workers();
  });
  EXPECT_FALSE(a->claim());
  closer.join();
  a->close_intake();
  auto r = a->submit(spec());
  ASSERT_FALSE(r.ok());
  EXPECT_EQ(std::get<ServiceCode>(r.error().code), ServiceCode::kShuttingDown);
}

TEST(RedisStoreDown, AnUnreachableRedisIsUnavailableNotAnExit) {
  RedisStoreOptions o;
  o.address = {"127.0.0.1", test::free_port(), 0};
  o.timeout_s = 0.5;
  auto s = RedisJobStore::open(o);
  ASSERT_TRUE(s.ok());
  auto r = s.value()->get("j-1");
  ASSERT_FALSE(r.ok());
  EXPECT_EQ(std::get<ServiceCode>(r.error().code), ServiceCode::kStoreUnavailable);
  EXPECT_NE(r.error().message.find(o.address.text()), std::string::npos) << r.error().message;
  EXPECT_TRUE(s.value()->unavailable());
  RedisStoreOptions bad = o;
  bad.visibility_s = 0.1;
  EXPECT_FALSE(RedisJobStore::open(bad).ok());
}

}  // namespace

// The test server itself (tests/redis_process.h): a new one on a directory an
// earlier server left starts empty, and it answers as our process on its own
// port, whatever else holds ports nearby.
TEST(RedisTestServer, ANewServerStartsEmptyOnALeftDirectory) {
  if (!test::have_redis_server()) GTEST_SKIP() << "redis-server not installed (scripts/install-deps.sh installs it)";
  const auto base = test::temp_dir(), dir = base / "redis";
  {
    test::RedisServer first(dir);
    RedisConnection c(first.address(), 2);
    ASSERT_TRUE(c.command({"SET", "left", "behind"}));
  }
  test::RedisServer second(dir);
  RedisConnection c(second.address(), 2);
  auto r = c.command({"EXISTS", "left"});
  ASSERT_TRUE(r);
  EXPECT_EQ(r->as_int(-1), 0) << "the new server reloaded the old one's data";
  test::RedisServer third(base / "other");
  EXPECT_NE(third.port(), second.port());
}

}  // namespace volseg::server
