// The guards every move passes (Algorithm 1 lines 13-17 and the tiling
// argument): the thickness rule, with backtracking, then the inversion guard
// that keeps every tet around a moved vertex positive (tet_guard.h's test).
#include <CGAL/Exact_predicates_inexact_constructions_kernel.h>

#include <algorithm>
#include <limits>

#include "smooth/smoother.h"

namespace volseg::smooth {

bool positively_oriented(const Vec3& a, const Vec3& b, const Vec3& c, const Vec3& d) {
  using K = CGAL::Exact_predicates_inexact_constructions_kernel;
  return CGAL::orientation(K::Point_3(a[0], a[1], a[2]), K::Point_3(b[0], b[1], b[2]),
                           K::Point_3(c[0], c[1], c[2]), K::Point_3(d[0], d[1], d[2])) ==
         CGAL::POSITIVE;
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

// May v go from `from` to `to`? Distance is 1-Lipschitz, so dist(to) >=
// dist(from) - |to - from| settles most cases without a query (queries from
// deep inside are slow: every triangle is almost as far). d, exact: the
// distance at `to`, exact or (0) that lower bound.
bool Smoother::thickness_ok(uint32_t v, const Vec3& from, const Vec3& to, double& d, uint8_t& exact) const {
  const double step = norm(sub(to, from));
  if (dist_[v] - step >= o_.min_thickness_mm) {
    d = dist_[v] - step;
    exact = 0;
    return true;
  }
  d = distance_(to);
  exact = 1;
  if (d >= o_.min_thickness_mm) return true;
  if (!o_.allow_moves_away) return false;
  return d >= (exact_[v] ? dist_[v] : distance_(from));
}

// Algorithm 1 lines 13-17: a vertex whose new position would leave the
// offset volume (closer than min_thickness to the outer surface) keeps its
// previous position. With allow_moves_away a vertex already too close may
// still move if it gets no closer, so no vertex ever starts violating; with
// backtracking the move is first halved up to `backtracking` times.
void Smoother::thickness_filter(std::vector<Move>& moves, Pending& st) {
  for_each(moves.size(), [&](size_t k) {
    for (uint32_t h = 0; h <= o_.backtracking; ++h) {
      if (thickness_ok(moves[k].vertex, st.old[k], moves[k].to, st.dist[k], st.exact[k])) {
        st.halvings[k] = h;
        return;
      }
      moves[k].to = add(st.old[k], scale(sub(moves[k].to, st.old[k]), 0.5));
    }
    st.keep[k] = 0;
  });
  for (size_t k = 0; k < moves.size(); ++k) {
    if (st.halvings[k] || !st.keep[k]) thick_hit_[moves[k].vertex] = 1;
    if (!st.keep[k]) count_reject(moves[k].vertex, true);
  }
}

// Moves the kept vertices to their targets; returns them.
std::vector<uint32_t> Smoother::place(const std::vector<Move>& moves, const Pending& st) {
  std::vector<uint32_t> moved;
  for (size_t k = 0; k < moves.size(); ++k) {
    if (!st.keep[k]) continue;
    const uint32_t v = moves[k].vertex;
    pos_[v] = moves[k].to;
    move_index_[v] = static_cast<uint32_t>(k);
    moved.push_back(v);
  }
  return moved;
}

// One round of the inversion guard: the moved vertices of the bad tets are
// halved towards where they came from (with the thickness rule), or put back
// once halved `backtracking` times; changed gets them, sorted. False when no
// bad tet has a moved vertex.
bool Smoother::pull_back(const std::vector<uint32_t>& bad, bool check_thickness, Pending& st,
                         std::vector<uint32_t>& changed) {
  changed.clear();
  ++stamp_;  // marks vertices already pulled back in this round
  for (uint32_t t : bad)
    for (uint32_t v : guard_.tet(t).q)
      if (move_index_[v] != kNone && vertex_stamp_[v] != stamp_) vertex_stamp_[v] = stamp_, changed.push_back(v);
  if (changed.empty()) return false;
  std::sort(changed.begin(), changed.end());
  const size_t nc = changed.size();
  std::vector<Vec3> trial(nc);
  std::vector<double> trial_d(nc, std::numeric_limits<double>::infinity());
  std::vector<uint8_t> trial_exact(nc, 0), trial_ok(nc, 0);
  for_each(nc, [&](size_t j) {
    const uint32_t v = changed[j], k = move_index_[v];
    if (st.halvings[k] >= o_.backtracking) return;
    trial[j] = add(st.old[k], scale(sub(pos_[v], st.old[k]), 0.5));
    trial_ok[j] = !check_thickness || thickness_ok(v, st.old[k], trial[j], trial_d[j], trial_exact[j]);
  });
  for (size_t j = 0; j < nc; ++j) {
    const uint32_t v = changed[j], k = move_index_[v];
    if (trial_ok[j]) {
      pos_[v] = trial[j];
      st.dist[k] = trial_d[j];
      st.exact[k] = trial_exact[j];
      st.halvings[k]++;
    } else {
      pos_[v] = st.old[k];
      move_index_[v] = kNone;
      count_reject(v, false);
    }
  }
  return true;
}

Status Smoother::apply(std::vector<Move>& moves, bool thickness) {
  const bool check_thickness = thickness && o_.min_thickness_mm > 0;
  const size_t nm = moves.size();
  Pending st{std::vector<Vec3>(nm), std::vector<double>(nm, std::numeric_limits<double>::infinity()),
             std::vector<uint8_t>(nm, 0), std::vector<uint32_t>(nm, 0), std::vector<uint8_t>(nm, 1)};
  for (size_t k = 0; k < nm; ++k) st.old[k] = pos_[moves[k].vertex];
  if (check_thickness) thickness_filter(moves, st);
  const std::vector<uint32_t> moved = place(moves, st);
  // Inversion guard: every tet around a moved vertex must stay positive (and
  // above min_volume_ratio of its initial volume); otherwise the moved
  // vertices of that tet are pulled back. Only the tets around the vertices
  // pulled back are checked again; each vertex changes at most backtracking
  // + 1 times, so this ends, in the state before the call at worst.
  std::vector<uint32_t> bad, changed;
  guard_.failing(moved, pos_, in_check_, parallel(), bad);
  while (!bad.empty()) {
    if (Status s = ctx_.check(); !s.ok()) {
      for (uint32_t v : moved) move_index_[v] = kNone;
      return s;
    }
    if (!pull_back(bad, check_thickness, st, changed)) break;
    guard_.failing(changed, pos_, in_check_, parallel(), bad);
  }
  for (uint32_t v : moved) {
    const uint32_t k = move_index_[v];
    if (k == kNone) continue;
    move_index_[v] = kNone;
    moved_ever_[v] = 1;
    if (check_thickness) dist_[v] = st.dist[k], exact_[v] = st.exact[k];
  }
  return {};
}

}  // namespace volseg::smooth
