#include "worker_pool.h"

#include <chrono>
#include <exception>

#include "log.h"

namespace volseg::server {

WorkerPool::WorkerPool(JobStore& store, unsigned workers, JobRunner runner)
    : store_(store), runner_(std::move(runner)) {
  for (unsigned i = 0; i < workers; ++i) threads_.emplace_back([this, i] { loop(i); });
}

WorkerPool::~WorkerPool() { join(); }

void WorkerPool::join() {
  for (auto& t : threads_)
    if (t.joinable()) t.join();
}

void WorkerPool::loop(unsigned index) {
  while (auto job = store_.claim()) {
    busy_++;
    const auto start = std::chrono::steady_clock::now();
    log::info("job.started", {{"job_id", job->id}, {"worker", uint64_t{index}},
                              {"faces", job->spec.input_faces},
                              {"client_label", job->spec.client_label}});
    Context& ctx = *job->context;
    const std::string id = job->id;
    ctx.set_progress_callback(
        [this, &id](std::string_view stage, double f) { store_.progress(id, stage, f); });
    JobOutcome outcome;
    try {
      outcome = runner_(job->spec, ctx);
    } catch (const std::bad_alloc&) {
      outcome.error = make_error(ErrorCode::kTooLarge, "out of memory while running the job");
    } catch (const std::exception& e) {
      // A bug, but the job must still end visibly (never silently lost).
      outcome.error = make_error(ErrorCode::kInternal, std::string("unexpected exception: ") + e.what());
    } catch (...) {
      // Not a std::exception (a thrown int, a foreign library's type): the same.
      outcome.error = make_error(ErrorCode::kInternal, "unexpected exception of a type that is not std::exception");
    }
    const double seconds =
        std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
    if (outcome.result) {
      log::info("job.succeeded", {{"job_id", id}, {"seconds", seconds},
                                  {"parts", uint64_t{outcome.result->parts.size()}},
                                  {"tets", outcome.result->tets},
                                  {"verified", outcome.result->verified}});
    } else {
      const Error e = outcome.error.value_or(Error{});
      log::write(e.code == ErrorCode::kCancelled ? log::Level::kInfo : log::Level::kWarn,
                 e.code == ErrorCode::kCancelled ? "job.cancelled" : "job.failed",
                 {{"job_id", id}, {"seconds", seconds}, {"code", std::string(error_code_name(e.code))},
                  {"message", e.message}});
    }
    store_.finish(id, std::move(outcome));
    busy_--;
  }
}

}  // namespace volseg::server
