// The service's job model in plain C++ (no gRPC, no protobuf): what a job
// asks for, what it produced, and a consistent snapshot of its state.
// convert.cpp turns these into volseg.v1 messages.
#pragma once

#include <array>
#include <chrono>
#include <cstdint>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "errors.h"
#include "volseg/io.h"
#include "volseg/mesh.h"
#include "volseg/pipeline.h"

namespace volseg::server {

using Clock = std::chrono::system_clock;

enum class JobState { kQueued, kRunning, kSucceeded, kFailed, kCancelled };

const char* job_state_name(JobState state);  // "QUEUED", ...
inline bool is_final(JobState s) {
  return s == JobState::kSucceeded || s == JobState::kFailed || s == JobState::kCancelled;
}

// What SubmitJob accepted.
struct JobSpec {
  std::string idempotency_key;                  // "" when none
  std::string client_label;
  std::string input_name;                       // report.json input.file
  std::string options_wire;                     // the request's options, serialized (echoed back, compared for idempotency)
  SegmentOptions options;                       // the same, converted for the core
  MeshFormat part_format = MeshFormat::kStl;    // names the part files in the report
  uint64_t input_bytes = 0;                     // Draco upload size
  uint64_t input_faces = 0;
  std::shared_ptr<const AttributedMesh> input;  // decoded upload; released once the job ends
};

// One finished part: its Draco bytes and what the client needs to name and check them.
struct PartData {
  uint32_t index = 0, label = 0;
  std::string label_name, color, file_name;
  uint64_t vertices = 0, faces = 0;
  double volume_mm3 = 0;
  std::string draco;                  // float32 positions, not quantized
  std::array<uint8_t, 32> sha256{};   // of draco
};

struct JobResult {
  std::string report_json;  // report.json's text
  std::vector<PartData> parts;
  uint64_t tets = 0;
  bool verified = false;
  std::string verify_message;
  std::vector<std::string> warnings;
  double pipeline_seconds = 0;

  uint64_t retained_bytes() const;  // what the result costs the retention budget
};

// A state change, kept so that a watcher that wakes late still sees every one.
struct Transition {
  JobState state = JobState::kQueued;
  Clock::time_point time{};
  std::string message;
  uint64_t version = 0;  // the job's version after this change (SSE event ids)
};

// A consistent copy of one job, taken under the store's lock.
struct JobSnapshot {
  std::string id;
  uint64_t seq = 0;  // creation order
  JobState state = JobState::kQueued;
  JobSpec spec;      // spec.input is not copied into snapshots
  std::string stage;
  double progress = 0;
  bool cancel_requested = false;
  Clock::time_point create_time{}, start_time{}, end_time{};
  std::optional<ServiceError> error;         // FAILED, CANCELLED
  std::shared_ptr<const JobResult> result;   // SUCCEEDED (immutable, shared with FetchParts)
  std::vector<Transition> transitions;       // every state change so far, oldest first
  uint32_t queue_position = 0;               // QUEUED: jobs ahead
  uint64_t version = 0;                      // increments on every change
};

}  // namespace volseg::server
