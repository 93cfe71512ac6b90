// The collapse step's pass for the short edges that no collapse of one end
// onto the other is allowed (tet_edit/collapse.h): one end collapsed onto
// another of its neighbours instead, so the edge goes with it. What the
// passes before leave below 1 µm are (docs/method.md, "Short edges left"):
//   - cuts across an input triangle near its sharp corner, both ends on the
//     triangle's two edges there: each end may move only along its own
//     input edge, not onto the other end, but it may move along its edge
//     onto the corner;
//   - edges at a vertex where three or more regions meet, whose other end
//     would turn over more than four tets: the end on one interface may move
//     along it onto another vertex;
//   - an exact cut passing within 1 µm of an input corner: the end off the
//     corner may move onto it once the cut's point on the corner's input
//     edge is there (clear_way).
// Each try is a collapse under every rule (flips included), so nothing of
// what the step keeps changes. Part of the Collapser (tet_edit/collapser.h).
#include <algorithm>
#include <utility>
#include <vector>

#include "tet_edit/collapser.h"

namespace volseg::tet_edit::detail {

// clear_way moves corners at most this many min_edge_mm onto b.
constexpr double kClearReach = 4;

// The distinct edges of alive tets below min_edge_mm.
std::vector<std::pair<uint32_t, uint32_t>> Collapser::edges_below_min() const {
  std::vector<std::pair<uint32_t, uint32_t>> out;
  for (uint32_t t = 0; t < m_.tets.size(); ++t) {
    if (dead_[t]) continue;
    const auto& tt = m_.tets[t];
    for (const auto& e : kEdge) {
      const uint32_t a = tt[e[0]], b = tt[e[1]];
      if (length(a, b) < o_.min_edge_mm) out.push_back({std::min(a, b), std::max(a, b)});
    }
  }
  std::sort(out.begin(), out.end());
  out.erase(std::unique(out.begin(), out.end()), out.end());
  return out;
}

// Collapses a onto its nearest neighbour other than b that every rule
// allows; true when made.
bool Collapser::collapse_away(uint32_t a, uint32_t b) {
  std::vector<std::pair<double, uint32_t>> near;
  for (uint32_t t : star_[a])
    for (uint32_t w : m_.tets[t])
      if (w != a && w != b) near.push_back({length(a, w), w});
  std::sort(near.begin(), near.end());
  near.erase(std::unique(near.begin(), near.end()), near.end());
  for (const auto& [len, c] : near)
    if (collapse_edge(a, c)) return true;
  return false;
}

// The corners near b of the tets that refuse the collapse of a onto b
// (they would turn over or go flat), each collapsed onto b first, then a
// onto b; both undone unless both are made. An exact cut passing within
// 1 µm of an input corner b leaves a on an outer edge at b and the cut's
// point c on b's input edge a little further: the tets (a, c, x, y) with
// c, x on that edge go flat when a moves onto b, but not once c is there
// (fandisk at 300k tets with the level set, a carving's cut).
bool Collapser::clear_way(uint32_t a, uint32_t b) {
  std::vector<uint32_t> near;
  for (uint32_t t : blockers(a, b))
    for (uint32_t w : m_.tets[t])
      if (w != a && length(w, b) < kClearReach * o_.min_edge_mm) near.push_back(w);
  std::sort(near.begin(), near.end());
  near.erase(std::unique(near.begin(), near.end()), near.end());
  for (uint32_t c : near) {
    Journal j = save({a, b, c});
    open_.push_back(&j);
    ++defer_;
    const bool made = collapse_edge(c, b) && collapse_edge(a, b);
    open_.pop_back();
    --defer_;
    if (made) {
      commit();
      return true;
    }
    restore(j);
  }
  return false;
}

Status Collapser::collapse_ends_elsewhere(Context& ctx) {
  if (!(o_.min_edge_mm > 0)) return {};
  for (const auto& [a, b] : edges_below_min()) {
    if (Status s = ctx.check(); !s) return s;
    if (!edge_exists(a, b) || length(a, b) >= o_.min_edge_mm) continue;  // gone with an earlier one
    if (collapse_away(a, b) || collapse_away(b, a) || clear_way(a, b) || clear_way(b, a)) ++result.collapsed_away;
  }
  return drain(ctx);  // the short edges the collapses made
}

}  // namespace volseg::tet_edit::detail
