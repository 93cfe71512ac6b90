#include "partition/hull_refinement.h"

#include <algorithm>
#include <utility>

#include "detail/vec3_ops.h"
#include "tet_edit/edge_bisection.h"
#include "tet_edit/plane_cut.h"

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

// The label of the tets being cut.
constexpr uint32_t kCutting = 1;
constexpr double kSnapMm = 1e-3;

// The tets within the box [lo, hi] with corners strictly on both sides of the plane.
std::vector<uint32_t> straddling(const TetMesh& m, const tet_edit::Plane& p, const Vec3& lo, const Vec3& hi,
                                 double tol) {
  std::vector<uint32_t> out;
  for (uint32_t t = 0; t < m.tets.size(); ++t) {
    double below = 1e300, above = -1e300;
    bool inside = true;
    for (uint32_t v : m.tets[t]) {
      const Vec3& x = m.positions[v];
      const double d = dot(p.normal, sub(x, p.anchor));
      below = std::min(below, d), above = std::max(above, d);
      for (int k = 0; k < 3; ++k) inside = inside && x[k] >= lo[k] - tol && x[k] <= hi[k] + tol;
    }
    if (inside && below < -tol && above > tol) out.push_back(t);
  }
  return out;
}

}  // namespace

Result<size_t> cut_at_separators(TetMesh& mesh, const std::vector<PatchHull>& hulls, Context& ctx) {
  size_t added = 0;
  std::vector<uint32_t> label;
  tet_edit::BoundaryIndex records(mesh);
  tet_edit::CutScratch scratch;
  for (uint32_t r = 0; r < hulls.size(); ++r)
    for (const HullSeparator& k : hulls[r].separators) {
      if (k.other < r) continue;  // each pair once
      const PatchHull &a = hulls[r], &b = hulls[k.other];
      Vec3 lo = a.lo, hi = a.hi;
      for (int i = 0; i < 3; ++i) lo[i] = std::min(lo[i], b.lo[i]), hi[i] = std::max(hi[i], b.hi[i]);
      const tet_edit::Plane plane{scale(k.u, k.t), k.u};
      const double tol = std::max(a.tol, b.tol);
      const std::vector<uint32_t> tets = straddling(mesh, plane, lo, hi, tol);
      if (tets.empty()) continue;
      if (Status s = ctx.check(); !s) return s.error();
      label.assign(mesh.tets.size(), 0);
      for (uint32_t t : tets) label[t] = kCutting;
      auto cut = tet_edit::cut_region(mesh, label, kCutting, plane, tet_edit::FeatureSize(tol, 0, kSnapMm), ctx, &tets,
                                      &records, &scratch);
      if (!cut.ok()) return cut.error();
      added += cut->new_tets;
    }
  return added;
}

size_t refine_forced_to_hulls(TetMesh& mesh, const TetTopology& topo, const std::vector<PatchHull>& hulls) {
  const auto edges = edges_past_hulls(mesh, topo, hulls);
  return edges.empty() ? 0 : tet_edit::bisect_all(mesh, edges);
}

}  // namespace volseg::detail
