#include "convert.h"

#include <google/protobuf/util/time_util.h>

#include <cmath>

#include "part_checksum.h"

namespace volseg::server {
namespace {

using google::protobuf::util::TimeUtil;

void set_time(Clock::time_point t, google::protobuf::Timestamp* out) {
  *out = TimeUtil::NanosecondsToTimestamp(
      std::chrono::duration_cast<std::chrono::nanoseconds>(t.time_since_epoch()).count());
}

Error invalid(std::string message) { return make_error(ErrorCode::kInvalidOption, std::move(message)); }

// Each section of the request's options into the core's, unset fields left
// at the core's defaults, each set one checked.
Status from_validate(const v1::ValidateOptions& v, SegmentOptions& o) {
  if (v.has_max_labels()) {
    if (v.max_labels() == 0) return invalid("validate.max_labels must be at least 1");
    o.validate.max_labels = v.max_labels();
  }
  if (v.has_check_self_intersections())
    o.validate.check_self_intersections = v.check_self_intersections();
  if (v.has_allow_single_label()) o.validate.allow_single_label = v.allow_single_label();
  if (v.has_repair()) o.validate.repair = v.repair();
  return {};
}

Status from_discretize(const v1::DiscretizeOptions& d, SegmentOptions& o) {
  if (d.has_target_tets()) {
    if (d.target_tets() == 0) return invalid("discretize.target_tets must be at least 1");
    o.discretize.target_tets = d.target_tets();
  }
  if (d.has_max_edge_mm()) {
    if (!std::isfinite(d.max_edge_mm()) || d.max_edge_mm() < 0)
      return invalid("discretize.max_edge_mm must be finite and >= 0, got " +
                     std::to_string(d.max_edge_mm()));
    o.discretize.max_edge_mm = d.max_edge_mm();
  }
  if (d.has_radius_edge_ratio()) {
    const double q = d.radius_edge_ratio();
    if (!std::isfinite(q) || q < kMinRadiusEdgeRatio || q > kMaxRadiusEdgeRatio)
      return invalid("discretize.radius_edge_ratio must be finite and in [1.1, 100], got " +
                     std::to_string(d.radius_edge_ratio()));
    o.discretize.radius_edge_ratio = d.radius_edge_ratio();
  }
  return {};
}

Status from_partition(const v1::PartitionOptions& p, SegmentOptions& o) {
  switch (p.proposal()) {
    case v1::PROPOSAL_UNSPECIFIED: break;
    case v1::PROPOSAL_HARMONIC: o.partition.method = ProposalMethod::kHarmonic; break;
    case v1::PROPOSAL_RBF: o.partition.method = ProposalMethod::kRbf; break;
    default: return invalid("partition.proposal " + std::to_string(p.proposal()) + " is unknown");
  }
  if (p.has_rbf_max_points()) {
    if (p.rbf_max_points() == 0) return invalid("partition.rbf_max_points must be at least 1");
    o.partition.rbf_max_control_points = p.rbf_max_points();
  }
  if (p.has_thin_walls()) set_thin_walls(o, p.thin_walls());
  switch (p.interface()) {
    case v1::INTERFACE_UNSPECIFIED: break;
    case v1::INTERFACE_STAIRCASE: o.partition.interface = InterfaceMethod::kStaircase; break;
    case v1::INTERFACE_LEVEL_SET: o.partition.interface = InterfaceMethod::kLevelSet; break;
    default: return invalid("partition.interface " + std::to_string(p.interface()) + " is unknown");
  }
  return {};
}

Status from_smoothing(const v1::SmoothingOptions& sm, SegmentOptions& o) {
  switch (sm.method()) {
    case v1::SMOOTHING_UNSPECIFIED: break;
    case v1::SMOOTHING_DE: o.smooth.method = SmoothMethod::kDifferentialEvolution; break;
    case v1::SMOOTHING_FAIRING: o.smooth.method = SmoothMethod::kFairing; break;
    case v1::SMOOTHING_NONE: o.smoothing = false; break;
    default: return invalid("smoothing.method " + std::to_string(sm.method()) + " is unknown");
  }
  if (sm.has_min_thickness_mm()) {
    if (!std::isfinite(sm.min_thickness_mm()) || sm.min_thickness_mm() < 0)
      return invalid("smoothing.min_thickness_mm must be finite and >= 0, got " +
                     std::to_string(sm.min_thickness_mm()));
    o.smooth.min_thickness_mm = sm.min_thickness_mm();
  }
  return {};
}

Status from_extraction(const v1::ExtractionOptions& ex, SegmentOptions& o) {
  if (ex.has_enabled()) o.extraction = ex.enabled();
  if (ex.has_max_splits()) {
    if (ex.max_splits() > 10'000)
      return invalid("extraction.max_splits must be at most 10000, got " +
                     std::to_string(ex.max_splits()));
    o.extract.max_splits = static_cast<int>(ex.max_splits());
  }
  if (ex.has_min_edge_mm()) {
    if (!std::isfinite(ex.min_edge_mm()) || ex.min_edge_mm() < 0)
      return invalid("extraction.min_edge_mm must be finite and >= 0, got " +
                     std::to_string(ex.min_edge_mm()));
    set_min_edge(o, ex.min_edge_mm());
  }
  if (ex.has_flips()) o.extract.collapse_flips = ex.flips();
  if (ex.has_trim()) o.extract.trim = ex.trim();
  return {};
}

Status from_job(const v1::SegmentOptions& in, SegmentOptions& o) {
  if (in.has_seed()) o.seed = in.seed();
  if (in.has_verify()) o.verify = in.verify();
  if (in.has_clearance_mm()) {
    if (!std::isfinite(in.clearance_mm()) || in.clearance_mm() < 0)
      return invalid("clearance_mm must be finite and >= 0, got " +
                     std::to_string(in.clearance_mm()));
    o.clearance.clearance_mm = in.clearance_mm();
  }
  return {};
}

Result<MeshFormat> part_format(const v1::SegmentOptions& in) {
  switch (in.part_format()) {
    case v1::PART_FORMAT_UNSPECIFIED:
    case v1::PART_FORMAT_STL: return MeshFormat::kStl;
    case v1::PART_FORMAT_PLY: return MeshFormat::kPly;
    case v1::PART_FORMAT_OBJ: return MeshFormat::kObj;
    case v1::PART_FORMAT_3MF: return MeshFormat::k3mf;
    case v1::PART_FORMAT_DRACO: return MeshFormat::kDraco;
    case v1::PART_FORMAT_OFF: return MeshFormat::kOff;
    default: return invalid("part_format " + std::to_string(in.part_format()) + " is unknown");
  }
}

}  // namespace

Expected<CoreOptions> to_core(const v1::SegmentOptions& in) {
  CoreOptions out;
  SegmentOptions& o = out.options;
  Status s;
  if (s.ok() && in.has_validate()) s = from_validate(in.validate(), o);
  if (s.ok() && in.has_discretize()) s = from_discretize(in.discretize(), o);
  if (s.ok() && in.has_partition()) s = from_partition(in.partition(), o);
  if (s.ok() && in.has_smoothing()) s = from_smoothing(in.smoothing(), o);
  if (s.ok() && in.has_extraction()) s = from_extraction(in.extraction(), o);
  if (s.ok()) s = from_job(in, o);
  if (!s.ok()) return service_error(s.error());
  auto format = part_format(in);
  if (!format) return service_error(format.error());
  out.part_format = format.value();
  return out;
}

v1::JobState to_proto(JobState s) {
  switch (s) {
    case JobState::kQueued: return v1::QUEUED;
    case JobState::kRunning: return v1::RUNNING;
    case JobState::kSucceeded: return v1::SUCCEEDED;
    case JobState::kFailed: return v1::FAILED;
    case JobState::kCancelled: return v1::CANCELLED;
  }
  return v1::JOB_STATE_UNSPECIFIED;
}

std::optional<JobState> from_proto(v1::JobState s) {
  switch (s) {
    case v1::QUEUED: return JobState::kQueued;
    case v1::RUNNING: return JobState::kRunning;
    case v1::SUCCEEDED: return JobState::kSucceeded;
    case v1::FAILED: return JobState::kFailed;
    case v1::CANCELLED: return JobState::kCancelled;
    default: return std::nullopt;
  }
}

void to_proto(const ServiceError& e, v1::JobError* out) {
  out->set_grpc_code(grpc_code_number(e));
  out->set_code(e.code_name());
  out->set_message(e.message);
}

void to_proto(const PartData& p, v1::PartInfo* out) {
  out->set_index(p.index);
  out->set_label(p.label);
  out->set_label_name(p.label_name);
  out->set_color(p.color);
  out->set_file_name(p.file_name);
  out->set_vertices(p.vertices);
  out->set_faces(p.faces);
  out->set_volume_mm3(p.volume_mm3);
  out->set_draco_bytes(p.draco.size());
  out->set_sha256(std::string(proto::as_bytes(p.sha256)));
}

void to_proto(const JobResult& r, v1::JobResult* out) {
  out->set_report_json(r.report_json);
  for (const auto& p : r.parts) to_proto(p, out->add_parts());
  out->set_tets(r.tets);
  out->set_verified(r.verified);
  out->set_verify_message(r.verify_message);
  for (const auto& w : r.warnings) out->add_warnings(w);
  out->set_pipeline_seconds(r.pipeline_seconds);
}

void to_proto(const JobSnapshot& s, bool with_result, v1::Job* out) {
  out->set_id(s.id);
  out->set_state(to_proto(s.state));
  out->set_client_label(s.spec.client_label);
  out->set_idempotency_key(s.spec.idempotency_key);
  out->set_input_name(s.spec.input_name);
  out->mutable_options()->ParseFromString(s.spec.options_wire);
  out->set_input_bytes(s.spec.input_bytes);
  out->set_input_faces(s.spec.input_faces);
  out->set_stage(s.stage);
  out->set_progress(s.progress);
  out->set_cancel_requested(s.cancel_requested);
  set_time(s.create_time, out->mutable_create_time());
  if (s.start_time != Clock::time_point{}) set_time(s.start_time, out->mutable_start_time());
  if (s.end_time != Clock::time_point{}) set_time(s.end_time, out->mutable_end_time());
  if (s.error) to_proto(*s.error, out->mutable_error());
  if (with_result && s.result) to_proto(*s.result, out->mutable_result());
  out->set_queue_position(s.state == JobState::kQueued ? s.queue_position : 0);
}

void to_event(const JobSnapshot& s, const Transition* t, bool with_result, v1::JobEvent* out) {
  out->set_job_id(s.id);
  const JobState state = t ? t->state : s.state;
  out->set_state(to_proto(state));
  // A watcher that wakes late gets older transitions too: their own stage, not today's.
  if (state == JobState::kQueued) {
    out->set_stage("queued");
    out->set_progress(0);
  } else if (state == JobState::kRunning && t && t != &s.transitions.back()) {
    out->set_stage("starting");
    out->set_progress(0);
  } else {
    out->set_stage(s.stage);
    out->set_progress(s.progress);
  }
  if (t) {
    out->set_message(t->message);
    set_time(t->time, out->mutable_time());
  } else {
    out->set_message(state == JobState::kQueued ? "queued at position " + std::to_string(s.queue_position)
                                                : "stage " + s.stage);
    set_time(Clock::now(), out->mutable_time());
  }
  if (is_final(state) && s.error) to_proto(*s.error, out->mutable_error());
  if (with_result && state == JobState::kSucceeded && s.result) to_proto(*s.result, out->mutable_result());
}

void to_chunk(const PartData& p, uint64_t offset, uint64_t size, v1::PartChunk* out) {
  out->set_part_index(p.index);
  out->set_label(p.label);
  out->set_offset(offset);
  out->set_data(p.draco.data() + offset, size);
  out->set_part_bytes(p.draco.size());
  out->set_sha256(std::string(proto::as_bytes(p.sha256)));
  out->set_last(offset + size == p.draco.size());
}

}  // namespace volseg::server
