#include "metrics.h"

#include <nlohmann/json.hpp>
#include <prometheus/counter.h>
#include <prometheus/family.h>
#include <prometheus/gauge.h>
#include <prometheus/histogram.h>
#include <prometheus/registry.h>
#include <prometheus/text_serializer.h>

namespace volseg::server {

namespace pm = prometheus;

namespace {

// Stage and job durations span 10 ms (validation of a small mesh) to minutes.
const pm::Histogram::BucketBoundaries kSecondsBuckets = {0.01, 0.025, 0.05, 0.1, 0.25, 0.5, 1,
                                                         2.5, 5, 10, 25, 60, 150, 300, 600};

const char* kStateLabels[5] = {"queued", "running", "succeeded", "failed", "cancelled"};

}  // namespace

struct Metrics::Impl {
  pm::Registry registry;
  pm::Family<pm::Counter>& accepted = pm::BuildCounter()
      .Name("volseg_jobs_accepted_total").Help("Jobs accepted, by the face they came in on").Register(registry);
  pm::Family<pm::Counter>& received = pm::BuildCounter()
      .Name("volseg_received_bytes_total").Help("Bytes of accepted uploads").Register(registry);
  pm::Family<pm::Counter>& sent = pm::BuildCounter()
      .Name("volseg_sent_bytes_total").Help("Bytes of parts sent to clients").Register(registry);
  pm::Family<pm::Counter>& rejected = pm::BuildCounter()
      .Name("volseg_requests_rejected_total").Help("Requests refused, by face and error code").Register(registry);
  pm::Family<pm::Counter>& finished = pm::BuildCounter()
      .Name("volseg_jobs_finished_total").Help("Worker runs ended, by outcome").Register(registry);
  pm::Family<pm::Counter>& busy_seconds = pm::BuildCounter()
      .Name("volseg_worker_busy_seconds_total").Help("Seconds workers spent running jobs").Register(registry);
  pm::Family<pm::Counter>& evicted = pm::BuildCounter()
      .Name("volseg_jobs_evicted_total").Help("Finished jobs removed by the retention policy").Register(registry);
  pm::Family<pm::Counter>& http = pm::BuildCounter()
      .Name("volseg_http_requests_total").Help("HTTP requests answered, by method and status").Register(registry);
  pm::Family<pm::Histogram>& stage = pm::BuildHistogram()
      .Name("volseg_stage_duration_seconds").Help("Pipeline stage durations of finished jobs").Register(registry);
  pm::Family<pm::Histogram>& job = pm::BuildHistogram()
      .Name("volseg_job_duration_seconds").Help("Worker time per job, by outcome").Register(registry);
  pm::Family<pm::Gauge>& jobs = pm::BuildGauge()
      .Name("volseg_jobs").Help("Jobs held by the server, by state").Register(registry);
  pm::Family<pm::Gauge>& queue_depth = pm::BuildGauge()
      .Name("volseg_queue_depth").Help("Jobs waiting for a worker").Register(registry);
  pm::Family<pm::Gauge>& queue_capacity = pm::BuildGauge()
      .Name("volseg_queue_capacity").Help("Jobs that may wait (--queue-size)").Register(registry);
  pm::Family<pm::Gauge>& workers = pm::BuildGauge()
      .Name("volseg_workers").Help("Worker threads").Register(registry);
  pm::Family<pm::Gauge>& workers_busy = pm::BuildGauge()
      .Name("volseg_workers_busy").Help("Workers running a job now").Register(registry);
  pm::Family<pm::Gauge>& utilization = pm::BuildGauge()
      .Name("volseg_worker_utilization").Help("Busy workers / workers, now").Register(registry);
  pm::Family<pm::Gauge>& retained = pm::BuildGauge()
      .Name("volseg_retained_bytes").Help("Bytes of finished results kept for fetching").Register(registry);
  pm::Family<pm::Gauge>& streams = pm::BuildGauge()
      .Name("volseg_open_streams").Help("Open streaming calls (gRPC) and event streams (HTTP)").Register(registry);
  pm::Family<pm::Gauge>& ready = pm::BuildGauge()
      .Name("volseg_ready").Help("1 while the server accepts jobs").Register(registry);

