// volseg.v1.Segmentation on gRPC's callback API, a thin transport over the job
// API (job_api.h): each call checks auth, its stream slot and the stream's
// framing, converts (convert.h), calls the API and replies; errors go through
// to_grpc_status().
#pragma once

#include <atomic>

#include "admission.h"
#include "auth.h"
#include "job_api.h"
#include "metrics.h"
#include "volseg/v1/service.grpc.pb.h"

namespace volseg::server {

struct ServiceLimits {
  AdmissionLimits admission;
  uint32_t max_streams = 64;  // open SubmitJob + WatchJob + FetchParts calls
};

class SegmentationService final : public v1::Segmentation::CallbackService {
 public:
  SegmentationService(JobApi& api, AuthCheck auth, ServiceLimits limits);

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
  JobApi& api() { return api_; }
  // A stream slot, or kStreamLimit / kUnauthenticated; release_stream() in OnDone.
  std::optional<ServiceError> admit_stream(const grpc::CallbackServerContext& ctx);
  void release_stream() { streams_--; }
  // Counters of refusals and part bytes sent (optional; the server sets it). The job
  // API counts accepted jobs.
  void set_metrics(Metrics* metrics) { metrics_ = metrics; }
  Metrics* metrics() const { return metrics_; }
  // to_grpc_status(e), counted as a refused request.
  grpc::Status reject(const ServiceError& e) const;

 private:
  template <class F>
  grpc::ServerUnaryReactor* unary(grpc::CallbackServerContext* ctx, F call);

  JobApi& api_;
  AuthCheck auth_;
  ServiceLimits limits_;
  std::atomic<uint32_t> streams_{0};
  Metrics* metrics_ = nullptr;
};

}  // namespace volseg::server
