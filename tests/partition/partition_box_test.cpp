#include "partition/partition_support.h"

namespace volseg::ptest {
namespace {

// ---- tests on structured boxes -------------------------------------------

TEST(PartitionBox, KuhnGridMatchesTheCubeFixture) {
  Case c = box_case(fixtures::cube_six_colors(20, 6), 20, 6);
  // 6 tets per cell, plus two children for every tet around each edge the
  // multi-label split bisected.
  EXPECT_GE(c.tets.num_tets(), 6u * 216);
  for (const auto& b : c.tets.boundary) EXPECT_EQ(b.label, c.surface.mesh.face_labels[b.input_face]);
  EXPECT_EQ(c.tets.boundary.size(), c.surface.mesh.num_faces());
  EXPECT_NEAR(total_volume(c.tets), 8000.0, 1e-9);
}

TEST(PartitionBox, SixColoursGiveSixValidParts) {
  Case c = box_case(fixtures::cube_six_colors(20, 16), 20, 16);
  auto p = run(c);
  ASSERT_TRUE(p.ok()) << p.error().to_string();
  expect_valid(c, *p);
  EXPECT_EQ(p->stats.fixed_tets, std::set<uint32_t>([&] {
              std::set<uint32_t> s;
              for (const auto& b : c.tets.boundary) s.insert(b.tet);
              return s;
            }()).size());
  // By symmetry each face's part holds about a sixth of the volume.
  std::vector<double> vol(6, 0);
  for (size_t t = 0; t < c.tets.num_tets(); ++t) vol[p->tet_region[t]] += tet_volume(c.tets, t);
  for (double v : vol) EXPECT_NEAR(v / 8000.0, 1.0 / 6.0, 0.01);
}

TEST(PartitionBox, InterfaceOfATopBandIsThePlaneOfItsLoop) {
  // Label 1 above z = 4 on a 20 mm box: the interface should be the plane
  // z = 4; hugging the outer surface instead would put vertices 10-14 mm away.
  Case c = box_case(box_with_top(20, 12, 4.0), 20, 12);
  ASSERT_EQ(c.regions.regions.size(), 2u);
  auto p = run(c);
  ASSERT_TRUE(p.ok()) << p.error().to_string();
  expect_valid(c, *p);
  const auto vs = interface_vertices(c, p->tet_region, 0, 1);
  ASSERT_FALSE(vs.empty());
  // The loop zig-zags by one grid step h about its mean height, and the tets
  // touching patch vertices are forced into the patch's part: within 1.5 h.
  const double h = 20.0 / 12;
  const Deviation d = plane_deviation(c, vs, 2, mean_loop_height(c));
  std::printf("[ measure  ] box top band [harmonic]: interface |z - z_loop| max %.3f mean %.3f over %zu vertices\n",
              d.max, d.mean, d.count);
  EXPECT_LE(d.max, 1.5 * h + 1e-9);
  EXPECT_LT(d.mean, 0.6 * h);
  // The literal RBF, for the record (docs/method-partition.md).
  Case r = box_case(box_with_top(20, 12, 4.0), 20, 12);
  auto pr = run(r, ProposalMethod::kRbf);
  ASSERT_TRUE(pr.ok()) << pr.error().to_string();
  expect_valid(r, *pr);
  const Deviation dr = plane_deviation(r, interface_vertices(r, pr->tet_region, 0, 1), 2, mean_loop_height(r));
  std::printf("[ measure  ] box top band [rbf]: interface |z - z_loop| max %.3f mean %.3f over %zu vertices\n",
              dr.max, dr.mean, dr.count);
}

TEST(PartitionBox, RegionTouchingItselfAtAVertexGetsAManifoldPart) {
  // The painted ring of Regions.LoopsStayApart...: its part must join its two
  // fans at the pinch vertex through the interior.
  auto m = fixtures::cube_six_colors(8, 8);
  const std::set<std::pair<int, int>> ring{{3, 3}, {2, 3}, {2, 4}, {2, 5}, {3, 5}, {4, 5}, {4, 4}};
  for (size_t f = 0; f < m.mesh.num_faces(); ++f) {
    if (m.mesh.face_labels[f] != 5) continue;
    Vec3 cc = face_centroid(m.mesh, f);
    if (ring.count({static_cast<int>(std::floor(cc[0] + 4)), static_cast<int>(std::floor(cc[1] + 4))}))
      m.mesh.face_labels[f] = 7;
  }
  m.palette.ensure(7);
  Case c = box_case(std::move(m), 8, 8);
  ASSERT_EQ(c.regions.regions.size(), 8u);
  for (auto method : {ProposalMethod::kHarmonic, ProposalMethod::kRbf}) {
    Case mine = c;
    auto p = run(mine, method);
    ASSERT_TRUE(p.ok()) << p.error().to_string();
    expect_valid(mine, *p);
  }
}

TEST(PartitionBox, RbfRunsAndCleanupMakesItValid) {
  Case c = box_case(box_with_top(20, 10, 4.0), 20, 10);
  auto p = run(c, ProposalMethod::kRbf);
  ASSERT_TRUE(p.ok()) << p.error().to_string();
  expect_valid(c, *p);
  ASSERT_EQ(p->stats.regions.size(), 2u);
  for (const auto& rs : p->stats.regions) {
    EXPECT_GT(rs.control_points, 0u);
    EXPECT_GT(rs.eq5_condition, 0);
    EXPECT_LT(rs.rbf_residual, 1e-6);
  }
}

TEST(PartitionBox, OneLabelIsOnePart) {
  auto m = fixtures::cube_six_colors(20, 6);
  std::fill(m.mesh.face_labels.begin(), m.mesh.face_labels.end(), 0u);
  m.palette.entries.resize(1);
  for (auto method : {ProposalMethod::kHarmonic, ProposalMethod::kRbf}) {
    Case c = box_case(m, 20, 6);
    ASSERT_EQ(c.regions.regions.size(), 1u);
    auto p = run(c, method);
    ASSERT_TRUE(p.ok()) << p.error().to_string();
    expect_valid(c, *p);
  }
}

TEST(PartitionBox, DeterministicAcrossRuns) {
  Case c = box_case(fixtures::cube_six_colors(20, 8), 20, 8);
  for (auto method : {ProposalMethod::kHarmonic, ProposalMethod::kRbf}) {
    Case a = c, b = c;
    auto pa = run(a, method), pb = run(b, method);
    ASSERT_TRUE(pa.ok() && pb.ok());
    EXPECT_EQ(pa->tet_region, pb->tet_region);
    EXPECT_EQ(a.tets.tets, b.tets.tets);
  }
}

TEST(PartitionBox, CancelledContextStops) {
  Case c = box_case(fixtures::cube_six_colors(20, 6), 20, 6);
  Context ctx;
  ctx.cancel();
  auto p = partition(c.tets, c.surface, c.regions, {}, ctx);
  ASSERT_FALSE(p.ok());
  EXPECT_EQ(p.error().code, ErrorCode::kCancelled);
}

TEST(PartitionBox, RejectsMismatchedInputs) {
  Case c = box_case(fixtures::cube_six_colors(20, 4), 20, 4);
  Context ctx;
  Regions wrong = c.regions;
  wrong.face_region.pop_back();
  EXPECT_EQ(partition(c.tets, c.surface, wrong, {}, ctx).error().code, ErrorCode::kInternal);
  TetMesh broken = c.tets;
  broken.boundary.pop_back();
  EXPECT_EQ(partition(broken, c.surface, c.regions, {}, ctx).error().code, ErrorCode::kInternal);
  PartitionOptions bad;
  bad.solver_tolerance = 0;
  EXPECT_EQ(partition(c.tets, c.surface, c.regions, bad, ctx).error().code, ErrorCode::kInvalidOption);
}

TEST(PartitionBox, CheckPartitionFindsBrokenParts) {
  Case c = box_case(fixtures::cube_six_colors(20, 6), 20, 6);
  auto p = run(c);
  ASSERT_TRUE(p.ok());
  // A boundary tet moved to another region: nonconforming.
  std::vector<uint32_t> reg = p->tet_region;
  const auto& b = c.tets.boundary.front();
  reg[b.tet] = (reg[b.tet] + 1) % 6;
  auto check = check_partition(c.tets, c.regions, reg);
  ASSERT_TRUE(check.ok());
  EXPECT_GT(check->nonconforming_tets, 0u);
  // An interior tet of one part given to another: an island.
  reg = p->tet_region;
  for (size_t t = 0; t < reg.size(); ++t) {
    bool inner = true;
    for (int32_t nb : c.tets.neighbors[t]) inner = inner && nb >= 0 && reg[nb] == reg[t];
    for (const auto& bf : c.tets.boundary) inner = inner && bf.tet != t;
    if (inner) {
      reg[t] = (reg[t] + 1) % 6;
      break;
    }
  }
  check = check_partition(c.tets, c.regions, reg);
  ASSERT_TRUE(check.ok());
  EXPECT_GT(check->extra_components, 0u);
}

TEST(PartitionBox, CancelDuringTheStageStopsIt) {
  Case c = box_case(fixtures::cube_six_colors(20, 12), 20, 12);
  Context ctx;
  bool reported = false;
  ctx.set_progress_callback([&](std::string_view stage, double f) {
    if (stage == "partition" && f >= 0.1) reported = true, ctx.cancel();
  });
  auto p = partition(c.tets, c.surface, c.regions, {}, ctx);
  EXPECT_TRUE(reported);
  ASSERT_FALSE(p.ok());
  EXPECT_EQ(p.error().code, ErrorCode::kCancelled);
}


}  // namespace
}  // namespace volseg::ptest
