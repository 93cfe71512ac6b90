// Per-job cost of the job store (issue 24, item 7): submit with a 5,120-face
// upload, claim, 20 progress updates, finish with a result of two parts of
// 256 KiB each, and one get() with the result, through the in-memory store
// and through RedisJobStore on a redis-server (AOF) that
// the benchmark starts in a temporary directory and stops, once with
// appendfsync always (no acknowledged write lost) and once with everysec.
//
//   build/server/volseg_store_bench            (-DVOLSEG_BUILD_BENCH=ON)
//
// Time: per job. bench/redis_bench.sh measures whole jobs through processes.
#include <benchmark/benchmark.h>
#include <unistd.h>

#include <cstdio>
#include <filesystem>
#include <fstream>
#include <string>
#include <thread>

#include "memory_job_store.h"
#include "redis_job_store.h"
#include "volseg/fixtures.h"
#include "volseg/v1/service.pb.h"

namespace {

using namespace volseg;
using namespace volseg::server;

class Redis {
 public:
  explicit Redis(const std::string& fsync) {
    dir_ = std::filesystem::temp_directory_path() / ("volseg-store-bench-" + std::to_string(getpid()));
    std::filesystem::create_directories(dir_);
    port_ = 20000 + getpid() % 20000;
    const std::string cmd = "redis-server --port " + std::to_string(port_) + " --bind 127.0.0.1 --dir " +
                            dir_.string() + " --appendonly yes --appendfsync " + fsync + " --save '' --daemonize yes" +
                            " --pidfile " + (dir_ / "pid").string() + " --logfile " + (dir_ / "log").string();
    ok_ = std::system(cmd.c_str()) == 0;
    for (int i = 0; ok_ && i < 100; ++i) {
      RedisConnection c({"127.0.0.1", port_, 0}, 0.5);
      if (auto r = c.command({"PING"}); r && r->str == "PONG") return;
      std::this_thread::sleep_for(std::chrono::milliseconds(50));
    }
    ok_ = false;
  }
  ~Redis() {
    std::ifstream f(dir_ / "pid");
    long pid = 0;
    if (f >> pid && pid > 0) std::system(("kill " + std::to_string(pid)).c_str());
    std::this_thread::sleep_for(std::chrono::milliseconds(200));
    std::filesystem::remove_all(dir_);
  }
  bool ok() const { return ok_; }
  int port() const { return port_; }

 private:
  std::filesystem::path dir_;
  int port_ = 0;
  bool ok_ = false;
};

JobSpec make_spec() {
  JobSpec s;
  v1::SegmentOptions o;
  o.mutable_discretize()->set_target_tets(3000);
  o.SerializeToString(&s.options_wire);
  s.input = std::make_shared<const AttributedMesh>(fixtures::sphere_with_cap(25, 4));
  s.input_faces = s.input->mesh.num_faces();
  return s;
}

JobOutcome make_result() {
  auto r = std::make_shared<JobResult>();
  r->report_json = std::string(4000, '{');
  for (uint32_t i = 0; i < 2; ++i) {
    PartData p;
    p.index = i;
    p.draco = std::string(256 << 10, static_cast<char>('a' + i));
    r->parts.push_back(std::move(p));
  }
  JobOutcome o;
  o.result = std::move(r);
  return o;
}

// fsync: "" for the in-memory store, else Redis' appendfsync policy.
void BM_JobRoundTrip(benchmark::State& state, const std::string& fsync) {
  const bool redis = !fsync.empty();
  std::unique_ptr<Redis> server;
  std::unique_ptr<JobStore> store;
  StoreOptions so;
  so.queue_size = 1000;
  if (redis) {
    server = std::make_unique<Redis>(fsync);
    if (!server->ok()) {
      state.SkipWithError("cannot start redis-server");
      return;
    }
    RedisStoreOptions ro;
    ro.store = so;
    ro.address = {"127.0.0.1", server->port(), 0};
    store = std::move(RedisJobStore::open(ro).value());
  } else {
    store = std::make_unique<InMemoryJobStore>(so);
  }
  const JobSpec spec = make_spec();
  const JobOutcome result = make_result();
  for (auto _ : state) {
    auto snap = store->submit(spec);
    auto job = store->claim();
    for (int i = 0; i <= 20; ++i) store->progress(job->id, i < 10 ? "partition" : "smooth", i / 20.0);
    store->finish(job->id, result);
    auto done = store->get(snap->id);
    benchmark::DoNotOptimize(done);
    if (!done || done->state != JobState::kSucceeded) state.SkipWithError("the job did not succeed");
  }
}
BENCHMARK_CAPTURE(BM_JobRoundTrip, memory, std::string())->Unit(benchmark::kMillisecond)->UseRealTime();
BENCHMARK_CAPTURE(BM_JobRoundTrip, redis_fsync_always, std::string("always"))->Unit(benchmark::kMillisecond)->UseRealTime();
BENCHMARK_CAPTURE(BM_JobRoundTrip, redis_fsync_everysec, std::string("everysec"))->Unit(benchmark::kMillisecond)->UseRealTime();

}  // namespace

BENCHMARK_MAIN();
