// The guards every move passes (Algorithm 1 lines 13-17 and the tiling
// argument): the thickness rule, with backtracking, then the inversion guard
// that keeps every tet around a moved vertex positive.
#include <CGAL/Exact_predicates_inexact_constructions_kernel.h>
#include <tbb/blocked_range.h>
#include <tbb/enumerable_thread_specific.h>

#include <algorithm>
#include <atomic>
#include <limits>

#include "smooth/smoother.h"

namespace volseg::smooth {

bool positively_oriented(const Vec3& a, const Vec3& b, const Vec3& c, const Vec3& d) {
  using K = CGAL::Exact_predicates_inexact_constructions_kernel;
  return CGAL::orientation(K::Point_3(a[0], a[1], a[2]), K::Point_3(b[0], b[1], b[2]),
                           K::Point_3(c[0], c[1], c[2]), K::Point_3(d[0], d[1], d[2])) ==
         CGAL::POSITIVE;
}

bool Smoother::tet_ok(uint32_t t) const {
  const auto& q = tets_.tets[t];
  const Vec3 &a = pos_[q[0]], &b = pos_[q[1]], &c = pos_[q[2]], &d = pos_[q[3]];
  const double vol = dot(sub(b, a), cross(sub(c, a), sub(d, a))) / 6;
  if (!(vol > o_.min_volume_ratio * vol0_[t])) return false;
  // Exact sign: a positive tet in floating point that is flat in exact arithmetic would
  // give parts that touch.
  return positively_oriented(a, b, c, d);
}

void Smoother::count_reject(uint32_t v, bool thickness) {
  switch (role_[v]) {
    case kFree:
      (thickness ? stats_.interfaces[owner_[v]].thickness_rejections
                 : stats_.interfaces[owner_[v]].inversion_rejections)++;
      break;
    case kJunctionCurve:
      (thickness ? stats_.junction_thickness_rejections : stats_.junction_inversion_rejections)++;
      break;
    default:
      stats_.interior_inversion_rejections++;
      break;
  }
}

Status Smoother::apply(std::vector<Move>& moves, bool thickness) {
  const bool check_thickness = thickness && o_.min_thickness_mm > 0;
  const uint32_t max_halvings = o_.backtracking;
  // Algorithm 1 lines 13-17: a vertex whose new position would leave the
  // offset volume (closer than min_thickness to the outer surface) keeps its
  // previous position. With allow_moves_away a vertex already too close may
  // still move if it gets no closer, so no vertex ever starts violating; with
  // backtracking the move is first halved up to `backtracking` times.
  const size_t nm = moves.size();
  std::vector<Vec3> old(nm);
  std::vector<double> nd(nm, std::numeric_limits<double>::infinity());
  std::vector<uint8_t> nexact(nm, 0);
  std::vector<uint32_t> halvings(nm, 0);
  std::vector<uint8_t> keep(nm, 1);
  for (size_t k = 0; k < nm; ++k) old[k] = pos_[moves[k].vertex];
  // May the vertex go from old[k] to `to`? Distance is 1-Lipschitz, so
  // dist(to) >= dist(old) - |to - old| settles most cases without a query
  // (queries from deep inside are slow: every triangle is almost as far).
  auto accept = [&](size_t k, const Vec3& to, double& d_out, uint8_t& exact_out) {
    const uint32_t v = moves[k].vertex;
    const double step = norm(sub(to, old[k]));
    if (dist_[v] - step >= o_.min_thickness_mm) {
      d_out = dist_[v] - step;
      exact_out = 0;
      return true;
    }
    d_out = distance_(to);
    exact_out = 1;
    if (d_out >= o_.min_thickness_mm) return true;
    if (!o_.allow_moves_away) return false;
    const double from = exact_[v] ? dist_[v] : distance_(old[k]);
    return d_out >= from;
  };
  if (check_thickness) {
    for_each(nm, [&](size_t k) {
      for (uint32_t h = 0; h <= max_halvings; ++h) {
        if (accept(k, moves[k].to, nd[k], nexact[k])) {
          halvings[k] = h;
          return;
        }
        moves[k].to = add(old[k], scale(sub(moves[k].to, old[k]), 0.5));
      }
      keep[k] = 0;
    });
    for (size_t k = 0; k < nm; ++k) {
      if (halvings[k] || !keep[k]) thick_hit_[moves[k].vertex] = 1;
      if (!keep[k]) count_reject(moves[k].vertex, true);
    }
  }
  std::vector<uint32_t> moved;
  for (size_t k = 0; k < nm; ++k) {
    if (!keep[k]) continue;
    const uint32_t v = moves[k].vertex;
    pos_[v] = moves[k].to;
    move_index_[v] = static_cast<uint32_t>(k);
    moved.push_back(v);
  }
  // Inversion guard: every tet around a moved vertex must stay positive (and
  // above min_volume_ratio of its initial volume); otherwise the moved
  // vertices of that tet are pulled back (halved, then reverted). Only tets
  // around changed vertices are checked again; each vertex changes at most
  // backtracking + 1 times, so this ends, in the state before the call at worst.
  // The tets around verts, each checked once (the first thread to stamp it
  // checks it), in parallel; bad_tets gets those that fail, in no particular
  // order: only the set is used (the vertices pulled back are sorted below).
  std::vector<uint32_t> bad_tets;
  tbb::enumerable_thread_specific<std::vector<uint32_t>> bad_local;
  auto check_around = [&](const std::vector<uint32_t>& verts) {
    const uint32_t st = ++stamp_;
    for (std::vector<uint32_t>& l : bad_local) l.clear();
    auto range = [&](size_t b, size_t e) {
      std::vector<uint32_t>& out = bad_local.local();
      for (size_t i = b; i < e; ++i)
        for (uint32_t k = vt_off_[verts[i]]; k < vt_off_[verts[i] + 1]; ++k) {
          const uint32_t t = vt_[k];
          if (std::atomic_ref<uint32_t>(tet_stamp_[t]).exchange(st, std::memory_order_relaxed) != st && !tet_ok(t))
            out.push_back(t);
        }
    };
    if (parallel() && verts.size() > 256)
      tbb::parallel_for(tbb::blocked_range<size_t>(0, verts.size(), 256),
                        [&](const tbb::blocked_range<size_t>& r) { range(r.begin(), r.end()); });
    else
      range(0, verts.size());
    bad_tets.clear();
    for (const std::vector<uint32_t>& l : bad_local) bad_tets.insert(bad_tets.end(), l.begin(), l.end());
  };
  check_around(moved);
  std::vector<uint32_t> changed;
  std::vector<Vec3> trial;
  std::vector<double> trial_d;
  std::vector<uint8_t> trial_exact, trial_ok;
  while (!bad_tets.empty()) {
    if (Status s = ctx_.check(); !s.ok()) {
      for (uint32_t v : moved) move_index_[v] = kNone;
      return s;
    }
    changed.clear();
    ++stamp_;  // marks vertices already pulled back in this round
    for (uint32_t t : bad_tets)
      for (uint32_t v : tets_.tets[t])
        if (move_index_[v] != kNone && vertex_stamp_[v] != stamp_) vertex_stamp_[v] = stamp_, changed.push_back(v);
    if (changed.empty()) break;
    std::sort(changed.begin(), changed.end());
    trial.resize(changed.size());
    trial_d.assign(changed.size(), std::numeric_limits<double>::infinity());
    trial_exact.assign(changed.size(), 0);
    trial_ok.assign(changed.size(), 0);
    for_each(changed.size(), [&](size_t j) {
      const uint32_t v = changed[j], k = move_index_[v];
      if (halvings[k] >= max_halvings) return;
      trial[j] = add(old[k], scale(sub(pos_[v], old[k]), 0.5));
      trial_ok[j] = !check_thickness || accept(k, trial[j], trial_d[j], trial_exact[j]);
    });
    for (size_t j = 0; j < changed.size(); ++j) {
      const uint32_t v = changed[j], k = move_index_[v];
      if (trial_ok[j]) {
        pos_[v] = trial[j];
        nd[k] = trial_d[j];
        nexact[k] = trial_exact[j];
        halvings[k]++;
      } else {
        pos_[v] = old[k];
        move_index_[v] = kNone;
        count_reject(v, false);
      }
    }
    check_around(changed);
  }
  for (uint32_t v : moved) {
    const uint32_t k = move_index_[v];
    if (k == kNone) continue;
    move_index_[v] = kNone;
    moved_ever_[v] = 1;
    if (check_thickness) dist_[v] = nd[k], exact_[v] = nexact[k];
  }
  return {};
}


}  // namespace volseg::smooth
