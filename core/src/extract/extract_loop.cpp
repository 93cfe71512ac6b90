#include "extract/internal.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <optional>

#include <tbb/parallel_for.h>

#include "detail/rebuild_parts.h"
#include "extract/surround_graph.h"

namespace volseg::extract {

Status check_options(const ExtractOptions& o) {
  auto bad = [](const std::string& what) { return make_error(ErrorCode::kInvalidOption, what); };
  if (o.direction_samples < 0 || o.direction_samples > 100000)
    return bad("direction_samples must be in [0, 100000]");
  // Sliding contact (clearance 0) is not accepted: the collision test counts
  // a ray grazing along a shared face as a hit.
  if (!(o.min_clearance > 0 && o.min_clearance < 1)) return bad("min_clearance must be in (0, 1)");
  if (o.max_global_tests < 1) return bad("max_global_tests must be >= 1");
  if (o.straighten_directions < 1) return bad("straighten_directions must be >= 1");
  if (!(o.surround_min_convexity >= 0 && o.surround_min_convexity <= 1))
    return bad("surround_min_convexity must be in [0, 1]");
  if (o.max_splits < 0) return bad("max_splits must be >= 0");
  if (!(o.min_piece_volume_mm3 >= 0) || !std::isfinite(o.min_piece_volume_mm3))
    return bad("min_piece_volume_mm3 must be >= 0");
  if (!(o.min_piece_fraction >= 0 && o.min_piece_fraction < 0.5))
    return bad("min_piece_fraction must be in [0, 0.5)");
  if (!(o.min_piece_thickness_mm >= 0) || !std::isfinite(o.min_piece_thickness_mm))
    return bad("min_piece_thickness_mm must be >= 0");
  if (o.plane_trials < 1) return bad("plane_trials must be >= 1");
  if (!(o.snap_rel_tol >= 0 && o.snap_rel_tol < 1e-3)) return bad("snap_rel_tol must be in [0, 1e-3)");
  if (!(o.min_feature_rel >= 0 && o.min_feature_rel < 0.5))
    return bad("min_feature_rel must be in [0, 0.5)");
  if (!(o.min_feature_mm >= 0) || !std::isfinite(o.min_feature_mm))
    return bad("min_feature_mm must be >= 0");
  if (!(o.carve_min_feature_rel >= 0 && o.carve_min_feature_rel < 0.5))
    return bad("carve_min_feature_rel must be in [0, 0.5)");
  if (!(o.carve_min_feature_mm >= 0) || !std::isfinite(o.carve_min_feature_mm))
    return bad("carve_min_feature_mm must be >= 0");
  if (!(o.carve_sin_tilt >= 0 && o.carve_sin_tilt < 1)) return bad("carve_sin_tilt must be in [0, 1)");
  if (!(o.peel_max_violating >= 0 && o.peel_max_violating <= 1))
    return bad("peel_max_violating must be in [0, 1]");
  if (!(o.peel_max_tets >= 0 && o.peel_max_tets <= 1)) return bad("peel_max_tets must be in [0, 1]");
  if (o.peel_max_rounds < 0) return bad("peel_max_rounds must be >= 0");
  if (!(o.carve_max_volume > 0 && o.carve_max_volume <= 1))
    return bad("carve_max_volume must be in (0, 1]");
  if (!(o.carve_max_new_tets > 0 && o.carve_max_new_tets <= 10))
    return bad("carve_max_new_tets must be in (0, 10]");
  return {};
}

}  // namespace volseg::extract

