#include "tetrahedralize/tetgen_attempts.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <string>
#include <utility>

#include "tetrahedralize/interior_points.h"
#include "tetrahedralize/surface_features.h"
#include "tetrahedralize/tetgen_plan.h"

namespace volseg::tetra {
namespace {

using Clock = std::chrono::steady_clock;

// TetGen's speed on one core (tets per second; measured 25k..80k), for
// pseudo-progress and the automatic timeout.
constexpr double kTetsPerSecond = 50'000;
// Refining a kept mesh (refine_kept): at most this many steps, each bound at
// least kRefineStepMin of the one before (a count cannot be taken back), and
// none after a step whose count answered the bound by a log-log slope under
// kRefineMinSlope (a bulk answers with 1).
constexpr int kRefineSteps = 3;
// ... aimed at this many tets per tet asked: the growth that follows only
// adds, x1.00-1.52 over the benchmark runs, and on the kept KiCad rows
// filled with points (fill_kept) x1.00 the crystal, x1.26 the DIP socket,
// x1.26 or x1.49 the LQFP (8 or 16 of stage 4's splits, at aims of 0.80
// and 0.85) and x1.79-2.2 the DIP switch (16 splits). 0.82 keeps the
// delivered count within the target +-25 % for any growth from 0.91 to
// 1.52; no aim that keeps the crystal in takes the DIP switch in too.
constexpr double kRefineAim = 0.82;
constexpr double kRefineStepMin = 0.125;
constexpr double kRefineMinSlope = 0.2;
// Tets TetGen adds per point inserted into a kept mesh (fill_kept, -ri):
// 6.04 on the KiCad LQFP, 6.19 on the crystal, 6.35-6.37 on the DIP switch,
// 6.39-6.41 on the DIP socket (300k tets asked, radius-edge 2.0, 31k-41k
// points); 6.1 on the pin plate test fixture (3,700 points).
constexpr double kTetsPerPoint = 6.2;
// A kept mesh is filled only when the points would add at least this
// fraction of its count: fewer are left to refine_kept's bound.
constexpr double kFillMinGain = 0.25;

struct Attempt {
  Boundary boundary = Boundary::kRefine;
  double max_volume = 0;  // 0: no -a
};

// -p PLC, -q radius-edge bound, -a max volume (near-uniform tets), -Y keeps
// the input triangles whole (no Steiner points on the surface); -J keeps
// unused input vertices so the first #V output vertices are the input's; -n
// neighbours, -z zero-based, -Q quiet. Without -Y the extra boundary vertices
// lie on the input facets, so labels still map.
// refine: -r, TetGen refines a mesh it made (tetgen_runner.h refine_from)
// instead of the surface's PLC (-p), by the volume bound only: that mesh
// already meets -q, and -q on a mesh without its PLC does not know the
// input's sharp features (the KiCad socket, kept, -rq at a bound of 0.0136:
// 3.2 GB and still refining after 8 minutes, where -ra gives 0.3M tets).
std::string switches_for(const Attempt& a, double ratio, bool refine = false) {
  char s[96];
  char bound[40] = "";
  char quality[24] = "";
  if (a.max_volume > 0) std::snprintf(bound, sizeof bound, "a%.6e", a.max_volume);
  if (!refine) std::snprintf(quality, sizeof quality, "q%.4f", ratio);
  std::snprintf(s, sizeof s, "%s%s%sJnzQ%s", refine ? "r" : "p", quality, bound,
                a.boundary == Boundary::kKeep ? "Y" : "");
  return s;
}

size_t tets_of(const detail::TetgenOutput& out) { return out.tets.size() / 4; }

double seconds_since(Clock::time_point t0) {
  return std::chrono::duration<double>(Clock::now() - t0).count();
}

class Planner {
 public:
  Planner(const TriMesh& surface, const DiscretizeOptions& o, Context& ctx, DiscretizeStats& stats)
      : surface_(surface), o_(o), ctx_(ctx), stats_(stats), f_(measure_surface(surface)) {
    // max_edge_mm asks for tets of about that edge: as many as regular tets
    // of that edge, e^3 / (6 sqrt 2), would need to fill the volume. A target
    // count is what the job delivers, so TetGen aims below it by the growth
    // of the splits that follow.
    asked_ = o.max_edge_mm > 0 ? f_.volume_mm3 * 6 * std::sqrt(2.0) / std::pow(o.max_edge_mm, 3)
                               : static_cast<double>(o.target_tets);
    wanted_ = o.max_edge_mm > 0 ? asked_ : asked_ / kSplitGrowth;
    automatic_ = o.timeout_s == 0;
  }

