// What a worker does with a claimed job: the core pipeline, then each part
// encoded as Draco with its checksum, and the report. No gRPC here.
#pragma once

#include <functional>

#include "job_store.h"

namespace volseg::server {

// The function a worker runs; replaceable so that a deployment can wrap it.
using JobRunner = std::function<JobOutcome(const JobSpec& spec, Context& ctx)>;

// segment() + part encoding + report_json(). Part bytes are Draco with float32
// positions, not quantized: the client gets the coordinates every float32
// writer (STL, 3MF, Draco) would store from the server's doubles.
JobOutcome run_segmentation_job(const JobSpec& spec, Context& ctx);

}  // namespace volseg::server
