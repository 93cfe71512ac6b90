#include "volseg/pipeline.h"

#include <sys/resource.h>

#include <algorithm>
#include <chrono>
#include <type_traits>

namespace volseg {
namespace {

// User + system CPU seconds of this process (every thread) or of its
// children that have ended and been waited for (TetGen, discretize.h).
double cpu_seconds(int who) {
  struct rusage r{};
  if (getrusage(who, &r) != 0) return 0;
  auto s = [](const timeval& t) { return static_cast<double>(t.tv_sec) + 1e-6 * static_cast<double>(t.tv_usec); };
  return s(r.ru_utime) + s(r.ru_stime);
}

class Stopwatch {
 public:
  Stopwatch()
      : start_(std::chrono::steady_clock::now()),
        cpu_(cpu_seconds(RUSAGE_SELF)),
        child_cpu_(cpu_seconds(RUSAGE_CHILDREN)) {}
  double seconds() const {
    return std::chrono::duration<double>(std::chrono::steady_clock::now() - start_).count();
  }
  StageTiming timing(const char* stage) const {
    return {stage, seconds(), cpu_seconds(RUSAGE_SELF) - cpu_, cpu_seconds(RUSAGE_CHILDREN) - child_cpu_};
  }

 private:
  std::chrono::steady_clock::time_point start_;
  double cpu_, child_cpu_;
};

}  // namespace

double delivered_volume_mm3(const Segmentation& seg) {
  return seg.clearance.applied ? seg.clearance.volume_after_mm3 : seg.validation.volume_mm3;
}

DeliveryCheck check_delivered_files(const std::vector<std::filesystem::path>& files, const Segmentation& seg,
                                    DeliveryOptions options) {
  options.input = &seg.input.mesh;
  return check_delivered_files(files, seg.parts.parts, delivered_volume_mm3(seg), options);
}

DeliveryCheck check_delivered_bytes(const std::vector<std::string_view>& bytes, const std::vector<std::string>& names,
                                    MeshFormat format, const Segmentation& seg, DeliveryOptions options) {
  options.input = &seg.input.mesh;
  return check_delivered_bytes(bytes, names, format, seg.parts.parts, delivered_volume_mm3(seg), options);
}

double peak_rss_mb() {
  // TetGen runs in a child process (discretize.h): its peak counts too.
  struct rusage self{}, children{};
  if (getrusage(RUSAGE_SELF, &self) != 0) return 0;
  if (getrusage(RUSAGE_CHILDREN, &children) != 0) children.ru_maxrss = 0;
  return std::max(self.ru_maxrss, children.ru_maxrss) / 1024.0;  // Linux reports KiB
}

void set_thin_walls(SegmentOptions& options, bool on) {
  options.partition.min_thickness_mm = on ? 1.0 : 0.0;  // positive: follows smooth's
}

void set_min_edge(SegmentOptions& options, double mm) {
  options.extract.collapse_min_edge_mm = mm;
  if (mm == 0) options.extract.collapse_min_edge_rel = options.extract.collapse_min_angle_deg = 0;
}

namespace {

// One job's stages in order, each a step that fills `seg` and stops the job
// with an error value; every stage's wall and CPU time is recorded.
class PipelineRun {
 public:
  PipelineRun(const SegmentOptions& options, Context& ctx) : o_(options), ctx_(ctx) {
    topts_ = o_.thickness;
    topts_.min_thickness_mm = o_.smooth.min_thickness_mm;
  }
  Segmentation seg;

 private:
  // fn(), its wall and CPU time recorded as `stage` (defined before its
  // uses: its return type is deduced).
  template <class F>
  auto timed(const char* stage, F&& fn) {
    Stopwatch sw;
    if constexpr (std::is_void_v<decltype(fn())>) {
      fn();
      seg.timings.push_back(sw.timing(stage));
    } else {
      auto result = fn();
      seg.timings.push_back(sw.timing(stage));
      return result;
    }
  }

 public:
  // Validation: every problem is an input error; the first one is returned.
  Status validate_input(AttributedMesh input) {
    ValidationResult validated = timed("validate", [&] { return validate(std::move(input), o_.validate, ctx_); });
    if (auto st = ctx_.check(); !st) return st;
    if (!validated.report.ok()) return validated.report.first_error();
    seg.input = std::move(validated.mesh);
    seg.validation = std::move(validated.report);
    for (const auto& w : seg.validation.warnings) seg.warnings.push_back(w);
    auto regions = find_regions(seg.input.mesh);
    if (!regions) return regions.error();
    seg.regions = std::move(regions.value());
    region_label_.resize(seg.regions.regions.size());
    for (size_t r = 0; r < region_label_.size(); ++r) region_label_[r] = seg.regions.regions[r].label;
    return Status::Ok();
  }

  // Stage 1 (§3.1).
  Status tetrahedralize() {
    auto disc = timed("tetrahedralize", [&] { return discretize(seg.input.mesh, o_.discretize, ctx_); });
    if (!disc) return disc.error();
    seg.discretize = disc->stats;
    seg.tet_mesh = std::move(disc->tets);
    return Status::Ok();
  }