  Result<detail::TetgenOutput> run() {
    const double a_refine = max_volume_for(Boundary::kRefine, f_, wanted_, o_.radius_edge_ratio);
    if (!(a_refine > 0) || !std::isfinite(a_refine))
      return make_error(ErrorCode::kInvalidOption, "the tet size works out to a max volume of " +
                                                       std::to_string(a_refine) + " mm^3");
    BoundaryChoice choice = decide(tet_edge_for(a_refine));
    stats_.tetgen_boundary = choice.race ? "race" : boundary_name(choice.boundary);
    stats_.tetgen_choice_reason = choice.reason;
    Attempt first{choice.boundary, volume_for(choice.boundary)};
    Attempt other{choice.boundary == Boundary::kKeep ? Boundary::kRefine : Boundary::kKeep, 0};
    other.max_volume = volume_for(other.boundary);

    Result<detail::TetgenOutput> out =
        choice.race && o_.isolate && automatic_ ? race(first, other) : sequence(first, other);
    if (!out.ok()) return out;
    // The model's count for the attempt that made this mesh (the race's winner).
    stats_.predicted_tets = static_cast<uint64_t>(
        predicted_tets(last_.boundary, f_, last_.max_volume, o_.radius_edge_ratio));
    if (o_.max_edge_mm == 0 && automatic_)
      recalibrate(out);
    else
      stats_.count_reason = o_.max_edge_mm > 0 ? "no rerun: max_edge_mm sets the size"
                                               : "no rerun: timeout_s is set (no automatic retries)";
    warn_about_count(tets_of(*out));
    return out;
  }

 private:
  BoundaryChoice decide(double tet_edge) {
    if (o_.boundary == TetgenBoundary::kAuto) return choose_boundary(f_, tet_edge);
    BoundaryChoice c;
    c.boundary = o_.boundary == TetgenBoundary::kKeep ? Boundary::kKeep : Boundary::kRefine;
    c.reason = std::string("set by the options (discretize.boundary = ") + boundary_name(c.boundary) + ")";
    return c;
  }

  double volume_for(Boundary b) const {
    return max_volume_for(b, f_, wanted_, o_.radius_edge_ratio);
  }

  detail::TetgenRequest request(const Attempt& a) const {
    detail::TetgenRequest req;
    req.switches = switches_for(a, o_.radius_edge_ratio);
    req.isolate = o_.isolate;
    const double expected_tets =
        std::max(predicted_tets(a.boundary, f_, a.max_volume, o_.radius_edge_ratio), wanted_);
    req.expected_seconds = std::max(0.2, expected_tets / kTetsPerSecond);
    req.timeout_s = o_.timeout_s > 0 ? o_.timeout_s
                    : automatic_     ? 15 + 10 * req.expected_seconds
                                     : 0;
    req.timeout_on_cpu = automatic_;  // an explicit timeout_s is wall time
    return req;
  }

  void record(const Attempt& a, const detail::TetgenRequest& req) {
    stats_.max_volume_mm3 = a.max_volume;
    stats_.tetgen_switches = req.switches;
  }

  // One attempt, then (automatic timeout only) the other switches after a
  // hang, an abort or a crash: -Y avoids the boundary refinement where
  // TetGen's aborts (checkfac4split) and most hangs happen.
  Result<detail::TetgenOutput> sequence(const Attempt& first, const Attempt& other) {
    const Attempt attempts[2] = {first, other};
    const int n = o_.isolate && automatic_ ? 2 : 1;
    Result<detail::TetgenOutput> raw = make_error(ErrorCode::kInternal, "TetGen did not run");
    for (int i = 0; i < n; ++i) {
      const detail::TetgenRequest req = request(attempts[i]);
      const auto t0 = Clock::now();
      raw = detail::run_tetgen_raw(surface_, req, ctx_);
      ++stats_.tetgen_attempts;
      record(attempts[i], req);
      last_ = attempts[i];
      if (raw.ok() || !automatic_ || !detail::retry_may_help(raw.error())) break;
      stats_.discarded_seconds += seconds_since(t0);
      ctx_.warn("discretize: " + raw.error().message + " with -" + req.switches +
                (i + 1 < n ? std::string("; retrying with -") + switches_for(attempts[i + 1], o_.radius_edge_ratio)
                           : std::string()));
    }
    return raw;
  }

