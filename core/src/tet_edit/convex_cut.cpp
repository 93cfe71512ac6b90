#include "tet_edit/convex_cut.h"

#include <algorithm>

#include "detail/vec3_ops.h"

namespace volseg::tet_edit {
namespace {

double signed_dist(const Plane& p, const Vec3& x) { return dot(p.normal, sub(x, p.anchor)); }

// Whether facet f crosses one of the tets strictly (corners beyond tol on both sides).
bool crosses_any(const TetMesh& m, const std::vector<uint32_t>& tets, const Plane& f, double tol) {
  for (uint32_t t : tets) {
    double lo = 1e300, hi = -1e300;
    for (uint32_t v : m.tets[t]) {
      const double x = signed_dist(f, m.positions[v]);
      lo = std::min(lo, x), hi = std::max(hi, x);
    }
    if (lo < -tol && hi > tol) return true;
  }
  return false;
}

}  // namespace

Result<ConvexCut> cut_to_convex(TetMesh& m, std::vector<uint32_t>& tet_region, uint32_t region,
                                uint32_t outside, std::vector<uint32_t> inside,
                                const std::vector<Plane>& facets, const FeatureSize& feature,
                                Context& ctx, BoundaryIndex& records, CutScratch& scratch) {
  ConvexCut out;
  const double tol = feature.on_plane_mm;
  for (const Plane& f : facets) {
    const bool crosses = crosses_any(m, inside, f, tol);
    const size_t before = m.tets.size();
    if (crosses) {
      auto cut = cut_region(m, tet_region, region, f, feature, ctx, &inside, &records, &scratch);
      if (!cut.ok()) return cut.error();
      ++out.cuts;
      out.new_tets += cut->new_tets;
      for (size_t t = before; t < m.tets.size(); ++t)
        if (tet_region[t] == region) inside.push_back(static_cast<uint32_t>(t));
    }
    // After the cut no tet crosses: one outside the facet has a corner beyond
    // it, on the side the cut gave it (a corner snapped onto the cut is on it).
    std::vector<uint32_t> kept;
    for (uint32_t t : inside) {
      double hi = -1e300;
      for (uint32_t v : m.tets[t]) {
        const double x = crosses ? scratch.side[v] : signed_dist(f, m.positions[v]);
        hi = std::max(hi, crosses ? x : (x <= tol ? 0 : x));
      }
      if (hi <= 0) {
        kept.push_back(t);
      } else {
        tet_region[t] = outside;
      }
    }
    inside = std::move(kept);
    if (inside.empty()) break;
  }
  out.inside = std::move(inside);
  return out;
}

}  // namespace volseg::tet_edit
