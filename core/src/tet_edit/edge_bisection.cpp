#include "tet_edit/edge_bisection.h"

#include <algorithm>

namespace volseg::tet_edit {

size_t bisect_edges(TetMesh& m, const std::vector<std::pair<uint32_t, uint32_t>>& list, std::vector<uint32_t>* reg) {
  std::vector<EdgeCut> cuts;
  cuts.reserve(list.size());
  for (auto [p, q] : list) cuts.push_back({p, q, 0.5});
  return split_edges(m, cuts, reg, nullptr);
}

size_t split_edges(TetMesh& m, const std::vector<EdgeCut>& list, std::vector<uint32_t>* reg,
                   std::vector<EdgeCut>* done_cuts) {
  const size_t nt0 = m.tets.size();
  std::vector<std::array<int32_t, 4>> bface(nt0, {-1, -1, -1, -1});  // boundary record per local face
  for (size_t i = 0; i < m.boundary.size(); ++i) bface[m.boundary[i].tet][m.boundary[i].local] = static_cast<int32_t>(i);
  const std::vector<BoundaryFace> records = m.boundary;
  // Tets around each vertex as they are before this call: a tet changed by an
  // earlier bisection here matters to edge (p, q) only if it held q too.
  std::vector<uint32_t> start(m.positions.size() + 1, 0), around;
  for (const auto& t : m.tets)
    for (uint32_t v : t) ++start[v + 1];
  for (size_t v = 0; v + 1 < start.size(); ++v) start[v + 1] += start[v];
  around.resize(start.back());
  {
    std::vector<uint32_t> fill(start.begin(), start.end() - 1);
    for (uint32_t t = 0; t < nt0; ++t)
      for (uint32_t v : m.tets[t]) around[fill[v]++] = t;
  }
  std::vector<uint8_t> touched(nt0, 0);
  std::vector<uint32_t> original_q;  // per ring tet: whether its original held q
  std::vector<uint32_t> ring, child;
  std::vector<std::array<uint32_t, 4>> original;  // tets as they were, only for touched ones
  std::vector<int64_t> original_of(nt0, -1);
  auto had = [&](uint32_t u, uint32_t v) {
    const auto& t = original_of[u] >= 0 ? original[original_of[u]] : m.tets[u];
    return std::find(t.begin(), t.end(), v) != t.end();
  };
  size_t done = 0;
  if (done_cuts) done_cuts->clear();
  for (const EdgeCut& cut : list) {
    const uint32_t p = cut.p, q = cut.q;
    if (p == q || p + 1 >= start.size() || q + 1 >= start.size()) continue;
    ring.clear();
    bool busy = false;
    for (uint32_t k = start[p]; k < start[p + 1] && !busy; ++k) {
      const uint32_t u = around[k];
      if (!had(u, q)) continue;
      if (touched[u]) busy = true;  // its children hold (p, q) in ways `around` does not know
      ring.push_back(u);
    }
    if (busy || ring.empty()) continue;
    const Vec3& a = m.positions[p];
    const Vec3& b = m.positions[q];
    const uint32_t mid = static_cast<uint32_t>(m.positions.size());
    const double at = cut.t, s = 1 - cut.t;  // at = 0.5: exactly the midpoint 0.5 * (a + b)
    m.positions.push_back({s * a[0] + at * b[0], s * a[1] + at * b[1], s * a[2] + at * b[2]});
    if (done_cuts) done_cuts->push_back(cut);
    child.assign(ring.size(), 0);
    const size_t first_child = m.tets.size();
    for (size_t i = 0; i < ring.size(); ++i) {
      const uint32_t u = ring[i];
      touched[u] = 1;
      original_of[u] = static_cast<int64_t>(original.size());
      original.push_back(m.tets[u]);
      child[i] = static_cast<uint32_t>(first_child + i);
      auto keep_p = m.tets[u];
      auto fp = bface[u];
      const int ip = static_cast<int>(std::find(keep_p.begin(), keep_p.end(), p) - keep_p.begin());
      const int iq = static_cast<int>(std::find(keep_p.begin(), keep_p.end(), q) - keep_p.begin());
      // Moving a vertex to a point of its edge keeps the orientation. The
      // child keeping q stays at u (p -> mid, keeps the face opposite p); the
      // child keeping p is appended (q -> mid, keeps the face opposite q).
      keep_p[iq] = mid;
      fp[ip] = -1;  // the new face {mid, s1, s2} between the children
      m.tets[u][ip] = mid;
      bface[u][iq] = -1;
      m.tets.push_back(keep_p);
      if (reg) reg->push_back((*reg)[u]);
      bface.push_back(fp);
      m.neighbors.push_back({-1, -1, -1, -1});
    }
    // Neighbours: across the new face the two children; the face opposite q
    // moves to the appended child; the halves of the faces through (p, q)
    // pair with the matching children of the ring tets across them.
    for (size_t i = 0; i < ring.size(); ++i) {
      const uint32_t u = ring[i], w = child[i];
      const auto nbs = m.neighbors[u];
      const auto& t = m.tets[w];
      const int ip = static_cast<int>(std::find(t.begin(), t.end(), p) - t.begin());
      const int iq = static_cast<int>(std::find(t.begin(), t.end(), mid) - t.begin());
      for (int f = 0; f < 4; ++f) {
        if (f == ip) {
          m.neighbors[w][f] = static_cast<int32_t>(u);
        } else if (f == iq) {
          m.neighbors[u][f] = static_cast<int32_t>(w);
          m.neighbors[w][f] = nbs[f];
          if (nbs[f] >= 0) {
            for (int32_t& back : m.neighbors[nbs[f]])
              if (back == static_cast<int32_t>(u)) back = static_cast<int32_t>(w);
          }
        } else if (nbs[f] >= 0) {
          const auto it = std::find(ring.begin(), ring.end(), static_cast<uint32_t>(nbs[f]));
          m.neighbors[w][f] = it == ring.end() ? -1 : static_cast<int32_t>(child[it - ring.begin()]);
        }
      }
    }
    ++done;
  }
  if (done == 0) return 0;
  m.boundary.clear();
  m.tet_labels.assign(m.tets.size(), kNoLabel);
  for (uint32_t t = 0; t < m.tets.size(); ++t) {
    for (uint8_t f = 0; f < 4; ++f) {
      if (bface[t][f] < 0) continue;
      BoundaryFace b = records[bface[t][f]];
      b.tet = t;
      b.local = f;
      m.boundary.push_back(b);
      m.tet_labels[t] = b.label;
    }
  }
  return done;
}

size_t bisect_all(TetMesh& m, const std::vector<std::pair<uint32_t, uint32_t>>& list, std::vector<uint32_t>* reg) {
  size_t total = 0;
  // Each pass splits at least one listed edge that is still there; a split
  // edge is gone, so at most list.size() passes.
  for (size_t pass = 0; pass <= list.size(); ++pass) {
    const size_t done = bisect_edges(m, list, reg);
    if (done == 0) break;
    total += done;
  }
  return total;
}

}  // namespace volseg::tet_edit
