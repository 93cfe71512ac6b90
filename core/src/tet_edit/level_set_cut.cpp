#include "tet_edit/level_set_cut.h"

#include <algorithm>
#include <cmath>
#include <string>

#include "tet_edit/edge_bisection.h"

namespace volseg::tet_edit {
namespace {

constexpr int kEdge[6][2] = {{0, 1}, {0, 2}, {0, 3}, {1, 2}, {1, 3}, {2, 3}};

bool crosses(double a, double b) { return (a < 0 && b > 0) || (a > 0 && b < 0); }


// The edges of `cuts` a round of splits left, listed as crossing_edges would
// list them on the mesh now (by the first active tet holding each, then its
// local edge), without a pass over the mesh: a split only makes edges to the
// new vertex, which is on the zero set, so the crossing edges after a round
// are those it skipped (done is a subsequence of cuts, in its order).
void crossings_left(const TetMesh& m, const EdgeSplitter& splitter, const std::vector<uint32_t>& tag,
                    const std::function<bool(uint32_t)>& active, const std::vector<EdgeCut>& done,
                    std::vector<EdgeCut>& cuts) {
  std::vector<std::pair<uint64_t, EdgeCut>> left;
  std::vector<uint32_t> around;
  size_t j = 0;
  for (const EdgeCut& c : cuts) {
    if (j < done.size() && done[j].p == c.p && done[j].q == c.q) {
      ++j;
      continue;
    }
    splitter.tets_of_edge(c.p, c.q, around);
    for (uint32_t t : around) {
      if (!active(tag[t])) continue;
      const auto& q = m.tets[t];
      for (int e = 0; e < 6; ++e) {
        const uint32_t a = q[kEdge[e][0]], b = q[kEdge[e][1]];
        if ((a == c.p && b == c.q) || (a == c.q && b == c.p)) left.push_back({6 * static_cast<uint64_t>(t) + e, c});
      }
      break;
    }
  }
  std::sort(left.begin(), left.end(), [](const auto& x, const auto& y) { return x.first < y.first; });
  cuts.clear();
  for (const auto& [key, c] : left) cuts.push_back(c);
}

}  // namespace

void crossing_edges(const TetMesh& m, const std::vector<double>& f, const std::vector<uint32_t>& tag,
                    const std::function<bool(uint32_t)>& active, std::vector<EdgeCut>& out) {
  out.clear();
  std::vector<uint64_t> seen;
  for (uint32_t t = 0; t < m.tets.size(); ++t) {
    if (!active(tag[t])) continue;
    for (const auto& e : kEdge) {
      uint32_t p = m.tets[t][e[0]], q = m.tets[t][e[1]];
      if (!crosses(f[p], f[q])) continue;
      if (p > q) std::swap(p, q);
      out.push_back({p, q, f[p] / (f[p] - f[q])});
      seen.push_back((static_cast<uint64_t>(p) << 32) | q);
    }
  }
  // Keep the first occurrence of each edge.
  std::vector<size_t> order(out.size());
  for (size_t i = 0; i < order.size(); ++i) order[i] = i;
  std::stable_sort(order.begin(), order.end(), [&](size_t a, size_t b) { return seen[a] < seen[b]; });
  std::vector<uint8_t> keep(out.size(), 0);
  for (size_t i = 0; i < order.size(); ++i)
    if (i == 0 || seen[order[i]] != seen[order[i - 1]]) keep[order[i]] = 1;
  size_t n = 0;
  for (size_t i = 0; i < out.size(); ++i)
    if (keep[i]) out[n++] = out[i];
  out.resize(n);
}

int tet_side(const TetMesh& m, const std::vector<double>& f, uint32_t t) {
  bool pos = false, neg = false;
  for (uint32_t v : m.tets[t]) pos |= f[v] > 0, neg |= f[v] < 0;
  return pos ? 1 : neg ? -1 : 0;
}

Result<LevelSetCutStats> cut_level_set(TetMesh& m, std::vector<double>& f, std::vector<uint32_t>& tag,
                                       const std::function<bool(uint32_t)>& active,
                                       const std::vector<uint8_t>& locked,
                                       const std::function<void(uint32_t, uint32_t, double, uint32_t)>& on_new_vertex,
                                       const LevelSetCutOptions& o, Context& ctx) {
  LevelSetCutStats st;
  if (f.size() != m.positions.size() || tag.size() != m.tets.size() ||
      locked.size() > m.positions.size())
    return make_error(ErrorCode::kInternal, "level-set cut: " + std::to_string(f.size()) + " values and " +
                                                std::to_string(tag.size()) + " tags for " +
                                                std::to_string(m.positions.size()) + " vertices and " +
                                                std::to_string(m.tets.size()) + " tets");
  auto is_locked = [&](uint32_t v) { return !locked.empty() && v < locked.size() && locked[v]; };
  std::vector<EdgeCut> cuts, done;
  // Snapping first: an end put at 0 uncrosses every edge through it, so one
  // pass in the edges' order decides; the cuts left are at least ε from
  // either unlocked end.
  crossing_edges(m, f, tag, active, cuts);
  if (o.feature.snaps_along_edges()) {
    for (const EdgeCut& c : cuts) {
      if (!crosses(f[c.p], f[c.q])) continue;
      const int end = snap_end(m.positions[c.p], m.positions[c.q], f[c.p], f[c.q], o.feature);
      if (end < 0) continue;
      const uint32_t v = end == 0 ? c.p : c.q;
      // A locked end keeps its value unless that is zero up to rounding
      // (an exact cut there would make a tet of no volume).
      if (is_locked(v) && std::fabs(f[v]) > 1e-12 * (std::fabs(f[c.p]) + std::fabs(f[c.q]))) continue;
      f[v] = 0;
      ++st.snapped;
    }
  }
  // Snapping only uncrosses edges: the crossing edges left are those of the
  // list still crossing, in the same order (what a second scan would list).
  cuts.erase(std::remove_if(cuts.begin(), cuts.end(), [&](const EdgeCut& c) { return !crosses(f[c.p], f[c.q]); }),
             cuts.end());
  EdgeSplitter splitter(m, &tag);
  for (;;) {
    if (Status s = ctx.check(); !s) return s.error();
    if (cuts.empty()) break;
    if (st.rounds == o.max_rounds)
      return make_error(ErrorCode::kInternal, "level-set cut: " + std::to_string(cuts.size()) +
                                                  " edges still cross after " + std::to_string(st.rounds) +
                                                  " rounds; first: " + std::to_string(cuts[0].p) + "-" +
                                                  std::to_string(cuts[0].q));
    ++st.rounds;
    const uint32_t first_new = static_cast<uint32_t>(m.positions.size());
    const size_t n = splitter.split(cuts, &done);
    for (size_t k = 0; k < n; ++k) {
      f.push_back(0);
      if (on_new_vertex) on_new_vertex(done[k].p, done[k].q, done[k].t, first_new + static_cast<uint32_t>(k));
    }
    st.edges_cut += n;
    crossings_left(m, splitter, tag, active, done, cuts);
  }
  return st;
}

}  // namespace volseg::tet_edit
