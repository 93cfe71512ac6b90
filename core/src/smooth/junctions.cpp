// Junction curves (edges of two or more interfaces, where three or more
// parts meet): vertices with two junction neighbours are smoothed along the
// curve by a 1-D Laplacian (SmoothOptions::junctions), the rest stay fixed.
#include <algorithm>
#include <unordered_map>
#include <utility>

#include "smooth/smoother.h"

namespace volseg::smooth {
namespace {

uint64_t edge_key(uint32_t u, uint32_t v) {
  return (static_cast<uint64_t>(std::min(u, v)) << 32) | std::max(u, v);
}

}  // namespace

void Smoother::build_junctions() {
  // Junction edges: edges of two or more interfaces (three or more parts meet).
  std::vector<std::pair<uint64_t, uint32_t>> edges;
  for (size_t i = 0; i < ifaces_.size(); ++i) {
    const IfaceMesh& m = ifaces_[i];
    for (uint32_t v = 0; v < m.global.size(); ++v)
      for (uint32_t k = m.adj_off[v]; k < m.adj_off[v + 1]; ++k) {
        const uint32_t gv = m.global[v], gw = m.global[m.adj[k]];
        if (gv < gw && role_[gv] != kFree && role_[gw] != kFree && role_[gv] != kKept && role_[gw] != kKept)
          edges.emplace_back(edge_key(gv, gw), static_cast<uint32_t>(i));
      }
  }
  std::sort(edges.begin(), edges.end());
  std::unordered_map<uint32_t, std::vector<uint32_t>> jn;  // junction vertex -> junction neighbours
  for (size_t k = 0; k < edges.size();) {
    size_t e = k, distinct = 0;
    uint32_t prev = kNone;
    while (e < edges.size() && edges[e].first == edges[k].first) {
      if (edges[e].second != prev) distinct++, prev = edges[e].second;
      ++e;
    }
    if (distinct >= 2) {
      const uint32_t u = static_cast<uint32_t>(edges[k].first >> 32), w = static_cast<uint32_t>(edges[k].first);
      jn[u].push_back(w);
      jn[w].push_back(u);
    }
    k = e;
  }
  std::vector<uint32_t> junction;
  for (uint32_t v = 0; v < pos_.size(); ++v)
    if (role_[v] == kJunctionFixed) junction.push_back(v);
  for (uint32_t v : junction) {
    auto it = jn.find(v);
    if (o_.junctions == JunctionMode::kCurve && it != jn.end() && it->second.size() == 2) {
      role_[v] = kJunctionCurve;
      curve_.push_back(v);
      curve_nbrs_.push_back({it->second[0], it->second[1]});
    }
  }
  stats_.junction_curve_vertices = curve_.size();
  stats_.junction_fixed_vertices = junction.size() - curve_.size();
}

std::vector<Move> Smoother::junction_moves() const {
  // 1-D Laplacian along the junction curve: the curve's two neighbours only,
  // so the curve straightens while its ends (outer or branching vertices) stay.
  std::vector<Move> out;
  for (size_t k = 0; k < curve_.size(); ++k) {
    const uint32_t v = curve_[k];
    const Vec3 mid = scale(add(pos_[curve_nbrs_[k][0]], pos_[curve_nbrs_[k][1]]), 0.5);
    const Vec3 to = add(pos_[v], scale(sub(mid, pos_[v]), o_.junction_step));
    if (to != pos_[v]) out.push_back({v, to});
  }
  return out;
}

}  // namespace volseg::smooth