  // Both at once; the first output wins (its count is corrected after, by
  // the rerun, which for -Y costs little): waiting for a better count from
  // the other would wait for the very hang the race is there to avoid.
  Result<detail::TetgenOutput> race(const Attempt& first, const Attempt& other) {
    const detail::TetgenRequest reqs[2] = {request(first), request(other)};
    auto good = [](const detail::TetgenOutput&) { return true; };
    detail::RaceOutcome r = detail::run_tetgen_race(surface_, reqs[0], reqs[1], good, ctx_);
    stats_.tetgen_attempts += 2;
    if (r.winner < 0) return std::move(r.output);
    const Attempt& won = r.winner == 0 ? first : other;
    record(won, reqs[r.winner]);
    last_ = won;
    stats_.race_loser_seconds = r.seconds[1 - r.winner];
    stats_.tetgen_boundary = std::string("race: ") + boundary_name(won.boundary) + " won";
    const std::string& why = r.loser_error[1 - r.winner];
    ctx_.warn("discretize: -q and -Y raced; -" + reqs[r.winner].switches + " won after " +
              std::to_string(r.seconds[r.winner]) + " s, -" + reqs[1 - r.winner].switches +
              (why.empty() ? std::string(" finished too") : " " + why) + " after " +
              std::to_string(r.seconds[1 - r.winner]) + " s");
    return std::move(r.output);
  }

  // Whether TetGen's own count is outside the target's range (kRerunOver,
  // kRerunUnder: wanted_ is the target over the growth).
  bool needs_rerun(double tets) const { return count_needs_rerun(tets, wanted_); }

  // A count outside the target's range means the model missed this input:
  // a kept mesh that is too small is refined (refine_kept); otherwise one
  // more run with the bound the measured count implies (same switches
  // otherwise); the first output is kept if that one fails.
  void recalibrate(Result<detail::TetgenOutput>& out) {
    const double n1 = static_cast<double>(tets_of(*out));
    stats_.count_reason = band_summary(n1);
    if (!needs_rerun(n1)) {
      stats_.count_reason += ": inside, kept as it is (no rerun)";
      return;
    }
    if (last_.boundary == Boundary::kKeep && n1 < kRerunUnder * wanted_) {
      stats_.count_reason += ": below, so the kept mesh is refined in place (see interior_points_reason)";
      fill_kept(out);
      if (needs_rerun(static_cast<double>(tets_of(*out)))) refine_kept(out);
      return;
    }
    const Attempt a1 = last_;
    Attempt a2 = a1;
    a2.max_volume = recalibrated_max_volume(a1.boundary, f_, a1.max_volume, n1, wanted_,
                                            o_.radius_edge_ratio);
    if (a2.max_volume == a1.max_volume ||
        (a1.max_volume > 0 && a2.max_volume > 0 &&
         std::abs(a2.max_volume / a1.max_volume - 1) < 0.05)) {
      // Nothing to gain (e.g. the kept surface alone gives more than asked).
      stats_.count_reason += ": outside, but the bound it implies is within 5 % of this one: kept";
      return;
    }
    const detail::TetgenRequest req = request(a2);
    const auto t0 = Clock::now();
    auto again = detail::run_tetgen_raw(surface_, req, ctx_);
    ++stats_.tetgen_attempts;
    if (!again.ok()) {
      stats_.discarded_seconds += seconds_since(t0);
      ctx_.warn("discretize: the rerun for the asked size failed (" + again.error().message +
                "); keeping the first mesh");
      stats_.count_reason += ": outside; the rerun with -" + req.switches + " failed (" +
                             again.error().message + "), so the first mesh is kept";
      return;
    }
    stats_.discarded_seconds += out->seconds;
    stats_.recalibrated = true;
    stats_.count_reason += ": outside, rerun from the surface with -" + req.switches + ": " +
                           std::to_string(tets_of(*again)) + " tets (the first run thrown away)";
    ctx_.warn("discretize: -" + switches_for(a1, o_.radius_edge_ratio) + " made " +
              std::to_string(static_cast<uint64_t>(n1)) + " tets for about " +
              std::to_string(static_cast<uint64_t>(wanted_)) + " wanted; rerun with -" +
              req.switches + ": " + std::to_string(tets_of(*again)) + " tets");
    record(a2, req);
    last_ = a2;
    out = std::move(again);
  }

  // TetGen's first count against the prediction and the band kept without
  // a rerun, for report.json (tetgen_choice.count_reason).
  std::string band_summary(double n) const {
    char buf[256];
    std::snprintf(buf, sizeof buf,
                  "TetGen made %llu tets, %.2fx the %llu predicted; the band kept without a rerun "
                  "is %llu-%llu (the target %llu +-%.0f %% over the growth x%.2g)",
                  static_cast<unsigned long long>(n),
                  n / std::max(1.0, static_cast<double>(stats_.predicted_tets)),
                  static_cast<unsigned long long>(stats_.predicted_tets),
                  static_cast<unsigned long long>(std::llround(kRerunUnder * wanted_)),
                  static_cast<unsigned long long>(std::llround(kRerunOver * wanted_)),
                  static_cast<unsigned long long>(asked_), 100 * kCountTolerance, kSplitGrowth);
    return buf;
  }

