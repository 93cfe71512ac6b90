// Edge removal, the n-to-2n-4 flip (tet_edit/flips.h): the n tets around an
// interior edge ab of one region become a fan from a and a fan from b over a
// triangulation of the edge's ring, chosen by Shewchuk's dynamic program
// (the triangulation whose worst tet is best; "Two Discrete Optimization
// Algorithms for the Topological Improvement of Tetrahedral Meshes", 2002).
// n = 3 is the 3-2 flip, n = 4 the 4-4 flip. Part of the Collapser.
#include <algorithm>
#include <array>
#include <limits>

#include "tet_edit/collapser.h"

namespace volseg::tet_edit::detail {

namespace {

// Larger rings are left: the program is cubic, and a ring of 10 makes 16 tets.
constexpr size_t kMaxRing = 10;

// (p, q) with (a, b, p, q) an even permutation of tt (so as positive).
std::array<uint32_t, 2> ring_pair(const std::array<uint32_t, 4>& tt, uint32_t a, uint32_t b) {
  const std::array<uint32_t, 3> f = opposite_face(tt, a);  // (a, f0, f1, f2) even
  if (f[0] == b) return {f[1], f[2]};
  if (f[1] == b) return {f[2], f[0]};
  return {f[0], f[1]};
}

}  // namespace

// The tets at edge ab and its ring r0 .. r(n-1), each (a, b, ri, ri+1)
// positive; false unless the ring is closed (ab interior) and 3 ≤ n ≤ kMaxRing.
bool Collapser::edge_ring(uint32_t a, uint32_t b, std::vector<uint32_t>& ring, std::vector<uint32_t>& tets) const {
  tets.clear(), ring.clear();
  std::vector<std::array<uint32_t, 2>> pairs;
  for (uint32_t t : star_[a])
    if (has(m_.tets[t], b)) tets.push_back(t), pairs.push_back(ring_pair(m_.tets[t], a, b));
  const size_t n = tets.size();
  if (n < 3 || n > kMaxRing) return false;
  std::vector<uint32_t> order{0};  // the tets in ring order
  std::vector<char> used(n, 0);
  used[0] = 1;
  ring.push_back(pairs[0][0]);
  while (ring.size() < n) {
    const uint32_t at = pairs[order.back()][1];
    size_t next = n;
    for (size_t i = 0; i < n; ++i)
      if (!used[i] && pairs[i][0] == at) next = i;
    if (next == n) return false;
    used[next] = 1, order.push_back(static_cast<uint32_t>(next)), ring.push_back(at);
  }
  if (pairs[order.back()][1] != ring[0]) return false;
  for (size_t i = 0; i < n; ++i) order[i] = tets[order[i]];
  tets = order;
  return true;
}

// The program over the ring's sub-polygons: best[i][j], the best worst tet
// of the two fans over a triangulation of ri .. rj (i < j), with the apex k
// chosen for the triangle on ri rj. Triangle (i, k, j) gives the tets
// (a, ri, rk, rj) and (b, ri, rj, rk).
// Two cuts leave the chosen triangulation as the full program's, and so
// every flip made or refused as before; they spare most quality evaluations
// (each an exact orientation and ten norms), which were most of the flips'
// cost: 1.4 M edge removals tried on scaling-elephant-1200k, 60 % refused.
//   - An apex k is not evaluated further once a bound of its value (the
//     sub-polygons' best, then one of its two tets) is no better than the
//     best apex so far: its value could not be strictly better.
//   - A tet below `lowest`, under every new tet's floor in replace_tets (the
//     worst old tet's quality, or kFlatFraction, less a margin for the
//     rounding of the floor), is dropped: a triangulation with it is refused
//     anyway, and the best one without it, if the best overall has it, has
//     a worse value still, so it is refused too.
// The one-region rule is read before the program, which it does not need.
bool Collapser::remove_edge(uint32_t a, uint32_t b) {
  std::vector<uint32_t> r, tets;
  if (!edge_ring(a, b, r, tets)) return false;
  double worst = 0;
  if (!one_cluster(tets, worst)) return false;
  const double lowest = std::min(worst, kFlatFraction) * (1 - 1e-9);
  const size_t n = r.size();
  const double inf = std::numeric_limits<double>::infinity();
  std::array<std::array<double, kMaxRing>, kMaxRing> best;
  std::array<std::array<size_t, kMaxRing>, kMaxRing> apex{};
  for (auto& row : best) row.fill(inf);
  auto good = [&](double q, double bar) { return q >= lowest && q > bar; };
  for (size_t span = 2; span < n; ++span)
    for (size_t i = 0; i + span < n; ++i) {
      const size_t j = i + span;
      double& top = best[i][j];
      top = -inf;
      for (size_t k = i + 1; k < j; ++k) {
        double q = std::min(best[i][k], best[k][j]);
        if (!good(q, top)) continue;
        q = std::min(q, quality({a, r[i], r[k], r[j]}));
        if (!good(q, top)) continue;
        q = std::min(q, quality({b, r[i], r[j], r[k]}));
        if (good(q, top)) top = q, apex[i][j] = k;
      }
    }
  if (!(best[0][n - 1] > 0)) return false;
  std::vector<std::array<uint32_t, 4>> fresh;
  fresh.reserve(2 * n - 4);
  std::vector<std::array<size_t, 2>> todo{{0, n - 1}};
  while (!todo.empty()) {
    const auto [i, j] = todo.back();
    todo.pop_back();
    if (j < i + 2) continue;
    const size_t k = apex[i][j];
    // A diagonal of the ring already an edge elsewhere (or the 3-2 flip's
    // face already a face) would make the mesh non-manifold.
    if ((j - i < n - 1 && edge_exists(r[i], r[j])) || (n == 3 && face_exists(r[0], r[1], r[2]))) return false;
    fresh.push_back({a, r[i], r[k], r[j]});
    fresh.push_back({b, r[i], r[j], r[k]});
    todo.push_back({i, k}), todo.push_back({k, j});
  }
  return replace_tets(tets, fresh);
}

}  // namespace volseg::tet_edit::detail
