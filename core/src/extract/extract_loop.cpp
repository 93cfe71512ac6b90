// Stage 4's loop (§3.4), one run of it (plan_search.cpp runs it again when
// the plan fails): take off every part that can leave, and when none can,
// mend the outermost locked part (peel, straighten, carve) or bi-split it; at
// the end, verify the plan on the final meshes.
#include "extract/internal.h"

#include <algorithm>
#include <chrono>
#include <optional>

#include <tbb/parallel_for.h>
#include <tbb/parallel_invoke.h>

#include "detail/rebuild_parts.h"
#include "extract/surround_graph.h"
#include "tet_edit/collapse.h"

namespace volseg::extract {

// The collapse's undo and the retries' input: at 1M tets some 60 MB, a
// serial copy of which was 3 % of a run's stage 4.
void copy_meshes(const TetMesh& from, const std::vector<uint32_t>& from_region, TetMesh& to,
                 std::vector<uint32_t>& to_region) {
  static_assert(sizeof(TetMesh) == 5 * sizeof(std::vector<Vec3>), "copy_meshes copies every array of TetMesh");
  tbb::parallel_invoke([&] { to.tets = from.tets, to.positions = from.positions; },
                       [&] {
                         to.neighbors = from.neighbors, to.tet_labels = from.tet_labels;
                         to.boundary = from.boundary, to_region = from_region;
                       });
}

namespace {

// What each round of the loop works on: the parts still in place, in the
// surround graph's order, with the search that failed for each.
struct Round {
  std::vector<uint32_t> remaining;
  SurroundOrder order;
  std::vector<Search> searches;  // by position in order.order, up to the first found
  std::vector<char> in_r;        // by part: still in place
  // peel_target per part, found by the peel and reused by the straightening:
  // the parts do not change within a round until a fix is kept (a fix not
  // kept puts them back as they were), and a kept one ends the round.
  std::vector<std::optional<PeelTarget>> targets;
  // in_r without part p.
  std::vector<char> others_than(uint32_t p) const {
    std::vector<char> out = in_r;
    out[p] = 0;
    return out;
  }
  std::vector<uint32_t> remaining_but(uint32_t p) const {
    std::vector<uint32_t> out;
    for (uint32_t r : remaining)
      if (r != p) out.push_back(r);
    return out;
  }
};

class ExtractionLoop {
 public:
  ExtractionLoop(TetMesh& tets, std::vector<uint32_t>& tet_region,
                 std::vector<uint32_t>& region_label, PartSet& set, const ExtractOptions& opt,
                 const LoopChoices& choices, Context& ctx)
      : tets_(tets), tet_region_(tet_region), region_label_(region_label), set_(set), opt_(opt),
        choices_(choices), ctx_(ctx), sphere_(fibonacci_sphere(opt.direction_samples)) {
    const size_t n = set.parts.size();
    gone_.assign(n, 0);
    failure_.resize(n);
    plan_.parts.assign(n, {});
    splits_left_ = opt.max_splits;
    changed_at_.assign(n, 1);
    peel_failed_at_.assign(n, 0);
    straighten_failed_at_.assign(n, 0);
    carve_failed_at_.assign(n, 0);
    trim_failed_at_.assign(n, 0);
    trim_budget_ = opt.trim_budget * static_cast<double>(tets.tets.size());
  }

  Result<ExtractionPlan> run();
  bool abandoned() const { return abandoned_; }

 private:
  // One round: a part leaves, or the mesh changed and the next round decides.
  Status round_with(Round& r);
  Round start_round(std::vector<uint32_t> remaining);
  Result<int64_t> search_all(Round& r);
  const PeelTarget& target_of(uint32_t p, Round& r);
  Result<int64_t> peel(Round& r);
  Result<int64_t> straighten(Round& r);
  Result<int64_t> carve(Round& r);
  Result<bool> carve_along(uint32_t p, const Round& r, const CarvePlan& cp, const Vec3& d);
  Result<int64_t> trim(Round& r);
  Result<bool> trim_along(uint32_t p, const Round& r, const TrimHull& hull);
  Result<bool> split(const Round& r);
  void give_up(const Round& r, const std::vector<std::string>& why);
  Status collapse(bool short_edges_only = false);
  Status verify();
  bool verify_part(size_t k, ExtractabilityCheck chk, std::string& first_problem);
  void touch_neighbors(uint32_t q);
  void before_change() const {
    if (choices_.before_change) choices_.before_change();
  }
  bool search_again(uint32_t p, const std::vector<uint32_t>& remaining);
  void take_off(uint32_t p);
  // Seconds per step, for the report: the clock runs from the last lap to now.
  void lap(double& into) {
    const auto now = std::chrono::steady_clock::now();
    into += std::chrono::duration<double>(now - lap_start_).count();
    lap_start_ = now;
  }