  // The bound for the next refinement of a kept mesh that gave n tets with
  // bound a: a x n / aim, as if the count went as 1 / a (a bulk does; the
  // slope measured on the KiCad models rises from 0.7-0.9 towards 1 as the
  // bulk grows, so this errs on the side of too few, which the next step can
  // still add to, where too many cannot be taken back), at most
  // kRefineStepMin smaller. The aim is kRefineAim x the target.
  double next_bound(double a, double n) const {
    const double aim = kRefineAim * asked_;
    if (!(a > 0))
      return recalibrated_max_volume(Boundary::kKeep, f_, a, n, aim, o_.radius_edge_ratio);
    return std::max(a * n / aim, kRefineStepMin * a);
  }

  // A kept (-Y) mesh with too few tets: the CAD surfaces, whose coarse kept
  // faces reject the points that would encroach on them, give 9-17 % of the
  // model's count. TetGen refines that mesh (-r) with a smaller bound
  // instead of starting over, so nothing is thrown away, up to kRefineSteps
  // times while the count is below the target's range and still answers
  // the bound (an LQFP stays at 6,930 tets whatever it is).
  void refine_kept(Result<detail::TetgenOutput>& out) {
    double a = last_.max_volume, n = static_cast<double>(tets_of(*out));
    for (int step = 0; step < kRefineSteps && n < kRerunUnder * wanted_; ++step) {
      Attempt next = last_;
      next.max_volume = next_bound(a, n);
      if (!(next.max_volume > 0) || (a > 0 && next.max_volume > 0.95 * a)) return;
      detail::TetgenRequest req = request(next);
      req.switches = switches_for(next, o_.radius_edge_ratio, true);
      req.refine_from = &*out;
      // Expected: about the aim (the keep model's bulk at this bound is far
      // above what these surfaces give), so a hang is cut at the usual timeout.
      req.expected_seconds = std::max(0.2, kRefineAim * asked_ / kTetsPerSecond);
      req.timeout_s = 15 + 10 * req.expected_seconds;  // automatic: recalibrate() runs only then
      req.timeout_on_cpu = true;
      const auto t0 = Clock::now();
      auto finer = detail::run_tetgen_raw(surface_, req, ctx_);
      ++stats_.tetgen_attempts;
      if (!finer.ok()) {
        stats_.discarded_seconds += seconds_since(t0);
        ctx_.warn("discretize: refining the kept mesh for the asked size failed (" +
                  finer.error().message + "); keeping the mesh before");
        return;
      }
      const double n2 = static_cast<double>(tets_of(*finer));
      ctx_.warn("discretize: -" + stats_.tetgen_switches + " made " +
                std::to_string(static_cast<uint64_t>(n)) + " tets, kept; refined for about " +
                std::to_string(static_cast<uint64_t>(kRefineAim * asked_)) + " with -" +
                req.switches + ": " + std::to_string(static_cast<uint64_t>(n2)) + " tets");
      finer->seconds += out->seconds;  // TetGen's time is that of every step
      record(next, req);
      last_ = next;
      stats_.recalibrated = true;
      out = std::move(finer);
      // How the count answered the bound (d log n / d log(1/a)).
      const double slope = a > 0 && n2 > n ? std::log(n2 / n) / std::log(a / next.max_volume) : 0;
      if (slope < kRefineMinSlope) {
        unanswered_ = true;
        return;
      }
      a = next.max_volume, n = n2;
    }
  }

