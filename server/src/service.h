// volseg.v1.Segmentation on gRPC's callback API. Thin by design: each call
// checks auth and limits, converts (convert.h), hands the work to the store
// or the intake executor, and replies; errors go through to_grpc_status().
#pragma once

#include <atomic>

#include "admission.h"
#include "auth.h"
#include "executor.h"
#include "job_store.h"
#include "metrics.h"
#include "volseg/v1/service.grpc.pb.h"

namespace volseg::server {

inline constexpr uint64_t kMaxChunkBytes = uint64_t{1} << 20;  // SubmitJob and FetchParts chunks

struct ServiceLimits {
  AdmissionLimits admission;
  uint32_t max_streams = 64;  // open SubmitJob + WatchJob + FetchParts calls
};

class SegmentationService final : public v1::Segmentation::CallbackService {
 public:
  SegmentationService(JobStore& store, Executor& intake, AuthCheck auth, ServiceLimits limits);

  grpc::ServerReadReactor<v1::SubmitJobRequest>* SubmitJob(grpc::CallbackServerContext* ctx,
                                                           v1::Job* response) override;
  grpc::ServerUnaryReactor* GetJob(grpc::CallbackServerContext* ctx, const v1::GetJobRequest* req,
                                   v1::Job* response) override;
  grpc::ServerUnaryReactor* ListJobs(grpc::CallbackServerContext* ctx,
                                     const v1::ListJobsRequest* req,
                                     v1::ListJobsResponse* response) override;
  grpc::ServerUnaryReactor* CancelJob(grpc::CallbackServerContext* ctx,
                                      const v1::CancelJobRequest* req, v1::Job* response) override;
  grpc::ServerWriteReactor<v1::JobEvent>* WatchJob(grpc::CallbackServerContext* ctx,
                                                   const v1::WatchJobRequest* req) override;
  grpc::ServerWriteReactor<v1::PartChunk>* FetchParts(grpc::CallbackServerContext* ctx,
                                                      const v1::FetchPartsRequest* req) override;

  uint32_t open_streams() const { return streams_.load(); }

  // For the reactors (service.cpp).
  JobStore& store() { return store_; }
  Executor& intake() { return intake_; }
  const ServiceLimits& limits() const { return limits_; }
  // A stream slot, or kStreamLimit / kUnauthenticated; release_stream() in OnDone.
  std::optional<ServiceError> admit_stream(const grpc::CallbackServerContext& ctx);
  void release_stream() { streams_--; }
  // Counters of accepted jobs, bytes and refusals (optional; the server sets it).
  void set_metrics(Metrics* metrics) { metrics_ = metrics; }
  Metrics* metrics() const { return metrics_; }
  // to_grpc_status(e), counted as a refused request.
  grpc::Status reject(const ServiceError& e) const;

 private:
  JobStore& store_;
  Executor& intake_;
  AuthCheck auth_;
  ServiceLimits limits_;
  std::atomic<uint32_t> streams_{0};
  Metrics* metrics_ = nullptr;
};

}  // namespace volseg::server
