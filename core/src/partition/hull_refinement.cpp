#include "partition/hull_refinement.h"

#include <algorithm>
#include <utility>

#include "tet_edit/edge_bisection.h"

namespace volseg::detail {
namespace {

// The edges to bisect in one pass: inside-to-outside edges of the forced
// tets past their region's hull, each once.
std::vector<std::pair<uint32_t, uint32_t>> edges_past_hulls(const TetMesh& m, const TetTopology& topo,
                                                            const std::vector<PatchHull>& hulls) {
  std::vector<std::pair<uint32_t, uint32_t>> out;
  for (uint32_t t = 0; t < m.tets.size(); ++t) {
    const uint32_t r = topo.fixed[t];
    if (r >= hulls.size() || !hulls[r].bounded || hulls[r].contains_tet(m, t)) continue;
    const auto& q = m.tets[t];
    for (int i = 0; i < 4; ++i)
      for (int j = i + 1; j < 4; ++j) {
        // From the surface (where the tet touches the patch) to a corner past the hull.
        const bool out_i = !hulls[r].contains(m.positions[q[i]]), out_j = !hulls[r].contains(m.positions[q[j]]);
        if (out_i == out_j || !topo.on_surface(out_i ? q[j] : q[i]) || topo.is_surface_edge(q[i], q[j])) continue;
        out.emplace_back(std::min(q[i], q[j]), std::max(q[i], q[j]));
      }
  }
  std::sort(out.begin(), out.end());
  out.erase(std::unique(out.begin(), out.end()), out.end());
  return out;
}

}  // namespace

size_t refine_forced_to_hulls(TetMesh& mesh, const TetTopology& topo, const std::vector<PatchHull>& hulls) {
  const auto edges = edges_past_hulls(mesh, topo, hulls);
  return edges.empty() ? 0 : tet_edit::bisect_all(mesh, edges);
}

}  // namespace volseg::detail
