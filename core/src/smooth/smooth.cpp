// Stage 3's driver (§3.3, Algorithm 1): setup, the outer loop over all
// interfaces in lockstep, the statistics. The steps live in this folder's
// other files (smoother.h lists them).
#include "volseg/smooth.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <exception>
#include <limits>
#include <numeric>
#include <string>

#include "detail/differential_evolution.h"
#include "smooth/smoother.h"

namespace volseg {
namespace smooth {
namespace {

double seconds_since(std::chrono::steady_clock::time_point t0) {
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
}
}  // namespace

uint64_t Smoother::de_seed(size_t i, uint32_t iteration) const {
  using detail::SplitMix64;
  const uint64_t golden = 0x9E3779B97F4A7C15ull;
  const uint64_t key = SplitMix64::mix(o_.seed + golden) ^ SplitMix64::mix(0x5EED0000ull + i + golden);
  return SplitMix64::mix(key ^ SplitMix64::mix(uint64_t{iteration} + golden));
}

// Free vertices closer than the minimum thickness to the outer surface.
size_t Smoother::thin_vertices(const IfaceMesh& m) const {
  size_t c = 0;
  for (uint32_t v : m.free) {
    const uint32_t g = m.global[v];
    // A lower bound at or above the minimum is enough; otherwise measure.
    c += dist_[g] < o_.min_thickness_mm && (exact_[g] || distance_(pos_[g]) < o_.min_thickness_mm);
  }
  return c;
}

Status Smoother::setup() {
  const bool need_input = o_.min_thickness_mm > 0;
  try {
    if (need_input) distance_.build(input_);
  } catch (const std::exception& e) {
    return Status(make_error(ErrorCode::kInternal, std::string("smooth: CGAL AABB tree failed: ") + e.what()));
  } catch (...) {
    return Status(make_error(ErrorCode::kInternal, "smooth: CGAL AABB tree failed"));
  }
  const size_t n = pos_.size();
  const size_t ni = ps_.interfaces.size();
  classify();
  ifaces_.resize(ni);
  stats_.interfaces.resize(ni);
  {
    std::vector<uint32_t> local_of(n, kNone);
    for (size_t i = 0; i < ni; ++i) {
      build_interface(i, local_of);
      if (Status s = ctx_.check(); !s.ok()) return s;
    }
  }
  build_junctions();
  if (o_.relax_interior) build_interior();
  build_guard();
  if (stats_.degenerate_tets) {
    ctx_.warn("smooth: " + std::to_string(stats_.degenerate_tets) +
              " non-positive tets in the input; their vertices were not moved");
  }
  move_index_.assign(n, kNone);
  in_moves_.assign(n, 0);
  vertex_stamp_.assign(n, 0);
  moved_ever_.assign(n, 0);
  thick_hit_.assign(n, 0);
  dist_.assign(n, std::numeric_limits<double>::infinity());
  exact_.assign(n, 1);
  if (need_input) initial_distances();
  quality_.resize(ni);
  for_each(ni, [&](size_t i) {
    quality_[i] = surface_metrics(pos_, ps_.interfaces[i].triangles);
    stats_.interfaces[i].area_before_mm2 = quality_[i].area_mm2;
    stats_.interfaces[i].mean_abs_h_before = quality_[i].mean_abs_curvature;
  });
  for (size_t i = 0; i < ni; ++i) {
    stats_.interfaces[i].thin_vertices_before = need_input ? thin_vertices(ifaces_[i]) : 0;
    stats_.area_before_mm2 += stats_.interfaces[i].area_before_mm2;
  }
  return {};
}

// Algorithm 1's outer loop; current: each interface's f* before it, and after.
Status Smoother::iterate(std::vector<double>& current) {
  const size_t ni = ifaces_.size();
  std::vector<uint8_t> active(ni);
  for (size_t i = 0; i < ni; ++i) active[i] = !ifaces_[i].free.empty();
  // Algorithm 1, all interfaces in lockstep: the DE of each interface only
  // reads positions and writes its own free vertices (no free vertex is on
  // two interfaces), and the guards then run once over all moves.
  for (uint32_t t = 1; t <= o_.outer_iterations; ++t) {
    if (Status s = ctx_.check(); !s.ok()) return s;
    std::vector<uint32_t> act;
    for (uint32_t i = 0; i < ni; ++i)
      if (active[i]) act.push_back(i);
    if (act.empty()) break;
    const auto t_opt = std::chrono::steady_clock::now();
    std::vector<std::vector<Move>> props(act.size());
    std::vector<double> best(act.size());
    std::vector<uint64_t> evals(act.size(), 0);
    std::vector<Status> status(act.size());
    for_each(act.size(), [&](size_t k) { status[k] = propose(act[k], t, props[k], best[k], evals[k]); });
    for (const Status& s : status)
      if (!s.ok()) return s;
    stats_.optimize_seconds += seconds_since(t_opt);

    const auto t_guard = std::chrono::steady_clock::now();
    std::vector<Move> moves;
    for (size_t k = 0; k < act.size(); ++k) {
      moves.insert(moves.end(), props[k].begin(), props[k].end());
      stats_.interfaces[act[k]].fitness_evaluations += evals[k];
      stats_.fitness_evaluations += evals[k];
    }
    std::vector<Move> jm = junction_moves();
    moves.insert(moves.end(), jm.begin(), jm.end());
    const std::vector<double> previous = current;
    if (Status s = apply_monotone(std::move(moves), current); !s.ok()) return s;
    if (o_.relax_interior) {
      std::vector<Move> im = interior_moves();
      if (Status s = apply(im, false); !s.ok()) return s;
    }
    stats_.guard_seconds += seconds_since(t_guard);

    // Δ of Algorithm 1 line 19, per interface; line 8 read as "continue while
    // t <= T_N and the last iteration improved f* by at least delta * f*".
    // current[] holds the guarded f* of every interface the moves touched.
    for (const uint32_t i : act) {
      InterfaceSmoothStats& s = stats_.interfaces[i];
      const double improvement = previous[i] - current[i];
      s.fitness.push_back(current[i]);
      s.iterations = t;
      if (!(improvement >= o_.delta * std::fabs(previous[i]))) active[i] = 0;
    }
    stats_.fitness.push_back(std::accumulate(current.begin(), current.end(), 0.0));
    stats_.iterations = t;
    ctx_.progress("smooth", static_cast<double>(t) / o_.outer_iterations);
  }

  return {};
}

void Smoother::finish() {
  const size_t ni = ifaces_.size();
  const bool need_input = o_.min_thickness_mm > 0;
  for_each(ni, [&](size_t i) {
    const SurfaceMetrics me = surface_metrics(pos_, ps_.interfaces[i].triangles);
    stats_.interfaces[i].area_after_mm2 = me.area_mm2;
    stats_.interfaces[i].mean_abs_h_after = me.mean_abs_curvature;
  });
  for (size_t i = 0; i < ni; ++i) {
    InterfaceSmoothStats& s = stats_.interfaces[i];
    const IfaceMesh& m = ifaces_[i];
    s.thin_vertices_after = need_input ? thin_vertices(m) : 0;
    double sum = 0;
    for (uint32_t v : m.free) {
      const uint32_t g = m.global[v];
      if (moved_ever_[g] || !thick_hit_[g]) continue;
      s.frozen_vertices++;
      if (std::isfinite(m.loop_dist[v])) {
        s.frozen_band_max_mm = std::max(s.frozen_band_max_mm, m.loop_dist[v]);
        sum += m.loop_dist[v];
      }
    }
    if (s.frozen_vertices) s.frozen_band_mean_mm = sum / s.frozen_vertices;
    stats_.area_after_mm2 += s.area_after_mm2;
  }
}

Result<SmoothResult> Smoother::run() {
  const auto t0 = std::chrono::steady_clock::now();
  if (Status s = check_options(o_); !s.ok()) return s.error();
  const bool need_input = o_.min_thickness_mm > 0;
  if (Status s = check_inputs(tets_, ps_, input_, need_input); !s.ok()) return s.error();
  if (Status s = ctx_.check(); !s.ok()) return s.error();
  if (Status s = setup(); !s.ok()) return s.error();
  stats_.setup_seconds = seconds_since(t0);
  // Fitness before the first iteration.
  const size_t ni = ifaces_.size();
  std::vector<double> current(ni);
  for_each(ni, [&](size_t i) { current[i] = fitness_now(i); });
  for (size_t i = 0; i < ni; ++i) stats_.interfaces[i].fitness.push_back(current[i]);
  stats_.fitness.push_back(std::accumulate(current.begin(), current.end(), 0.0));
  if (Status s = iterate(current); !s.ok()) return s.error();
  finish();
  ctx_.progress("smooth", 1.0);
  stats_.seconds = seconds_since(t0);
  return SmoothResult{std::move(pos_), std::move(stats_)};
}

}  // namespace smooth

Result<SmoothResult> smooth_interfaces(const TetMesh& tets, const PartSet& parts,
                                       const TriMesh& input, const SmoothOptions& options,
                                       Context& ctx) {
  try {
    smooth::Smoother s(tets, parts, input, options, ctx);
    return s.run();
  } catch (const std::bad_alloc&) {
    return make_error(ErrorCode::kTooLarge, "smooth: out of memory");
  } catch (const std::exception& e) {
    return make_error(ErrorCode::kInternal, std::string("smooth: ") + e.what());
  }
}

}  // namespace volseg
