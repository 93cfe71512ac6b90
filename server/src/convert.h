// Every conversion between volseg.v1 messages and the core/service types.
#pragma once

#include "errors.h"
#include "job.h"
#include "volseg/v1/service.pb.h"

namespace volseg::server {

struct CoreOptions {
  SegmentOptions options;
  MeshFormat part_format = MeshFormat::kStl;
};

// Unset fields keep the core's defaults. kInvalidOption for out-of-range values.
Expected<CoreOptions> to_core(const v1::SegmentOptions& in);

v1::JobState to_proto(JobState s);
// JOB_STATE_UNSPECIFIED and unknown numbers: nullopt.
std::optional<JobState> from_proto(v1::JobState s);

void to_proto(const ServiceError& e, v1::JobError* out);
void to_proto(const PartData& p, v1::PartInfo* out);
void to_proto(const JobResult& r, v1::JobResult* out);
// with_result: GetJob and the final WatchJob event; ListJobs leaves it out.
void to_proto(const JobSnapshot& s, bool with_result, v1::Job* out);
// The event for `transition` of s (the latest one: s's current stage/progress too).
void to_event(const JobSnapshot& s, const Transition* transition, bool with_result,
              v1::JobEvent* out);

// Bytes [offset, offset + size) of part p as one chunk.
void to_chunk(const PartData& p, uint64_t offset, uint64_t size, v1::PartChunk* out);

}  // namespace volseg::server