  // A kept (-Y) mesh with too few tets: TetGen inserts (-ri) points of our
  // own into it (interior_points.h), as many as take the count to the aim at
  // kTetsPerPoint each, off the kept faces that reject its own. The mesh is
  // refined, not rebuilt, so nothing is thrown away; a failure keeps it as it
  // was (refine_kept may still add to it).
  void fill_kept(Result<detail::TetgenOutput>& out) {
    const double n = static_cast<double>(tets_of(*out));
    const double aim = kRefineAim * asked_;
    if (aim - n < kFillMinGain * n) return;
    const auto t0 = Clock::now();
    auto pts = interior_points_for_count(surface_, static_cast<size_t>((aim - n) / kTetsPerPoint),
                                         f_.volume_mm3, InteriorPointsOptions{}, ctx_);
    if (!pts.ok() || pts->count() == 0) {
      stats_.interior_points_reason = pts.ok() ? "the solid is too thin for points off its surface"
                                               : pts.error().message;
      return;
    }
    points_ = std::move(*pts);
    const double point_seconds = seconds_since(t0);
    Attempt next = last_;
    next.max_volume = 0;  // the points set the size; a bound would add none near the faces
    detail::TetgenRequest req = request(next);
    req.switches = switches_for(next, o_.radius_edge_ratio, true) + "i";
    req.refine_from = &*out;
    req.add_points = &points_.xyz;
    req.expected_seconds = std::max(0.2, aim / kTetsPerSecond);
    req.timeout_s = 15 + 10 * req.expected_seconds;  // automatic: recalibrate() runs only then
    req.timeout_on_cpu = true;
    auto filled = detail::run_tetgen_raw(surface_, req, ctx_);
    ++stats_.tetgen_attempts;
    const std::string why = fill_summary(n, aim, point_seconds);
    if (!filled.ok()) {
      stats_.discarded_seconds += seconds_since(t0);
      stats_.interior_points_reason = why + "; TetGen failed: " + filled.error().message;
      ctx_.warn("discretize: " + stats_.interior_points_reason + "; keeping the mesh before");
      return;
    }
    stats_.interior_points = points_.count();
    // Not a warning: filling a kept mesh is the normal way to its size. The
    // reason stays in report.json (tetgen_choice.interior_points_reason).
    stats_.interior_points_reason = why + ": " + std::to_string(tets_of(*filled)) + " tets";
    filled->seconds += out->seconds;  // TetGen's time is that of every step
    record(next, req);
    last_ = next;
    stats_.recalibrated = true;
    out = std::move(filled);
  }

  // What fill_kept did, for report.json: the first mesh, the points and why.
  std::string fill_summary(double n, double aim, double point_seconds) const {
    char why[320];
    std::snprintf(why, sizeof why,
                  "-%s made %llu tets, kept: %zu points inserted (-ri), about %.3g tets each for "
                  "about %llu, on a lattice of %.3g mm at least %.3g mm off the surface (made in "
                  "%.2f s)",
                  stats_.tetgen_switches.c_str(), static_cast<unsigned long long>(n), points_.count(),
                  kTetsPerPoint, static_cast<unsigned long long>(aim), points_.spacing_mm,
                  points_.clearance_mm, point_seconds);
    return why;
  }

  void warn_about_count(size_t tets) {
    // Inside the band that is not rerun (count_needs_rerun) the job is kept
    // as it is, and so is not warned about either.
    const double n = static_cast<double>(tets);
    if (!needs_rerun(n)) return;
    const bool over = n > kRerunOver * wanted_;
    if (over && last_.boundary == Boundary::kKeep && last_.max_volume == 0 &&
        stats_.interior_points == 0) {
      // -Y without -a (nor points of ours) is the fewest tets TetGen can make
      // of this surface. Stage 4's splits, if it makes any, add to that.
      stats_.surface_bound_tets = tets;
      ctx_.warn("discretize: the surface alone forces " + std::to_string(tets) +
                " tets (TetGen keeping its triangles, no volume bound: the smallest size this "
                "input can have, before any of stage 4's splits), more than the " +
                std::to_string(static_cast<uint64_t>(asked_)) + " asked; using that");
      return;
    }
    ctx_.warn("discretize: TetGen made " + std::to_string(tets) + " tets for about " +
              std::to_string(static_cast<uint64_t>(wanted_)) + " wanted (" +
              std::to_string(static_cast<uint64_t>(asked_)) + " asked)" +
              (over ? ": the surface's triangles are finer than the requested tets"
               : unanswered_
                   ? ": the kept faces are too coarse for this size (TetGen keeping them cannot "
                     "add points near them, whatever the bound)"
                   : ""));
  }

  const TriMesh& surface_;
  const DiscretizeOptions& o_;
  Context& ctx_;
  DiscretizeStats& stats_;
  SurfaceFeatures f_;
  double asked_ = 0, wanted_ = 0;
  bool automatic_ = true;
  bool unanswered_ = false;  // a kept mesh's refinement no longer answered the bound
  Attempt last_;
  InteriorPoints points_;  // inserted by fill_kept (the request points at them)
};

}  // namespace

Result<detail::TetgenOutput> run_tetgen_planned(const TriMesh& surface,
                                                const DiscretizeOptions& options, Context& ctx,
                                                DiscretizeStats& stats) {
  Planner planner(surface, options, ctx, stats);
  return planner.run();
}

}  // namespace volseg::tetra
