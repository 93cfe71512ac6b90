// volseg-worker: runs jobs from a shared Redis store, no listener
// (docs/service.md, "Several processes"). Exit codes: 0 after SIGTERM/SIGINT,
// 2 bad flags, 1 cannot start.
#include <CLI/CLI.hpp>

#include <csignal>
#include <cstdio>
#include <thread>

#include "job_runner.h"
#include "log.h"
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
  app.add_option("--log-level", log_level, "debug, info, warn, error or off")
      ->check(CLI::IsMember({"debug", "info", "warn", "error", "off"}))
      ->capture_default_str();
  app.add_flag("--log-json", log_json, "Logs as one JSON object per line");
  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    const int rc = app.exit(e);
    return rc == 0 ? 0 : 2;
  }
  log::init(log_level, log_json);
  if (workers == 0) workers = std::max(1u, std::thread::hardware_concurrency());

  sigset_t signals;
  sigemptyset(&signals);
  sigaddset(&signals, SIGTERM);
  sigaddset(&signals, SIGINT);
  pthread_sigmask(SIG_BLOCK, &signals, nullptr);
  std::signal(SIGPIPE, SIG_IGN);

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

  int sig = 0;
  sigwait(&signals, &sig);
  log::info("worker.signal", {{"signal", std::string(sig == SIGTERM ? "SIGTERM" : "SIGINT")}});
  std::thread second([&] {
    int again = 0;
    sigwait(&signals, &again);  // a second signal: hand the running jobs back
    s.cancel_all("the worker is shutting down", /*running=*/true);
  });
  s.close_workers();
  pool.join();
  log::info("worker.stopped", {});
  second.detach();  // blocked in sigwait; exiting ends it
  return 0;
}