namespace volseg {

using namespace extract;  // NOLINT: the stage's own internals

Result<ExtractionPlan> refine_extraction(TetMesh& tets, std::vector<uint32_t>& tet_region,
                                         std::vector<uint32_t>& region_label, PartSet& set,
                                         const ExtractOptions& opt, Context& ctx) {
  const auto t_start = std::chrono::steady_clock::now();
  if (Status s = check_options(opt); !s) return s.error();
  if (set.positions.size() != tets.positions.size()) {
    return make_error(ErrorCode::kInvalidOption,
                      "part set has " + std::to_string(set.positions.size()) +
                          " positions, tet mesh " + std::to_string(tets.positions.size()));
  }
  if (tet_region.size() != tets.tets.size()) {
    return make_error(ErrorCode::kInvalidOption, "tet_region has " +
                                                     std::to_string(tet_region.size()) +
                                                     " entries for " +
                                                     std::to_string(tets.tets.size()) + " tets");
  }
  for (const Part& p : set.parts) {
    if (p.region >= region_label.size()) {
      return make_error(ErrorCode::kInvalidOption, "part " + std::to_string(p.index) +
                                                       " has region " + std::to_string(p.region) +
                                                       " without a label");
    }
  }
  // The part set carries the geometry (a smoothing stage moves its vertices).
  tets.positions = set.positions;

  ExtractionPlan plan;
  // Seconds per step, for the report: the clock runs from here to the next lap.
  auto lap_start = std::chrono::steady_clock::now();
  auto lap = [&lap_start](double& into) {
    const auto now = std::chrono::steady_clock::now();
    into += std::chrono::duration<double>(now - lap_start).count();
    lap_start = now;
  };
  const std::vector<Vec3> sphere = fibonacci_sphere(opt.direction_samples);
  PartFacesCache part_faces;  // the parts' collision faces, rebuilt only where a part changed
  std::vector<uint32_t> saved_region;  // a carving attempt's undo (the mesh's: a journal)
  std::vector<char> gone(set.parts.size(), 0);
  std::vector<std::string> failure(set.parts.size());
  plan.parts.assign(set.parts.size(), {});
  int splits_left = opt.max_splits;
  // A failed peel is retried only after the part or a neighbour changed.
  uint64_t version = 1;
  std::vector<uint64_t> changed_at(set.parts.size(), 1), peel_failed_at(set.parts.size(), 0);
  std::vector<uint64_t> straighten_failed_at(set.parts.size(), 0);
  std::vector<uint64_t> carve_failed_at(set.parts.size(), 0);
  CarveScratch carve_marks;  // the carvings' marks, sized for the mesh once
  // Vertex stars for straightening: they depend on the tets and the outer
  // faces only, which only carving and splits change (straightening moves
  // vertices, peeling relabels tets), so the stars found serve until then.
  uint64_t topology = 0, stars_topology = 0;
  std::optional<tet_edit::VertexStars> stars;
  auto touch_neighbors = [&](uint32_t q) {
    ++version;
    changed_at[q] = version;
    for (const Interface& in : set.interfaces) {
      if (in.a == q) changed_at[in.b] = version;
      if (in.b == q) changed_at[in.a] = version;
    }
  };
  // After a local fix (peel, straighten) of part p: a fresh direction search
  // against the other parts in place; a verified direction is recorded.
  auto search_again = [&](uint32_t p, const std::vector<uint32_t>& remaining) {
    std::vector<uint32_t> others;
    for (uint32_t r : remaining)
      if (r != p) others.push_back(r);
    LazyScene scene(set, remaining, &part_faces);
    Search s = search_direction(set, p, others, scene, sphere, opt);
    plan.directions_tested += s.directions;
    plan.collision_tests += s.collision_tests;
    if (s.found) {
      plan.parts[p].direction = s.direction;
      plan.parts[p].clearance = s.clearance;
    }
    return s.found;
  };
  // Part p leaves next: its place in the order, and its neighbours may move now.
  auto take_off = [&](uint32_t p) {
    plan.parts[p].order = static_cast<int32_t>(plan.extraction_order.size());
    plan.extraction_order.push_back(p);
    gone[p] = 1;
    touch_neighbors(p);
  };

  for (;;) {
    if (Status s = ctx.check(); !s) return s.error();
    std::vector<uint32_t> remaining;
    for (uint32_t i = 0; i < set.parts.size(); ++i)
      if (!gone[i]) remaining.push_back(i);
    ctx.progress("extract", 1.0 - static_cast<double>(remaining.size()) /
                                      static_cast<double>(std::max<size_t>(set.parts.size(), 1)));
    if (remaining.empty()) break;

    // Processing sequence (§3.4): outermost first, the largest of a cycle.
    SurroundGraph graph = build_surround_graph(set, opt.surround_min_convexity);
    std::vector<double> volume(set.parts.size());
    for (const Part& p : set.parts) volume[p.index] = p.volume_mm3;
    std::vector<char> active(set.parts.size());
    for (size_t i = 0; i < active.size(); ++i) active[i] = gone[i] ? 0 : 1;
    SurroundOrder order = surround_order(set.parts.size(), graph.edges, volume, active);
    if (!order.cycle_breaks.empty() && order.cycle_breaks[0] == order.order[0] &&
        std::find(plan.cycle_breaks.begin(), plan.cycle_breaks.end(), order.order[0]) ==
            plan.cycle_breaks.end())
      plan.cycle_breaks.push_back(order.order[0]);

    // Any part that can leave now is taken: removing a part only removes
    // obstacles, so taking one never blocks another. The graph order is the
    // preference; a part is split only when none can leave.
    LazyScene scene(set, remaining, &part_faces);
    std::vector<Search> searches;
    int64_t taken = -1;
    for (uint32_t p : order.order) {
      if (Status s = ctx.check(); !s) return s.error();
      std::vector<uint32_t> others;
      for (uint32_t r : remaining)
        if (r != p) others.push_back(r);
      Search s = search_direction(set, p, others, scene, sphere, opt);
      plan.directions_tested += s.directions;
      plan.collision_tests += s.collision_tests;
      if (s.found) {
        taken = p;
        PartExtraction& pe = plan.parts[p];
        pe.direction = s.direction;
        pe.clearance = s.clearance;
        break;
      }
      searches.push_back(std::move(s));
    }
    lap(plan.step_seconds.search);
    if (taken >= 0) {
      take_off(static_cast<uint32_t>(taken));
      continue;
    }

    // Nothing can leave. Tet-scale interlocks first: peel, outermost first.
    if (opt.peel) {
      std::vector<char> in_r_all(set.parts.size(), 0);
      for (uint32_t r : remaining) in_r_all[r] = 1;
      for (size_t k = 0; k < order.order.size() && taken < 0; ++k) {
        const uint32_t p = order.order[k];
        if (peel_failed_at[p] >= changed_at[p]) continue;  // nothing new since it failed
        std::vector<char> in_r_p = in_r_all;
        in_r_p[p] = 0;
        const PeelTarget target = peel_target(set, p, in_r_p, sphere, opt);
        if (target.blocking_fraction > opt.peel_max_violating || target.blocking_fraction <= 0)
          continue;
        const std::vector<uint32_t> saved = tet_region;
        auto peeled = peel_part(tets, tet_region, region_label, set, p, in_r_p, target.direction,
                                opt, ctx);
        if (!peeled.ok()) return peeled.error();
        if (peeled->rebuilt && search_again(p, remaining)) {
          taken = p;
          ++plan.peeled_parts;
          plan.peeled_tets += peeled->moved;
          break;
        }
        peel_failed_at[p] = version;
        tet_region = saved;  // no use: the partition goes back as it was
        if (peeled->rebuilt) {
          auto back = detail::rebuild_parts(tets, tet_region, region_label, ctx);
          if (!back.ok()) return back.error();
          set = std::move(*back);
        }
      }
      lap(plan.step_seconds.peel);
      if (taken >= 0) {
        take_off(static_cast<uint32_t>(taken));
        continue;
      }
    }

    // Tet-scale overhangs left by smoothing: straighten, outermost first.
    if (opt.straighten) {
      std::vector<char> in_r_all(set.parts.size(), 0);
      for (uint32_t r : remaining) in_r_all[r] = 1;
      for (size_t k = 0; k < order.order.size() && taken < 0; ++k) {
        const uint32_t p = order.order[k];
        if (straighten_failed_at[p] >= changed_at[p]) continue;
        straighten_failed_at[p] = version;
        std::vector<char> in_r_p = in_r_all;
        in_r_p[p] = 0;
        const PeelTarget target = peel_target(set, p, in_r_p, sphere, opt);
        if (target.blocking_fraction > opt.straighten_max_blocking || target.blocking_fraction <= 0)
          continue;
        const std::vector<Vec3> saved = tets.positions;
        // The direction that blocks the least area may run along the loop's
        // edges, where no face can clear it: the runners-up are tried too.
        if (!stars || stars_topology != topology) {
          if (!stars) stars.emplace();
          stars->reset(tets);
        }
        stars_topology = topology;
        StraightenResult st =
            straighten_part(tets, tet_region, *stars, set, p, in_r_p, target.direction, opt);
        for (const Vec3& alt : target.runners_up) {
          if (st.blocking_after == 0) break;
          std::vector<Vec3> kept = tets.positions;
          tets.positions = saved;
          StraightenResult other = straighten_part(tets, tet_region, *stars, set, p, in_r_p, alt, opt);
          if (other.blocking_after < st.blocking_after) {
            st = other;
          } else {
            tets.positions = std::move(kept);
          }
        }
        if (st.moved_vertices == 0) continue;
        if (Status u = update_positions(set, tets.positions); !u) return u.error();
        if (search_again(p, remaining)) {
          taken = p;
          ++plan.straightened_parts;
          plan.straightened_vertices += st.moved_vertices;
          break;
        }
        tets.positions = saved;  // no use: the geometry goes back
        if (Status u = update_positions(set, tets.positions); !u) return u.error();
      }
      lap(plan.step_seconds.straighten);
      if (taken >= 0) {
        take_off(static_cast<uint32_t>(taken));
        continue;
      }
    }

    // Tet-scale locks left: carve the material under the locking tets out of
    // the part (exact cuts), outermost first.
    if (opt.carve) {
      std::vector<char> in_r_all(set.parts.size(), 0);
      for (uint32_t r : remaining) in_r_all[r] = 1;
      for (size_t k = 0; k < order.order.size() && taken < 0; ++k) {
        const uint32_t p = order.order[k];
        if (carve_failed_at[p] >= changed_at[p]) continue;
        carve_failed_at[p] = version;
        std::vector<char> in_r_p = in_r_all;
        in_r_p[p] = 0;
        std::vector<uint32_t> others;
        for (uint32_t r : remaining)
          if (r != p) others.push_back(r);
        LazyScene others_scene(set, remaining, &part_faces);
        const std::vector<Vec3> dirs = carve_directions(tets, tet_region, region_label, set, p, in_r_p,
                                                        others, others_scene, sphere, opt);
        // Cheapest first: the carvings that would clip the fewest tets.
        std::vector<CarvePlan> plans;
        std::vector<std::pair<size_t, size_t>> by_reach;  // (reach, index in dirs)
        for (size_t i = 0; i < dirs.size(); ++i) {
          plans.push_back(plan_carving(tets, tet_region, region_label, set, p, in_r_p, dirs[i], opt));
          by_reach.emplace_back(carve_reach(tets, tet_region, set.parts[p].region,
                                                    plans.back().sources, dirs[i], plans.back().options,
                                                    &carve_marks.seen),
                                i);
        }
        std::stable_sort(by_reach.begin(), by_reach.end());
        for (const auto& [reach, i] : by_reach) {
          const Vec3& d = dirs[i];
          if (Status s = ctx.check(); !s) return s.error();
          ++topology;  // the cuts change it, and so does the undo
          tet_edit::MeshJournal& journal = carve_marks.cut.journal;
          journal.begin(tets);  // the cuts log what they overwrite
          saved_region = tet_region;  // into the buffer of the attempt before
          auto carved = carve_part(tets, tet_region, region_label, set, p, plans[i], d, ctx, carve_marks);
          if (!carved.ok()) return carved.error();
          if (carved->rebuilt) {
            std::swap(set, carved->fresh);  // the old parts wait in the outcome
            if (search_again(p, remaining)) {
              journal.end();
              taken = p;
              ++plan.carved_parts;
              plan.carved_tets += carved->moved_tets;
              break;
            }
            std::swap(set, carved->fresh);
          }
          journal.restore(tets);  // back; the buffers stay for the next attempt
          std::swap(tet_region, saved_region);
        }
      }
      lap(plan.step_seconds.carve);
      if (taken >= 0) {
        take_off(static_cast<uint32_t>(taken));
        continue;
      }
    }

    // Still nothing can leave: bi-split, outermost first.
    bool split_done = false;
    std::vector<std::string> why(order.order.size());
    std::vector<char> in_r(set.parts.size(), 0);
    for (uint32_t r : remaining) in_r[r] = 1;
    for (size_t k = 0; k < order.order.size() && splits_left > 0; ++k) {
      const uint32_t p = order.order[k];
      std::vector<char> in_r_p = in_r;
      in_r_p[p] = 0;
      ++topology;
      auto attempt = split_part(tets, tet_region, region_label, set, p, in_r_p, searches[k].best,
                                sphere, opt, ctx);
      if (!attempt.ok()) return attempt.error();
      if (!attempt->done) {
        why[k] = attempt->reason;
        continue;
      }
      --splits_left;
      plan.splits.push_back(std::move(attempt->record));
      split_done = true;
      break;
    }
    lap(plan.step_seconds.split);
    if (split_done) {
      // New pieces are appended; earlier part indices are unchanged.
      gone.resize(set.parts.size(), 0);
      failure.resize(set.parts.size());
      plan.parts.resize(set.parts.size());
      changed_at.resize(set.parts.size(), version);
      peel_failed_at.resize(set.parts.size(), 0);
      straighten_failed_at.resize(set.parts.size(), 0);
      carve_failed_at.resize(set.parts.size(), 0);
      for (uint32_t piece : plan.splits.back().pieces) touch_neighbors(piece);
      continue;
    }
    // Give up on the outermost part: it goes with its best direction, unverified.
    const uint32_t p = order.order[0];
    std::string reason = searches[0].reason;
    if (splits_left <= 0) reason += "; max_splits (" + std::to_string(opt.max_splits) + ") reached";
    else if (!why[0].empty()) reason += "; split: " + why[0];
    failure[p] = reason;
    plan.unextractable.push_back(p);
    plan.parts[p].direction = searches[0].best;
    plan.parts[p].clearance = searches[0].best_clearance;
    take_off(p);
  }

  // Verification: each part against the parts after it, by the standalone
  // test on the final meshes (later splits refined some of them).
  lap_start = std::chrono::steady_clock::now();
  const auto& order = plan.extraction_order;
  size_t verified = 0;
  std::string first_problem;
  // The parts' checks are independent of each other: in parallel, then read in order.
  if (Status s = ctx.check(); !s) return s.error();
  std::vector<ExtractabilityCheck> checks(order.size());
  part_faces.prepare(set, order);
  const size_t reused_before = part_faces.reused_verdicts();
  tbb::parallel_for(size_t{0}, order.size(), [&](size_t k) {
    std::vector<uint32_t> after(order.begin() + static_cast<std::ptrdiff_t>(k) + 1, order.end());
    checks[k] = check_extractable_with(set, order[k], plan.parts[order[k]].direction, after, &part_faces);
  });
  for (size_t k = 0; k < order.size(); ++k) {
    if (Status s = ctx.check(); !s) return s.error();
    const uint32_t p = order[k];
    std::vector<uint32_t> after(order.begin() + static_cast<std::ptrdiff_t>(k) + 1, order.end());
    PartExtraction& pe = plan.parts[p];
    ExtractabilityCheck chk = std::move(checks[k]);
    if (!chk.ok() && failure[p].empty()) {
      // A later split refined the meshes: search again on the final ones.
      LazyScene scene(set, after, &part_faces);
      Search s = search_direction(set, p, after, scene, sphere, opt);
      if (s.found) {
        ExtractabilityCheck again = check_extractable_with(set, p, s.direction, after, &part_faces);
        if (again.ok()) pe.direction = s.direction, pe.clearance = s.clearance, chk = again;
      }
    }
    pe.verified = chk.ok() && failure[p].empty() && chk.min_clearance >= opt.min_clearance;
    if (pe.verified) {
      ++verified;
    } else {
      pe.problem = !failure[p].empty() ? failure[p]
                   : !chk.ok()         ? chk.message
                                       : "clearance " + std::to_string(chk.min_clearance) +
                                             " below min_clearance";
      if (failure[p].empty()) plan.unextractable.push_back(p);
      if (first_problem.empty()) first_problem = "part " + std::to_string(p) + ": " + pe.problem;
    }
  }
  plan.reused_checks = part_faces.reused_verdicts() - reused_before;
  std::sort(plan.unextractable.begin(), plan.unextractable.end());
  plan.assembly_order.assign(order.rbegin(), order.rend());
  SurroundGraph final_graph = build_surround_graph(set, opt.surround_min_convexity);
  for (const auto& e : final_graph.edges) plan.surround.push_back({e.outer, e.inner, e.convexity});
  plan.verified = verified == order.size() && order.size() == set.parts.size();
  plan.message = std::to_string(verified) + " of " + std::to_string(set.parts.size()) +
                 " parts verified extractable in order after " + std::to_string(plan.splits.size()) +
                 " splits";
  if (!plan.verified) {
    plan.message += "; unextractable:";
    for (uint32_t p : plan.unextractable) plan.message += " " + std::to_string(p);
    plan.message += " (" + first_problem + ")";
    ctx.warn("extraction: " + plan.message);
  }
  ctx.progress("extract", 1.0);
  lap(plan.step_seconds.verify);
  plan.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t_start).count();
  return plan;
}

}  // namespace volseg::extract
