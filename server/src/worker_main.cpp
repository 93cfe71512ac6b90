// volseg-worker: runs jobs from a shared Redis store, no listener
// (docs/service.md, "Several processes"). Exit codes: 0 after SIGTERM/SIGINT,
// 2 bad flags, 1 cannot start.
#include <CLI/CLI.hpp>

#include <cstdio>
#include <cstdlib>
#include <thread>

#include "job_runner.h"
#include "log.h"
#include "program.h"
#include "redis_job_store.h"
#include "worker_pool.h"

int main(int argc, char** argv) {
  using namespace volseg::server;
  CLI::App app{"volseg-worker: runs volseg jobs from a Redis job store shared with volseg-server front ends "
               "(volseg-server --store redis://... --workers 0). On SIGTERM/SIGINT it takes no new job, "
               "lets the running ones finish and exits 0; a second signal hands them back to the queue "
               "(another worker runs them) and exits 0. A worker that dies is noticed after "
               "--visibility-s and its job runs again elsewhere. See docs/service.md."};
  app.set_version_flag("--version", "volseg-worker 0.1.0");
  std::string url, log_level = "info";
  unsigned workers = 1;
  bool log_json = false;
  RedisStoreOptions ro;
  app.add_option("--store", url, "redis://HOST:PORT[/DB] of the shared job store")->required();
  app.add_option("--workers", workers, "Jobs run at once (0: one per core)")->capture_default_str();
  app.add_option("--visibility-s", ro.visibility_s,
                 "A running job whose worker sent no heartbeat this long runs again elsewhere (use the "
                 "front ends' value)")
      ->check(CLI::PositiveNumber)
      ->capture_default_str();
  app.add_option("--retention-s", ro.store.retention_s,
                 "Results expire from Redis this long (plus 300 s) after the job ended (use the front ends' value)")
      ->check(CLI::NonNegativeNumber)
      ->capture_default_str();
  add_log_flags(app, log_level, log_json);
  if (auto rc = parse_flags(app, argc, argv, log_level, log_json)) return *rc;
  if (workers == 0) workers = std::max(1u, std::thread::hardware_concurrency());

  ShutdownSignals signals;

  auto store = open_redis_store(url, ro);
  if (!store) {
    std::fprintf(stderr, "volseg-worker: error: %s\n", store.error().to_string().c_str());
    return store.error().code == volseg::ErrorCode::kInvalidOption ? 2 : 1;
  }
  RedisJobStore& s = *store.value();
  WorkerPool pool(s, workers, run_segmentation_job);
  log::info("worker.started", {{"store", url}, {"workers", uint64_t{workers}}, {"consumer", s.consumer()}});
  // Tests and scripts read this line.
  std::printf("volseg-worker running %u workers on %s as %s\n", workers, url.c_str(), s.consumer().c_str());
  std::fflush(stdout);

  signals.wait("worker");
  // A second signal: hand the running jobs back.
  signals.on_second([&s] { s.cancel_all("the worker is shutting down", /*running=*/true); });
  s.close_workers();
  pool.join();
  log::info("worker.stopped", {});
  std::_Exit(0);  // the signal thread may still block in sigwait; nothing is left to flush
}