  TetMesh& tets_;
  std::vector<uint32_t>& tet_region_;
  std::vector<uint32_t>& region_label_;
  PartSet& set_;
  const ExtractOptions& opt_;
  const LoopChoices& choices_;
  bool abandoned_ = false;  // a part was given up on with choices_.stop_at_give_up
  Context& ctx_;
  const std::vector<Vec3> sphere_;
  ExtractionPlan plan_;
  std::chrono::steady_clock::time_point lap_start_ = std::chrono::steady_clock::now();
  PartFacesCache part_faces_;  // the parts' collision faces, rebuilt only where a part changed
  // A peel's, carving's or trim's undo of the regions (the mesh's: a
  // journal), a straightening's of the positions: buffers kept from one
  // attempt to the next (a fresh copy of 1M tets' regions per attempt
  // cost its page faults each time).
  std::vector<uint32_t> saved_region_;
  std::vector<Vec3> saved_positions_, kept_positions_;
  std::vector<char> gone_;
  std::vector<std::string> failure_;
  int splits_left_ = 0;
  // A failed peel (straightening, carving) is retried only after the part or
  // a neighbour changed.
  uint64_t version_ = 1;
  std::vector<uint64_t> changed_at_, peel_failed_at_, straighten_failed_at_, carve_failed_at_,
      trim_failed_at_;
  double trim_budget_ = 0;  // tets the trims may still move or make, kept or not
  CarveScratch carve_marks_;  // the carvings' marks, sized for the mesh once
  // Vertex stars for straightening: they depend on the tets and the outer
  // faces only, which only carving and splits change (straightening moves
  // vertices, peeling relabels tets), so the stars found serve until then.
  uint64_t topology_ = 0, stars_topology_ = 0;
  std::optional<tet_edit::VertexStars> stars_;
  struct Meshes {
    TetMesh tets;
    std::vector<uint32_t> tet_region;
    PartSet set;
  } before_collapse_;  // the mesh as the loop left it, while the collapsed one is verified
};

void ExtractionLoop::touch_neighbors(uint32_t q) {
  ++version_;
  changed_at_[q] = version_;
  for (const Interface& in : set_.interfaces) {
    if (in.a == q) changed_at_[in.b] = version_;
    if (in.b == q) changed_at_[in.a] = version_;
  }
}

// After a local fix (peel, straighten, carve) of part p: a fresh direction
// search against the other parts in place; a verified direction is recorded.
bool ExtractionLoop::search_again(uint32_t p, const std::vector<uint32_t>& remaining) {
  std::vector<uint32_t> others;
  for (uint32_t r : remaining)
    if (r != p) others.push_back(r);
  LazyScene scene(set_, remaining, &part_faces_);
  Search s = search_direction(set_, p, others, scene, sphere_, opt_);
  plan_.directions_tested += s.directions;
  plan_.collision_tests += s.collision_tests;
  if (s.found) {
    plan_.parts[p].direction = s.direction;
    plan_.parts[p].clearance = s.clearance;
  }
  return s.found;
}

// Part p leaves next: its place in the order, and its neighbours may move now.
void ExtractionLoop::take_off(uint32_t p) {
  plan_.parts[p].order = static_cast<int32_t>(plan_.extraction_order.size());
  plan_.extraction_order.push_back(p);
  gone_[p] = 1;
  touch_neighbors(p);
}

Result<ExtractionPlan> ExtractionLoop::run() {
  for (;;) {
    if (Status s = ctx_.check(); !s) return s.error();
    std::vector<uint32_t> remaining;
    for (uint32_t i = 0; i < set_.parts.size(); ++i)
      if (!gone_[i]) remaining.push_back(i);
    ctx_.progress("extract", 1.0 - static_cast<double>(remaining.size()) /
                                       static_cast<double>(std::max<size_t>(set_.parts.size(), 1)));
    if (remaining.empty()) break;
    Round r = start_round(std::move(remaining));
    if (Status s = round_with(r); !s) return s.error();
    if (abandoned_) return std::move(plan_);  // a retry that cannot verify: no collapse, no check
  }
  before_change();
  if (Status s = collapse(); !s) return s.error();
  lap(plan_.step_seconds.collapse);
  const ExtractionPlan unverified = plan_;
  if (Status s = verify(); !s) return s.error();
  if (!plan_.verified && plan_.collapsed_edges > 0) {
    // The collapses may have moved interfaces a part can no longer leave by:
    // the plan is verified on the mesh as the loop left it, and that mesh is
    // kept only when more parts verify there. (A plan the loop could not
    // complete, max_splits reached, fails on both: the CAD models kept
    // their float32-degenerate faces for nothing.)
    ExtractionPlan collapsed_plan = std::move(plan_);
    Meshes collapsed{std::move(tets_), std::move(tet_region_), std::move(set_)};
    plan_ = unverified;
    tets_ = std::move(before_collapse_.tets);
    tet_region_ = std::move(before_collapse_.tet_region);
    set_ = std::move(before_collapse_.set);
    plan_.collapsed_edges = plan_.unblocked_edges = plan_.collapse_flips = 0;
    plan_.short_edges_left = 0;
    plan_.small_angle_faces = plan_.small_angle_left = 0;
    if (Status s = verify(); !s) return s.error();
    if (plan_.verified || plan_.unextractable.size() < collapsed_plan.unextractable.size()) {
      ctx_.warn("extraction: the short edges were kept (the plan did not verify after collapsing them)");
    } else {
      plan_ = std::move(collapsed_plan);
      tets_ = std::move(collapsed.tets);
      tet_region_ = std::move(collapsed.tet_region);
      set_ = std::move(collapsed.set);
    }
  }
  return std::move(plan_);  // refine_extraction warns when the plan kept is not verified
}

// Processing sequence (§3.4): outermost first, the largest of a cycle.
Round ExtractionLoop::start_round(std::vector<uint32_t> remaining) {
  Round r;
  r.remaining = std::move(remaining);
  SurroundGraph graph = build_surround_graph(set_, opt_.surround_min_convexity);
  std::vector<double> volume(set_.parts.size());
  for (const Part& p : set_.parts) volume[p.index] = p.volume_mm3;
  std::vector<char> active(set_.parts.size());
  for (size_t i = 0; i < active.size(); ++i) active[i] = gone_[i] ? 0 : 1;
  r.order = surround_order(set_.parts.size(), graph.edges, volume, active);
  const auto& order = r.order;
  if (!order.cycle_breaks.empty() && order.cycle_breaks[0] == order.order[0] &&
      std::find(plan_.cycle_breaks.begin(), plan_.cycle_breaks.end(), order.order[0]) ==
          plan_.cycle_breaks.end())
    plan_.cycle_breaks.push_back(order.order[0]);
  r.in_r.assign(set_.parts.size(), 0);
  for (uint32_t q : r.remaining) r.in_r[q] = 1;
  r.targets.resize(set_.parts.size());
  return r;
}

Status ExtractionLoop::round_with(Round& r) {
  Result<int64_t> taken = search_all(r);
  lap(plan_.step_seconds.search);
  // The searches only read the meshes; what follows can change them.
  if (taken.ok() && *taken < 0) before_change();
  // Nothing can leave. Tet-scale interlocks first (peel), then the overhangs
  // smoothing left (straighten), then the locks left (carve), then the
  // interfaces bulging past their patch (trim), outermost first.
  using Step = Result<int64_t> (ExtractionLoop::*)(Round&);
  const std::pair<bool, Step> fixes[] = {{opt_.peel, &ExtractionLoop::peel},
                                         {opt_.straighten, &ExtractionLoop::straighten},
                                         {opt_.carve, &ExtractionLoop::carve},
                                         {opt_.trim, &ExtractionLoop::trim}};
  double* laps[] = {&plan_.step_seconds.peel, &plan_.step_seconds.straighten,
                    &plan_.step_seconds.carve, &plan_.step_seconds.trim};
  for (size_t i = 0; i < 4 && taken.ok() && *taken < 0; ++i) {
    if (!fixes[i].first) continue;
    taken = (this->*fixes[i].second)(r);
    lap(*laps[i]);
  }
  if (!taken.ok()) return taken.error();
  if (*taken >= 0) {
    take_off(static_cast<uint32_t>(*taken));
    return {};
  }
  Result<bool> split_done = split(r);
  lap(plan_.step_seconds.split);
  if (!split_done.ok()) return split_done.error();
  return {};
}

// Any part that can leave now is taken: removing a part only removes
// obstacles, so taking one never blocks another. The graph order is the
// preference; a part is mended or split only when none can leave.
Result<int64_t> ExtractionLoop::search_all(Round& r) {
  LazyScene scene(set_, r.remaining, &part_faces_);
  for (uint32_t p : r.order.order) {
    if (Status s = ctx_.check(); !s) return s.error();
    Search s = search_direction(set_, p, r.remaining_but(p), scene, sphere_, opt_);
    plan_.directions_tested += s.directions;
    plan_.collision_tests += s.collision_tests;
    if (s.found) {
      plan_.parts[p].direction = s.direction;
      plan_.parts[p].clearance = s.clearance;
      return int64_t{p};
    }
    r.searches.push_back(std::move(s));
  }
  return int64_t{-1};
}

const PeelTarget& ExtractionLoop::target_of(uint32_t p, Round& r) {
  if (!r.targets[p]) r.targets[p] = peel_target(set_, p, r.others_than(p), sphere_, opt_);
  return *r.targets[p];
}

Result<int64_t> ExtractionLoop::peel(Round& r) {
  for (uint32_t p : r.order.order) {
    if (peel_failed_at_[p] >= changed_at_[p]) continue;  // nothing new since it failed
    const std::vector<char> in_r_p = r.others_than(p);
    const PeelTarget& target = target_of(p, r);
    if (target.blocking_fraction > opt_.peel_max_violating || target.blocking_fraction <= 0)
      continue;
    saved_region_ = tet_region_;  // into the buffer of the attempt before
    auto peeled = peel_part(tets_, tet_region_, region_label_, set_, p, in_r_p, target.direction,
                            opt_, ctx_);
    if (!peeled.ok()) return peeled.error();
    if (peeled->rebuilt && search_again(p, r.remaining)) {
      ++plan_.peeled_parts;
      plan_.peeled_tets += peeled->moved;
      return int64_t{p};
    }
    peel_failed_at_[p] = version_;
    std::swap(tet_region_, saved_region_);  // no use: the partition goes back as it was, and its parts
    if (peeled->rebuilt) set_ = std::move(peeled->previous);
  }
  return int64_t{-1};
}

Result<int64_t> ExtractionLoop::straighten(Round& r) {
  for (uint32_t p : r.order.order) {
    if (straighten_failed_at_[p] >= changed_at_[p]) continue;
    straighten_failed_at_[p] = version_;
    const std::vector<char> in_r_p = r.others_than(p);
    const PeelTarget& target = target_of(p, r);
    if (target.blocking_fraction > opt_.straighten_max_blocking || target.blocking_fraction <= 0)
      continue;
    saved_positions_ = tets_.positions;
    if (!stars_ || stars_topology_ != topology_) {
      if (!stars_) stars_.emplace();
      stars_->reset(tets_);
    }
    stars_topology_ = topology_;
    // The direction that blocks the least area may run along the loop's
    // edges, where no face can clear it: the runners-up are tried too.
    StraightenResult st =
        straighten_part(tets_, tet_region_, *stars_, set_, p, in_r_p, target.direction, opt_);
    for (const Vec3& alt : target.runners_up) {
      if (st.blocking_after == 0) break;
      kept_positions_ = tets_.positions;
      tets_.positions = saved_positions_;
      StraightenResult other = straighten_part(tets_, tet_region_, *stars_, set_, p, in_r_p, alt, opt_);
      if (other.blocking_after < st.blocking_after) {
        st = other;
      } else {
        std::swap(tets_.positions, kept_positions_);
      }
    }
    if (st.moved_vertices == 0) continue;
    if (Status u = update_positions(set_, tets_.positions); !u) return u.error();
    if (search_again(p, r.remaining)) {
      ++plan_.straightened_parts;
      plan_.straightened_vertices += st.moved_vertices;
      return int64_t{p};
    }
    tets_.positions = saved_positions_;  // no use: the geometry goes back
    if (Status u = update_positions(set_, tets_.positions); !u) return u.error();
  }
  return int64_t{-1};
}

// Carve the material under the locking tets out of the part (exact cuts),
// outermost part first, the carvings that would clip the fewest tets first.
Result<int64_t> ExtractionLoop::carve(Round& r) {
  for (uint32_t p : r.order.order) {
    if (carve_failed_at_[p] >= changed_at_[p]) continue;
    carve_failed_at_[p] = version_;
    const std::vector<char> in_r_p = r.others_than(p);
    LazyScene others_scene(set_, r.remaining, &part_faces_);
    const std::vector<Vec3> dirs = carve_directions(tets_, tet_region_, region_label_, set_, p, in_r_p,
                                                    r.remaining_but(p), others_scene, sphere_, opt_);
    std::vector<CarvePlan> plans;
    std::vector<std::pair<size_t, size_t>> by_reach;  // (reach, index in dirs)
    for (size_t i = 0; i < dirs.size(); ++i) {
      plans.push_back(plan_carving(tets_, tet_region_, region_label_, set_, p, in_r_p, dirs[i], opt_));
      by_reach.emplace_back(carve_reach(tets_, tet_region_, set_.parts[p].region, plans.back().sources,
                                        dirs[i], plans.back().options, &carve_marks_.seen),
                            i);
    }
    std::stable_sort(by_reach.begin(), by_reach.end());
    for (const auto& [reach, i] : by_reach) {
      if (Status s = ctx_.check(); !s) return s.error();
      auto kept = carve_along(p, r, plans[i], dirs[i]);
      if (!kept.ok()) return kept.error();
      if (*kept) return int64_t{p};
    }
  }
  return int64_t{-1};
}

// One carving of part p along d: kept when p can leave afterwards, else undone.
Result<bool> ExtractionLoop::carve_along(uint32_t p, const Round& r, const CarvePlan& cp,
                                         const Vec3& d) {
  ++topology_;  // the cuts change it, and so does the undo
  tet_edit::MeshJournal& journal = carve_marks_.cut.journal;
  journal.begin(tets_);  // the cuts log what they overwrite
  saved_region_ = tet_region_;  // into the buffer of the attempt before
  auto carved = carve_part(tets_, tet_region_, region_label_, set_, p, cp, d, ctx_, carve_marks_);
  if (!carved.ok()) return carved.error();
  if (carved->rebuilt) {
    std::swap(set_, carved->fresh);  // the old parts wait in the outcome
    if (search_again(p, r.remaining)) {
      journal.end();
      ++plan_.carved_parts;
      plan_.carved_tets += carved->moved_tets;
      return true;
    }
    std::swap(set_, carved->fresh);
  }
  journal.restore(tets_);  // back; the buffers stay for the next attempt
  std::swap(tet_region_, saved_region_);
  return false;
}

// Cut a locked part to the hull of its painting (extract/trim.cpp), outermost
// part first, while the trims' budget lasts.
Result<int64_t> ExtractionLoop::trim(Round& r) {
  for (uint32_t p : r.order.order) {
    if (trim_budget_ <= 0) break;
    if (trim_failed_at_[p] >= changed_at_[p]) continue;
    trim_failed_at_[p] = version_;
    const double tol = 1e-7 * bounding_box(set_.parts[p].mesh.positions).diagonal();
    TrimHull hull = trim_hull(set_.parts[p], 2 * opt_.min_piece_thickness_mm, tol,
                              static_cast<size_t>(opt_.trim_max_facets));
    if (hull.dop && !opt_.trim_dop && opt_.trim_plane)  // a round part: along its loop's plane
      hull = trim_loop_plane(set_, p, 2 * opt_.min_piece_thickness_mm, tol);
    if (hull.facets.empty() || (hull.dop && !opt_.trim_dop)) continue;
    if (Status s = ctx_.check(); !s) return s.error();
    auto kept = trim_along(p, r, hull);
    if (!kept.ok()) return kept.error();
    if (*kept) return int64_t{p};
  }
  return int64_t{-1};
}

// One trim of part p: kept when p can leave afterwards, else undone.
Result<bool> ExtractionLoop::trim_along(uint32_t p, const Round& r, const TrimHull& hull) {
  ++topology_;
  ++plan_.trims_tried;
  tet_edit::MeshJournal& journal = carve_marks_.cut.journal;
  journal.begin(tets_);
  saved_region_ = tet_region_;
  auto trimmed = trim_part(tets_, tet_region_, region_label_, set_, p, r.others_than(p), hull, opt_,
                           ctx_, carve_marks_);
  if (!trimmed.ok()) return trimmed.error();
  trim_budget_ -= static_cast<double>(trimmed->moved_tets + trimmed->new_tets);
  if (trimmed->rebuilt) {
    std::swap(set_, trimmed->fresh);
    if (search_again(p, r.remaining)) {
      journal.end();
      ++plan_.trimmed_parts;
      plan_.trimmed_tets += trimmed->moved_tets;  // p leaves: take_off touches its neighbours
      return true;
    }
    std::swap(set_, trimmed->fresh);
  }
  journal.restore(tets_);
  std::swap(tet_region_, saved_region_);
  return false;
}

// Still nothing can leave: bi-split, outermost first; when no split is
// possible, the outermost part goes unverified.
Result<bool> ExtractionLoop::split(const Round& r) {
  std::vector<std::string> why(r.order.order.size());
  const size_t at = plan_.splits.size();
  const int skip = at < choices_.skip.size() ? choices_.skip[at] : 0;
  for (size_t k = 0; k < r.order.order.size() && splits_left_ > 0; ++k) {
    const uint32_t p = r.order.order[k];
    ++topology_;
    auto attempt = split_part(tets_, tet_region_, region_label_, set_, p, r.others_than(p),
                              r.searches[k].best, sphere_, opt_, skip, ctx_);
    if (!attempt.ok()) return attempt.error();
    if (!attempt->done) {
      why[k] = attempt->reason;
      continue;
    }
    --splits_left_;
    plan_.splits.push_back(std::move(attempt->record));
    plan_.split_choices.push_back(skip);
    // New pieces are appended; earlier part indices are unchanged.
    const size_t n = set_.parts.size();
    gone_.resize(n, 0);
    failure_.resize(n);
    plan_.parts.resize(n);
    changed_at_.resize(n, version_);
    peel_failed_at_.resize(n, 0);
    straighten_failed_at_.resize(n, 0);
    carve_failed_at_.resize(n, 0);
    trim_failed_at_.resize(n, 0);
    for (uint32_t piece : plan_.splits.back().pieces) touch_neighbors(piece);
    return true;
  }
  give_up(r, why);
  return false;
}

// The outermost part goes with its best direction, unverified.
// A retry stops here (choices_.stop_at_give_up), its message saying why.
void ExtractionLoop::give_up(const Round& r, const std::vector<std::string>& why) {
  const uint32_t p = r.order.order[0];
  std::string reason = r.searches[0].reason;
  if (splits_left_ <= 0) reason += "; max_splits (" + std::to_string(opt_.max_splits) + ") reached";
  else if (!why[0].empty()) reason += "; split: " + why[0];
  if (choices_.stop_at_give_up) {
    abandoned_ = true;
    plan_.message = "part " + std::to_string(p) + " given up after " +
                    std::to_string(plan_.splits.size()) + " splits: " + reason;
  }
  failure_[p] = reason;
  plan_.unextractable.push_back(p);
  plan_.parts[p].direction = r.searches[0].best;
  plan_.parts[p].clearance = r.searches[0].best_clearance;
  take_off(p);
}


// The short edges the cuts left are collapsed (tet_edit/collapse.h), and the
// parts rebuilt, when every part is still a valid solid; else the mesh goes
// back as it was. The verification then runs on the final meshes.
Status ExtractionLoop::collapse(bool short_edges_only) {
  tet_edit::CollapseOptions co;
  co.min_edge_mm = opt_.collapse_min_edge_mm;
  co.min_edge_rel = short_edges_only ? 0 : opt_.collapse_min_edge_rel;
  co.min_angle_deg = short_edges_only ? 0 : opt_.collapse_min_angle_deg;
  co.flips = opt_.collapse_flips;
  if (!(co.min_edge_mm > 0) && !(co.min_edge_rel > 0) && !(co.min_angle_deg > 0)) return {};
  TetMesh saved;
  std::vector<uint32_t> saved_region;
  copy_meshes(tets_, tet_region_, saved, saved_region);
  auto restore = [&](const std::string& why) {
    tets_ = std::move(saved);
    tet_region_ = std::move(saved_region);
    ctx_.warn("extraction: the short edges were kept (" + why + ")");
    return Status{};
  };
  // Every interface face a collapse changes still clears the direction of
  // the part that leaves first across it (the plan's local filter).
  std::vector<int64_t> part_of_region(region_label_.size(), -1);
  for (const Part& q : set_.parts) part_of_region[q.region] = q.index;
  auto keeps_clearance = [&](uint32_t inside, uint32_t outside, const Vec3& n_out) {
    if (inside >= part_of_region.size() || outside >= part_of_region.size()) return false;
    const int64_t p = part_of_region[inside], q = part_of_region[outside];
    if (p < 0 || q < 0) return false;
    const PartExtraction& pp = plan_.parts[static_cast<size_t>(p)];
    const PartExtraction& pq = plan_.parts[static_cast<size_t>(q)];
    const bool p_first = pp.order < pq.order;
    // A part the loop gave up on leaves by no direction: there is no
    // clearance of its to keep (the LQFP's float32-flat faces at a triple
    // curve of such a part were refused here, and delivered degenerate).
    if (!failure_[static_cast<size_t>(p_first ? p : q)].empty()) return true;
    const Vec3& d = p_first ? pp.direction : pq.direction;
    const double c = p_first ? -dot(d, n_out) : dot(d, n_out);
    return c >= opt_.min_clearance;
  };
  auto done = tet_edit::collapse_short_edges(tets_, tet_region_, co, ctx_, keeps_clearance);
  if (!done.ok()) {
    if (done.error().code == ErrorCode::kCancelled) return done.error();
    return restore(done.error().message);
  }
  plan_.short_edges_left = done->refused;
  plan_.small_angle_faces = done->small_angle_faces;
  plan_.small_angle_left = done->small_angle_left;
  if (done->collapsed == 0) return {};
  auto fresh = detail::rebuild_parts(tets_, tet_region_, region_label_, ctx_);
  if (!fresh.ok()) {
    if (fresh.error().code == ErrorCode::kCancelled) return fresh.error();
    return restore(fresh.error().message);
  }
  if (fresh->parts.size() != set_.parts.size()) return restore("a part vanished");
  VerifyOptions vo;
  vo.self_intersections = false;
  std::vector<char> valid(fresh->parts.size(), 0);
  std::vector<std::string> defect(fresh->parts.size());
  tbb::parallel_for(size_t{0}, fresh->parts.size(), [&](size_t i) {
    const PartCheck pc = check_part(fresh->parts[i], vo);
    valid[i] = fresh->parts[i].region == set_.parts[i].region && valid_solid(pc) && pc.single_label;
    if (!valid[i]) defect[i] = pc.message.empty() ? "part " + std::to_string(i) + " changed region" : pc.message;
  });
  for (size_t i = 0; i < valid.size(); ++i)
    if (!valid[i]) {
      // A guard: should the longer collapses of the relative threshold and
      // the small-angle pass leave a part invalid (an outer face of another
      // label, before collapse.cpp's outer_owners_stay), the step is redone
      // with the 2 µm edges only (report: small_angle_faces 0), with a warning.
      if (!short_edges_only && (co.min_edge_rel > 0 || co.min_angle_deg > 0) && co.min_edge_mm > 0) {
        ctx_.warn("extraction: the small-angle collapses were undone (" + defect[i] + ")");
        tets_ = std::move(saved);
        tet_region_ = std::move(saved_region);
        plan_.small_angle_faces = plan_.small_angle_left = 0;
        return collapse(true);
      }
      return restore("part " + std::to_string(i) + " would not be a valid solid of its one label");
    }
  before_collapse_ = {std::move(saved), std::move(saved_region), std::move(set_)};
  set_ = std::move(*fresh);
  plan_.collapsed_edges = done->collapsed;
  plan_.unblocked_edges = done->unblocked;
  plan_.collapse_flips = done->flips;
  return {};
}

// Verification: each part against the parts after it, by the standalone
// test on the final meshes (later splits refined some of them).
Status ExtractionLoop::verify() {
  lap_start_ = std::chrono::steady_clock::now();
  const auto& order = plan_.extraction_order;
  // The parts' checks are independent of each other: in parallel, then read in order.
  if (Status s = ctx_.check(); !s) return s;
  std::vector<ExtractabilityCheck> checks(order.size());
  part_faces_.prepare(set_, order);
  const size_t reused_before = part_faces_.reused_verdicts();
  tbb::parallel_for(size_t{0}, order.size(), [&](size_t k) {
    std::vector<uint32_t> after(order.begin() + static_cast<std::ptrdiff_t>(k) + 1, order.end());
    checks[k] = check_extractable_with(set_, order[k], plan_.parts[order[k]].direction, after, &part_faces_);
  });
  size_t verified = 0;
  std::string first_problem;
  for (size_t k = 0; k < order.size(); ++k) {
    if (Status s = ctx_.check(); !s) return s;
    if (verify_part(k, std::move(checks[k]), first_problem)) ++verified;
  }
  plan_.reused_checks = part_faces_.reused_verdicts() - reused_before;
  std::sort(plan_.unextractable.begin(), plan_.unextractable.end());
  plan_.assembly_order.assign(order.rbegin(), order.rend());
  SurroundGraph final_graph = build_surround_graph(set_, opt_.surround_min_convexity);
  for (const auto& e : final_graph.edges) plan_.surround.push_back({e.outer, e.inner, e.convexity});
  plan_.verified = verified == order.size() && order.size() == set_.parts.size();
  plan_.message = std::to_string(verified) + " of " + std::to_string(set_.parts.size()) +
                  " parts verified extractable in order after " + std::to_string(plan_.splits.size()) +
                  " splits";
  if (!plan_.verified) {
    plan_.message += "; unextractable:";
    for (uint32_t p : plan_.unextractable) plan_.message += " " + std::to_string(p);
    plan_.message += " (" + first_problem + ")";
  }
  ctx_.progress("extract", 1.0);
  lap(plan_.step_seconds.verify);
  return {};
}

// The k-th part of the order against the parts after it, from its check.
bool ExtractionLoop::verify_part(size_t k, ExtractabilityCheck chk, std::string& first_problem) {
  const auto& order = plan_.extraction_order;
  const uint32_t p = order[k];
  std::vector<uint32_t> after(order.begin() + static_cast<std::ptrdiff_t>(k) + 1, order.end());
  PartExtraction& pe = plan_.parts[p];
  if (!chk.ok() && failure_[p].empty()) {
    // A later split refined the meshes: search again on the final ones.
    LazyScene scene(set_, after, &part_faces_);
    Search s = search_direction(set_, p, after, scene, sphere_, opt_);
    if (s.found) {
      ExtractabilityCheck again = check_extractable_with(set_, p, s.direction, after, &part_faces_);
      if (again.ok()) pe.direction = s.direction, pe.clearance = s.clearance, chk = again;
    }
  }
  pe.verified = chk.ok() && failure_[p].empty() && chk.min_clearance >= opt_.min_clearance;
  if (pe.verified) return true;
  pe.problem = !failure_[p].empty() ? failure_[p]
               : !chk.ok()          ? chk.message
                                    : "clearance " + std::to_string(chk.min_clearance) +
                                          " below min_clearance";
  if (failure_[p].empty()) plan_.unextractable.push_back(p);
  if (first_problem.empty()) first_problem = "part " + std::to_string(p) + ": " + pe.problem;
  return false;
}

}  // namespace

Result<LoopOutcome> run_loop(TetMesh& tets, std::vector<uint32_t>& tet_region,
                             std::vector<uint32_t>& region_label, PartSet& set,
                             const ExtractOptions& opt, const LoopChoices& choices, Context& ctx) {
  ExtractionLoop loop(tets, tet_region, region_label, set, opt, choices, ctx);
  auto plan = loop.run();
  if (!plan.ok()) return plan.error();
  return LoopOutcome{std::move(*plan), loop.abandoned()};
}

}  // namespace volseg::extract