  // Stage 2 (§3.2), which may refine boundary tets in place to make every
  // part valid, and the parts it gives.
  Status partition_into_parts() {
    TetMesh& tets = seg.tet_mesh;
    auto part = timed("partition", [&] {
      PartitionOptions popts = o_.partition;
      // The thickness step makes what §3.3 keeps (0 in options.partition: off).
      if (popts.min_thickness_mm > 0) popts.min_thickness_mm = o_.smooth.min_thickness_mm;
      popts.neighbors_mutual = true;  // discretize() checked them
      return partition(tets, seg.input, seg.regions, popts, ctx_);
    });
    if (!part) return part.error();
    seg.partition = part->stats;
    seg.tet_region = std::move(part->tet_region);
    seg.tets = tets.num_tets();
    auto parts = timed("parts", [&] { return extract_parts(tets, seg.tet_region, region_label_, ctx_); });
    if (!parts) return parts.error();
    seg.parts = std::move(parts.value());
    return Status::Ok();
  }

  // Stage 3 (§3.3), with the wall thickness measured before it (Fig. 20; the
  // after figure is measured once, on the delivered parts, after stage 4).
  Status smooth() {
    auto before = timed("thickness", [&] { return measure_thickness(seg.parts, topts_, ctx_); });
    if (!before) return before.error();
    seg.thickness_before = std::move(before.value());
    if (!o_.smoothing) return Status::Ok();
    SmoothOptions sopts = o_.smooth;
    // A level-set interface starts without a staircase and has 2-3x the free
    // vertices: its DE stops at a looser relative improvement and runs fewer
    // generations per iteration (method.md "Smooth interfaces": the same area
    // and folds within 0.5 % and 0.1 points, a sixth of the evaluations).
    if (o_.partition.interface == InterfaceMethod::kLevelSet) {
      sopts.delta = std::max(sopts.delta, o_.level_set_smooth_delta);
      if (o_.level_set_smooth_generations > 0)
        sopts.generations = std::min(sopts.generations, o_.level_set_smooth_generations);
    }
    sopts.seed = o_.seed;
    auto smoothed =
        timed("smooth", [&] { return smooth_interfaces(seg.tet_mesh, seg.parts, seg.input.mesh, sopts, ctx_); });
    if (!smoothed) return smoothed.error();
    if (auto st = update_positions(seg.parts, smoothed->positions); !st) return st;
    seg.tet_mesh.positions = std::move(smoothed->positions);
    seg.smoothing = std::move(smoothed->stats);
    return Status::Ok();
  }

  // Stage 4 (§3.4). Cuts keep the smoothed positions: they interpolate on
  // the tet mesh's positions, which smoothing already replaced, and rebuild
  // seg.parts. Then the walls as delivered: after smoothing and stage 4
  // (whose splits, carving and short-edge collapse change parts even when
  // nothing is split), measured once.
  Status extract() {
    if (o_.extraction) {
      auto plan = timed("extract", [&] {
        return refine_extraction(seg.tet_mesh, seg.tet_region, region_label_, seg.parts, o_.extract, ctx_);
      });
      if (!plan) return plan.error();
      seg.extraction = std::move(plan.value());
      seg.tets = seg.tet_mesh.num_tets();
    }
    if (!o_.smoothing && !o_.extraction) {
      seg.thickness_after = seg.thickness_before;
      return Status::Ok();
    }
    auto after = timed("thickness", [&] { return measure_thickness(seg.parts, topts_, ctx_); });
    if (!after) return after.error();
    seg.thickness_after = std::move(after.value());
    return Status::Ok();
  }

  // The check of the parts, the outer faces' flips, the fit clearance.
  Status finish() {
    if (o_.verify)
      timed("verify", [&] { seg.check = check_partset(seg.parts, seg.tet_mesh, seg.input.mesh, o_.verify_options); });
    // After the check, which compares the part faces with the tet mesh's
    // boundary faces: the splits and flips change the part meshes only
    // (outer_flips.h).
    if (o_.outer_flips) timed("outer_flips", [&] { seg.outer_flips = flip_outer_faces(seg.parts); });
    // Fit clearance on the part surfaces (clearance.h): the checks above saw
    // the exact parts, apply_clearance checks the shrunk ones and the plan.
    if (o_.clearance.clearance_mm != 0) {
      auto cleared = timed("clearance", [&] {
        return apply_clearance(seg.parts, o_.extraction ? &seg.extraction : nullptr, o_.clearance, ctx_);
      });
      if (!cleared) return cleared.error();
      seg.clearance = std::move(cleared.value());
      if (seg.clearance.plan_checked && !seg.clearance.plan_verified)
        seg.warnings.push_back("assembly plan not verified with the clearance: " + seg.clearance.plan_message);
    }
    for (const auto& w : ctx_.warnings()) seg.warnings.push_back(w);
    return Status::Ok();
  }

 private:
  const SegmentOptions& o_;
  Context& ctx_;
  ThicknessOptions topts_;
  std::vector<uint32_t> region_label_;
};

}  // namespace

Result<Segmentation> segment(AttributedMesh input, const SegmentOptions& options, Context& ctx) {
  Stopwatch total;
  PipelineRun run(options, ctx);
  if (Status s = run.validate_input(std::move(input)); !s) return s.error();
  for (Status (PipelineRun::*stage)() : {&PipelineRun::tetrahedralize, &PipelineRun::partition_into_parts,
                                         &PipelineRun::smooth, &PipelineRun::extract, &PipelineRun::finish})
    if (Status s = (run.*stage)(); !s) return s.error();
  run.seg.total_seconds = total.seconds();
  return std::move(run.seg);
}

}  // namespace volseg
