// Rim refinement (partition/rim_refinement.h): after the level-set cut, the
// interface edges running from the outer surface into the solid are bisected;
// parts, outer surface and validity are unchanged, and no such edge is left
// from the original rim.
#include "partition/partition_support.h"
#include "partition/rim_refinement.h"
#include "volseg/metrics.h"

namespace volseg::ptest {
namespace {

PartitionOptions level_set(uint32_t rim_levels) {
  PartitionOptions o;
  o.interface = InterfaceMethod::kLevelSet;
  o.level_set_rim_levels = rim_levels;
  return o;
}

// Volume per region.
std::vector<double> region_volumes(const Case& c, const std::vector<uint32_t>& reg) {
  std::vector<double> v(c.regions.regions.size(), 0);
  for (uint32_t t = 0; t < c.tets.num_tets(); ++t) v[reg[t]] += tet_volume(c.tets, t);
  return v;
}

// Boundary faces as sorted corner positions (the outer surface, geometrically).
std::vector<std::array<double, 9>> outer_faces(const TetMesh& m) {
  std::vector<std::array<double, 9>> out;
  for (const BoundaryFace& b : m.boundary) {
    std::array<Vec3, 3> p;
    for (int k = 0; k < 3; ++k) p[k] = m.positions[m.tets[b.tet][kTetFace[b.local][k]]];
    std::sort(p.begin(), p.end());
    out.push_back({p[0][0], p[0][1], p[0][2], p[1][0], p[1][1], p[1][2], p[2][0], p[2][1], p[2][2]});
  }
  std::sort(out.begin(), out.end());
  return out;
}

// The interface triangles between regions 0 and 1 (each tet face once).
std::vector<Tri> interface_triangles(const Case& c, const std::vector<uint32_t>& reg) {
  std::vector<Tri> out;
  for (uint32_t t = 0; t < c.tets.num_tets(); ++t)
    for (int f = 0; f < 4; ++f) {
      const int32_t n = c.tets.neighbors[t][f];
      if (n < 0 || reg[t] != 0 || reg[n] != 1) continue;
      const auto& q = c.tets.tets[t];
      out.push_back({q[kTetFace[f][0]], q[kTetFace[f][1]], q[kTetFace[f][2]]});
    }
  return out;
}

TEST(RimRefinement, SplitsTheRimAndKeepsPartsAndSurface) {
  Case a = discretized_case(fixtures::sphere_with_cap(), 10'000);
  Case b = discretized_case(fixtures::sphere_with_cap(), 10'000);
  Context ctx;
  auto pa = partition(a.tets, a.surface, a.regions, level_set(0), ctx);
  auto pb = partition(b.tets, b.surface, b.regions, level_set(1), ctx);
  ASSERT_TRUE(pa.ok() && pb.ok());
  expect_valid(b, *pb);
  EXPECT_EQ(pa->stats.level_set_rim_edges, 0u);
  EXPECT_GT(pb->stats.level_set_rim_edges, 100u);
  EXPECT_EQ(pb->stats.tets, b.tets.num_tets());
  EXPECT_GT(b.tets.num_tets(), a.tets.num_tets());
  // Same parts: the refinement only subdivides tets.
  const auto va = region_volumes(a, pa->tet_region), vb = region_volumes(b, pb->tet_region);
  for (size_t r = 0; r < va.size(); ++r) EXPECT_NEAR(vb[r], va[r], 1e-9 * va[r]) << "region " << r;
  EXPECT_EQ(outer_faces(b.tets), outer_faces(a.tets));
  // Same interface surface (area and vector area), more triangles, and the
  // ring of triangles touching the loop narrower: their corners off the
  // surface are midpoints, so on average half as far from the loop.
  const auto ta = interface_triangles(a, pa->tet_region), tb = interface_triangles(b, pb->tet_region);
  const FoldMetrics fa = fold_metrics(a.tets.positions, ta, 30, 1), fb = fold_metrics(b.tets.positions, tb, 30, 1);
  const double area_a = surface_metrics(a.tets.positions, ta).area_mm2;
  EXPECT_NEAR(surface_metrics(b.tets.positions, tb).area_mm2, area_a, 1e-9 * area_a);
  EXPECT_NEAR(fb.flatness, fa.flatness, 1e-9);
  EXPECT_GT(tb.size(), ta.size() + 100);
  auto rim_reach = [](const TetMesh& m, const std::vector<Tri>& tris) {
    double sum = 0;
    size_t n = 0;
    std::vector<uint8_t> surf(m.positions.size(), 0);
    for (const BoundaryFace& f : m.boundary)
      for (int k = 0; k < 3; ++k) surf[m.tets[f.tet][kTetFace[f.local][k]]] = 1;
    for (const Tri& t : tris)
      for (int k = 0; k < 3; ++k) {
        const uint32_t u = t[k], w = t[(k + 1) % 3];
        if (surf[u] == surf[w]) continue;
        sum += std::sqrt(std::pow(m.positions[u][0] - m.positions[w][0], 2) +
                         std::pow(m.positions[u][1] - m.positions[w][1], 2) +
                         std::pow(m.positions[u][2] - m.positions[w][2], 2));
        ++n;
      }
    return n ? sum / n : 0.0;
  };
  EXPECT_LT(rim_reach(b.tets, tb), 0.7 * rim_reach(a.tets, ta));
}

TEST(RimRefinement, LevelsAreBoundedAndOnlyForLevelSets) {
  Case c = discretized_case(fixtures::sphere_with_cap(), 5'000);
  Context ctx;
  PartitionOptions o = level_set(9);
  auto bad = partition(c.tets, c.surface, c.regions, o, ctx);
  ASSERT_FALSE(bad.ok());
  EXPECT_EQ(bad.error().code, ErrorCode::kInvalidOption);
  PartitionOptions stair;
  stair.level_set_rim_levels = 2;  // ignored by the staircase
  auto p = partition(c.tets, c.surface, c.regions, stair, ctx);
  ASSERT_TRUE(p.ok());
  EXPECT_EQ(p->stats.level_set_rim_edges, 0u);
}

}  // namespace
}  // namespace volseg::ptest
