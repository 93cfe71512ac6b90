// Prometheus metrics of the service (docs/service.md, "Metrics"). Counters are
// bumped where things happen (both faces, the workers); gauges are sampled at
// scrape time from the store and the pool. render() is the text exposition
// format that GET /metrics serves. No prometheus-cpp in this header.
#pragma once

#include <array>
#include <cstdint>
#include <memory>
#include <mutex>
#include <string>
#include <string_view>

namespace volseg::server {

// Gauges read when /metrics is scraped.
struct MetricsSample {
  std::array<uint64_t, 5> jobs_by_state{};  // retained jobs per JobState (QUEUED … CANCELLED)
  uint64_t queue_capacity = 0;              // --queue-size
  uint64_t workers = 0, workers_busy = 0;
  uint64_t retained_bytes = 0;              // results held for fetching
  uint64_t evicted_total = 0;               // jobs the retention policy removed so far
  uint64_t grpc_streams = 0, http_streams = 0;  // open streaming calls / SSE streams
  bool ready = true;
};

class Metrics {
 public:
  Metrics();
  ~Metrics();
  Metrics(const Metrics&) = delete;
  Metrics& operator=(const Metrics&) = delete;

  // api: "grpc" or "http".
  void job_accepted(std::string_view api, uint64_t upload_bytes);
  void request_rejected(std::string_view api, std::string_view reason);  // reason: the code name
  void bytes_sent(std::string_view api, uint64_t bytes);                 // part bytes
  // A worker's run ended; outcome "succeeded", "failed" or "cancelled".
  void job_finished(std::string_view outcome, double seconds);
  void stage_seconds(std::string_view stage, double seconds);
  // Every stage's time from a report.json's "timings_s" ("total" left out).
  void stage_seconds_from_report(std::string_view report_json);
  void http_request(std::string_view method, int status);

  std::string render(const MetricsSample& sample);

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace volseg::server
