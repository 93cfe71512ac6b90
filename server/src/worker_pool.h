// N threads that claim jobs from the store and run them; each job's context
// carries its progress back to the store, so WatchJob sees it.
#pragma once

#include <atomic>
#include <thread>
#include <vector>

#include "job_runner.h"
#include "job_store.h"

namespace volseg::server {

class WorkerPool {
 public:
  WorkerPool(JobStore& store, unsigned workers, JobRunner runner);
  ~WorkerPool();  // joins
  WorkerPool(const WorkerPool&) = delete;
  WorkerPool& operator=(const WorkerPool&) = delete;

  // Returns once every worker has left (after JobStore::close_workers()).
  void join();
  unsigned size() const { return static_cast<unsigned>(threads_.size()); }
  unsigned busy() const { return busy_.load(); }

 private:
  void loop(unsigned index);

  JobStore& store_;
  JobRunner runner_;
  std::vector<std::thread> threads_;
  std::atomic<unsigned> busy_{0};
};

}  // namespace volseg::server