  std::mutex render_mutex;
  uint64_t evicted_seen = 0;
};

Metrics::Metrics() : impl_(std::make_unique<Impl>()) {
  // Series that exist from the start, so that rate() sees their first increment.
  for (const char* api : {"grpc", "http"}) {
    impl_->accepted.Add({{"api", api}});
    impl_->received.Add({{"api", api}});
    impl_->sent.Add({{"api", api}});
  }
  for (const char* o : {"succeeded", "failed", "cancelled"}) impl_->finished.Add({{"outcome", o}});
  impl_->busy_seconds.Add({});
  impl_->evicted.Add({});
}

Metrics::~Metrics() = default;

void Metrics::job_accepted(std::string_view api, uint64_t upload_bytes) {
  const pm::Labels l = {{"api", std::string(api)}};
  impl_->accepted.Add(l).Increment();
  impl_->received.Add(l).Increment(static_cast<double>(upload_bytes));
}

void Metrics::request_rejected(std::string_view api, std::string_view reason) {
  impl_->rejected.Add({{"api", std::string(api)}, {"reason", std::string(reason)}}).Increment();
}

void Metrics::bytes_sent(std::string_view api, uint64_t bytes) {
  impl_->sent.Add({{"api", std::string(api)}}).Increment(static_cast<double>(bytes));
}

void Metrics::job_finished(std::string_view outcome, double seconds) {
  const pm::Labels l = {{"outcome", std::string(outcome)}};
  impl_->finished.Add(l).Increment();
  impl_->job.Add(l, kSecondsBuckets).Observe(seconds);
  impl_->busy_seconds.Add({}).Increment(seconds);
}

void Metrics::stage_seconds(std::string_view stage, double seconds) {
  impl_->stage.Add({{"stage", std::string(stage)}}, kSecondsBuckets).Observe(seconds);
}

void Metrics::stage_seconds_from_report(std::string_view report_json) {
  const auto j = nlohmann::json::parse(report_json, nullptr, /*allow_exceptions=*/false);
  if (!j.is_object() || !j.contains("timings_s") || !j["timings_s"].is_object()) return;
  for (const auto& [stage, seconds] : j["timings_s"].items())
    if (stage != "total" && seconds.is_number()) stage_seconds(stage, seconds.get<double>());
}

void Metrics::http_request(std::string_view method, int status) {
  impl_->http.Add({{"method", std::string(method)}, {"status", std::to_string(status)}}).Increment();
}

std::string Metrics::render(const MetricsSample& s) {
  std::lock_guard<std::mutex> lock(impl_->render_mutex);
  Impl& m = *impl_;
  for (size_t i = 0; i < s.jobs_by_state.size(); ++i)
    m.jobs.Add({{"state", kStateLabels[i]}}).Set(static_cast<double>(s.jobs_by_state[i]));
  m.queue_depth.Add({}).Set(static_cast<double>(s.jobs_by_state[0]));
  m.queue_capacity.Add({}).Set(static_cast<double>(s.queue_capacity));
  m.workers.Add({}).Set(static_cast<double>(s.workers));
  m.workers_busy.Add({}).Set(static_cast<double>(s.workers_busy));
  m.utilization.Add({}).Set(s.workers ? static_cast<double>(s.workers_busy) / static_cast<double>(s.workers) : 0.0);
  m.retained.Add({}).Set(static_cast<double>(s.retained_bytes));
  m.streams.Add({{"api", "grpc"}}).Set(static_cast<double>(s.grpc_streams));
  m.streams.Add({{"api", "http"}}).Set(static_cast<double>(s.http_streams));
  m.ready.Add({}).Set(s.ready ? 1 : 0);
  if (s.evicted_total > m.evicted_seen) {
    m.evicted.Add({}).Increment(static_cast<double>(s.evicted_total - m.evicted_seen));
    m.evicted_seen = s.evicted_total;
  }
  return pm::TextSerializer().Serialize(m.registry.Collect());
}

}  // namespace volseg::server
