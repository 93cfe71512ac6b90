// The partition's thickness step (partition/thin_walls.h): a patch painted in
// the middle of a slab's top gets, from the random walker, a lens-shaped part
// thinner than the minimum under it; the step grows it to the minimum along
// the inward normals, keeps every part valid and takes nothing the other
// part's own paint needs.
#include "partition/partition_support.h"
#include "partition/thin_walls.h"
#include "volseg/thickness.h"

namespace volseg::ptest {
namespace {

constexpr double kMin = 4.0;  // the minimum wall thickness of these tests, mm

// A 16 x 16 x 8 mm slab (the Kuhn box of a 16 mm cube, z halved) whose top
// carries label 1 on |x|, |y| < 6: region 1's loop is that square.
Case slab_with_patch() {
  auto m = fixtures::cube_six_colors(16, 16);
  for (size_t f = 0; f < m.mesh.num_faces(); ++f) {
    const Vec3 c = face_centroid(m.mesh, f);
    m.mesh.face_labels[f] = c[2] > 7.9 && std::fabs(c[0]) < 6 && std::fabs(c[1]) < 6;
  }
  m.palette.entries.resize(2);
  Case c = box_case(std::move(m), 16, 16);
  for (Vec3& p : c.surface.mesh.positions) p[2] *= 0.5;
  for (Vec3& p : c.tets.positions) p[2] *= 0.5;
  return c;
}

uint32_t patch_region(const Case& c) {
  for (uint32_t r = 0; r < c.regions.regions.size(); ++r)
    if (c.regions.regions[r].label == 1) return r;
  ADD_FAILURE() << "no region of label 1";
  return 0;
}

// The wall-thickness measure (thickness.h) of each region's part, contours
// from the minimum on (within it of its loop a wall is a wedge and thin anyway).
std::vector<ThicknessStats> thickness_of(const Case& c, const std::vector<uint32_t>& reg, double min_mm = kMin) {
  std::vector<uint32_t> label(c.regions.regions.size());
  for (size_t r = 0; r < label.size(); ++r) label[r] = c.regions.regions[r].label;
  Context ctx;
  auto parts = extract_parts(c.tets, reg, label, ctx);
  EXPECT_TRUE(parts.ok());
  if (!parts.ok()) return {};
  ThicknessOptions o;
  o.spacing_mm = min_mm;
  o.contours = 2;
  o.min_thickness_mm = min_mm;
  auto t = measure_thickness(*parts, o, ctx);
  EXPECT_TRUE(t.ok());
  return t.ok() ? *t : std::vector<ThicknessStats>{};
}

Result<Partition> run_with(Case& c, double min_thickness_mm) {
  PartitionOptions o;
  o.min_thickness_mm = min_thickness_mm;
  Context ctx;
  return partition(c.tets, c.surface, c.regions, o, ctx);
}

TEST(ThinWalls, GrowsAThinPatchPartToTheMinimum) {
  Case off = slab_with_patch(), on = slab_with_patch();
  ASSERT_EQ(off.regions.regions.size(), 2u);
  const uint32_t r = patch_region(off);
  auto p0 = run_with(off, 0);
  auto p1 = run_with(on, kMin);
  ASSERT_TRUE(p0.ok()) << p0.error().to_string();
  ASSERT_TRUE(p1.ok()) << p1.error().to_string();
  expect_valid(off, *p0);
  expect_valid(on, *p1);
  EXPECT_EQ(p0->stats.thin_wall_tets, 0u);
  EXPECT_GT(p1->stats.thin_wall_tets, 0u);
  const auto t0 = thickness_of(off, p0->tet_region), t1 = thickness_of(on, p1->tet_region);
  ASSERT_EQ(t0.size(), 2u);
  ASSERT_EQ(t1.size(), 2u);
  std::printf("[ measure  ] slab patch, min %.1f mm: patch part %.3f of %zu samples ok (min %.2f mm) without the "
              "step, %.3f (min %.2f mm) with it; %llu tets moved, %llu reassigned by the cleanup after\n",
              kMin, t0[r].fraction_ok, t0[r].samples.size(), t0[r].min_mm, t1[r].fraction_ok, t1[r].min_mm,
              (unsigned long long)p1->stats.thin_wall_tets, (unsigned long long)p1->stats.thin_wall_cleanup_tets);
  ASSERT_GT(t0[r].samples.size(), 10u);
  // The random walker's lens is thinner than the minimum under most of the patch ...
  EXPECT_LT(t0[r].fraction_ok, 0.5);
  // ... the step makes it the minimum everywhere the measure samples it,
  EXPECT_EQ(t1[r].fraction_ok, 1.0);
  EXPECT_GE(t1[r].min_mm, kMin - 1e-9);
  // and the other part, sampled on its own paint, is no thinner.
  EXPECT_GE(t1[1 - r].fraction_ok, t0[1 - r].fraction_ok);
}

// A 16 x 16 x 4 mm slab painted label 1 above z = 0 (top and the upper half
// of the sides), label 0 below, partitioned as if the proposal had given
// every free tet to the bottom's part: the top's part is its forced layer.
struct Plate {
  Case c;
  detail::TetTopology topo;
  std::vector<uint32_t> reg;
  uint32_t top = 0, bottom = 0;
};

Plate plate_with_thin_top() {
  auto m = fixtures::cube_six_colors(16, 16);
  for (size_t f = 0; f < m.mesh.num_faces(); ++f) m.mesh.face_labels[f] = face_centroid(m.mesh, f)[2] > 0;
  m.palette.entries.resize(2);
  Plate p{box_case(std::move(m), 16, 16), {}, {}, 0, 0};
  for (Vec3& q : p.c.surface.mesh.positions) q[2] *= 0.25;
  for (Vec3& q : p.c.tets.positions) q[2] *= 0.25;
  auto topo = detail::build_tet_topology(p.c.tets, p.c.surface.mesh.num_faces(), p.c.regions);
  EXPECT_TRUE(topo.ok());
  if (topo.ok()) p.topo = std::move(*topo);
  p.top = patch_region(p.c);
  p.bottom = 1 - p.top;
  p.reg.assign(p.c.tets.num_tets(), p.bottom);
  for (uint32_t t = 0; t < p.reg.size(); ++t)
    if (p.topo.fixed[t] != detail::kNoRegion) p.reg[t] = p.topo.fixed[t];
  return p;
}

double centroid_z(const TetMesh& m, uint32_t t) {
  double z = 0;
  for (uint32_t v : m.tets[t]) z += m.positions[v][2] / 4;
  return z;
}

TEST(ThinWalls, KeepsWhatTheDonorsOwnPaintNeeds) {
  Context ctx;
  {
    // Minimum 4 mm in a 4 mm plate: the bottom's rays reach every free tet,
    // so the bottom keeps them all although the top stays thin.
    Plate p = plate_with_thin_top();
    const std::vector<uint32_t> before = p.reg;
    detail::ThinWallStats st;
    ASSERT_TRUE(detail::thicken_thin_walls(p.c.tets, p.topo, p.c.regions, kMin, p.reg, st, ctx).ok());
    EXPECT_GT(st.ray_tets, 0u);
    EXPECT_EQ(st.moved_tets, 0u);
    EXPECT_EQ(p.reg, before);
  }
  {
    // Minimum 1.5 mm: the top grows to 1.5 mm; what lies within 1.5 mm of
    // the bottom (z < -0.5) stays the bottom's, up to a tet (0.25 mm high).
    Plate p = plate_with_thin_top();
    const std::vector<uint32_t> before = p.reg;
    detail::ThinWallStats st;
    ASSERT_TRUE(detail::thicken_thin_walls(p.c.tets, p.topo, p.c.regions, 1.5, p.reg, st, ctx).ok());
    EXPECT_GT(st.moved_tets, 100u);
    ASSERT_EQ(p.reg.size(), before.size());
    double lowest = 1e9, highest_kept = -1e9;
    for (uint32_t t = 0; t < p.reg.size(); ++t) {
      if (p.reg[t] != before[t]) {
        EXPECT_EQ(p.reg[t], p.top);
        EXPECT_EQ(p.topo.fixed[t], detail::kNoRegion);
        lowest = std::min(lowest, centroid_z(p.c.tets, t));
      }
    }
    for (uint32_t t = 0; t < p.reg.size(); ++t) {
      const double z = centroid_z(p.c.tets, t);
      // Away from the sides (where the loop is), every free tet above 0.5 mm
      // below the top's paint has been taken.
      bool inner = true;
      for (uint32_t v : p.c.tets.tets[t])
        inner &= std::fabs(p.c.tets.positions[v][0]) < 5 && std::fabs(p.c.tets.positions[v][1]) < 5;
      if (inner && p.reg[t] == p.bottom && p.topo.fixed[t] == detail::kNoRegion) highest_kept = std::max(highest_kept, z);
    }
    std::printf("[ measure  ] plate, min 1.5 mm: %llu tets moved, lowest centroid %.3f, highest free tet kept by the "
                "bottom in the middle %.3f (top paint at 2, bottom paint at -2)\n",
                (unsigned long long)st.moved_tets, lowest, highest_kept);
    EXPECT_GT(lowest, -0.5 - 0.25);
    EXPECT_LT(highest_kept, 0.5 + 0.25);
  }
}

// Depth (mm) below the slab's top (z = 4, the patch's paint) of a tet's deepest corner.
double deepest_below_top(const TetMesh& m, uint32_t t) {
  double d = 0;
  for (uint32_t v : m.tets[t]) d = std::max(d, 4.0 - m.positions[v][2]);
  return d;
}

// Height (z extent, mm) of a tet.
double height(const TetMesh& m, uint32_t t) {
  double lo = 1e9, hi = -1e9;
  for (uint32_t v : m.tets[t]) lo = std::min(lo, m.positions[v][2]), hi = std::max(hi, m.positions[v][2]);
  return hi - lo;
}

// The step moves whole tets of the mesh it is given and changes nothing else
// of it: no tet or vertex added (the delivered size stays the asked one,
// issue 25), and what a claimant gains reaches at most one of its tets
// deeper than the minimum. The rule of 2026-12-24 cut the moved tets at
// 1.05 t with tet_edit's level-set cut and appended the pieces (this test
// fails on it: the mesh grows); on the LQFP that cut flattened the IC label's
// top into a shelf and lost the plan on today's stage 4, 16 splits
// unverified against 6 verified with whole tets (docs/method-partition.md).
// Here t = 3.6 mm on a grid 0.5 mm high: a ray ending at z = 0.4 enters the
// tets of z in [0, 0.5], so the patch's part reaches down to 4.0 mm.
TEST(ThinWalls, MovesWholeTetsAndAddsNone) {
  constexpr double t = 3.6;
  Case c = slab_with_patch();
  const uint32_t r = patch_region(c);
  auto p0 = run_with(c, 0);
  ASSERT_TRUE(p0.ok()) << p0.error().to_string();
  auto topo = detail::build_tet_topology(c.tets, c.surface.mesh.num_faces(), c.regions);
  ASSERT_TRUE(topo.ok());
  std::vector<uint32_t> reg = p0->tet_region;
  const std::vector<uint32_t> before = reg;
  const auto tets_before = c.tets.tets;
  const auto positions_before = c.tets.positions;
  double deepest_before = 0;
  for (uint32_t i = 0; i < reg.size(); ++i)
    if (reg[i] == r) deepest_before = std::max(deepest_before, deepest_below_top(c.tets, i));
  detail::ThinWallStats st;
  Context ctx;
  ASSERT_TRUE(detail::thicken_thin_walls(c.tets, *topo, c.regions, t, reg, st, ctx).ok());
  EXPECT_TRUE(c.tets.tets == tets_before) << c.tets.num_tets() << " tets after the step, " << tets_before.size() << " before";
  EXPECT_TRUE(c.tets.positions == positions_before) << c.tets.positions.size() << " vertices after, " << positions_before.size() << " before";
  ASSERT_EQ(reg.size(), before.size());
  double deepest = 0, bound = 0;
  uint64_t changed = 0;
  for (uint32_t i = 0; i < reg.size(); ++i) {
    if (reg[i] == before[i]) continue;
    ++changed;
    EXPECT_EQ(reg[i], r);
    EXPECT_EQ(topo->fixed[i], detail::kNoRegion);
    deepest = std::max(deepest, deepest_below_top(c.tets, i));
    bound = std::max(bound, t + height(c.tets, i));
  }
  std::printf("[ measure  ] slab patch, t %.1f mm: %llu tets moved whole; the patch's part reached %.2f mm deep, "
              "its new tets reach %.2f mm (bound t + a tet: %.2f)\n",
              t, (unsigned long long)st.moved_tets, deepest_before, deepest, bound);
  EXPECT_GT(st.moved_tets, 0u);
  EXPECT_EQ(changed, st.moved_tets);
  EXPECT_LT(deepest_before, t);
  EXPECT_GT(deepest, t);
  EXPECT_LE(deepest, bound + 1e-9);
  // Through partition() (the cleanup after it): valid parts, and the patch's
  // part thicker where the measure samples it (GrowsAThinPatchPartToTheMinimum
  // checks the minimum on every sample, at 4 mm).
  Case on = slab_with_patch();
  auto p1 = run_with(on, t);
  ASSERT_TRUE(p1.ok()) << p1.error().to_string();
  expect_valid(on, *p1);
  Case off = slab_with_patch();
  auto p2 = run_with(off, 0);
  ASSERT_TRUE(p2.ok()) << p2.error().to_string();
  const auto th0 = thickness_of(off, p2->tet_region, t), th1 = thickness_of(on, p1->tet_region, t);
  ASSERT_EQ(th0.size(), 2u);
  ASSERT_EQ(th1.size(), 2u);
  std::printf("[ measure  ] slab patch, t %.1f mm: patch part %.3f of %zu samples ok without the step, %.3f with it\n", t,
              th0[r].fraction_ok, th0[r].samples.size(), th1[r].fraction_ok);
  EXPECT_GT(th1[r].fraction_ok, th0[r].fraction_ok);
}

TEST(ThinWalls, OffOrOneRegionMovesNothing) {
  Case c = slab_with_patch();
  Context ctx;
  auto topo = detail::build_tet_topology(c.tets, c.surface.mesh.num_faces(), c.regions);
  ASSERT_TRUE(topo.ok());
  std::vector<uint32_t> reg(c.tets.num_tets(), 0);
  for (uint32_t t = 0; t < reg.size(); ++t)
    if (topo->fixed[t] != detail::kNoRegion) reg[t] = topo->fixed[t];
  detail::ThinWallStats st;
  std::vector<uint32_t> same = reg;
  ASSERT_TRUE(detail::thicken_thin_walls(c.tets, *topo, c.regions, 0, reg, st, ctx).ok());
  EXPECT_EQ(reg, same);
  EXPECT_EQ(st.moved_tets, 0u);
  PartitionOptions bad;
  bad.min_thickness_mm = -1;
  auto p = partition(c.tets, c.surface, c.regions, bad, ctx);
  ASSERT_FALSE(p.ok());
  EXPECT_EQ(p.error().code, ErrorCode::kInvalidOption);
}

}  // namespace
}  // namespace volseg::ptest
