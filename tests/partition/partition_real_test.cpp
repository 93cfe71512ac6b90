#include "partition/partition_support.h"

namespace volseg::ptest {
namespace {

TEST(PartitionReal, ElephantInThreeHeightBands) {
  AttributedMesh a;
  a.mesh = read_off_triangles(test::real_mesh_path("elephant.off"));
  const BoundingBox bb = bounding_box(a.mesh.positions);
  for (size_t f = 0; f < a.mesh.num_faces(); ++f) {
    const double y = face_centroid(a.mesh, f)[1];
    a.mesh.face_labels[f] = static_cast<uint32_t>(std::min(2.0, std::floor(3 * (y - bb.min[1]) / (bb.max[1] - bb.min[1]))));
  }
  complete_palette(a.mesh, a.palette);
  Case c = discretized_case(std::move(a), 60'000);
  ASSERT_GE(c.regions.regions.size(), 3u);  // a band may fall apart into several patches (legs)
  auto p = run(c);
  ASSERT_TRUE(p.ok()) << p.error().to_string();
  expect_valid(c, *p);
}

// ---- sweep of painted real meshes --------------------------------------------

// Real meshes painted deterministically, through stage 1 and the partition
// as the pipeline runs them. The cases are the ones that failed before the
// star split (each needs it once) plus one per mesh that never did; the full
// sweep (4 meshes x 5 paintings x 3 sizes, 4 fixtures x 3 sizes) and its
// table are in docs/method-partition.md.
struct SweepCase {
  const char* name;
  const char* mesh;
  PaintMethod paint;
  uint32_t labels;
  uint64_t target_tets;
};

class PartitionSweep : public ::testing::TestWithParam<SweepCase> {};

TEST_P(PartitionSweep, PaintedRealMeshGivesValidParts) {
  const SweepCase& sc = GetParam();
  auto read = read_mesh(test::real_mesh_path(sc.mesh));
  ASSERT_TRUE(read.ok()) << read.error().to_string();
  Context ctx;
  ValidationResult valid = validate(paint(read->mesh, {sc.paint, sc.labels}), {}, ctx);
  ASSERT_TRUE(valid.report.ok());
  Case c = discretized_case(std::move(valid.mesh), sc.target_tets);
  ASSERT_GT(c.tets.num_tets(), 0u);
  const uint64_t stage1_tets = c.tets.num_tets();
  auto p = run(c);
  ASSERT_TRUE(p.ok()) << p.error().to_string();
  const PartitionStats& st = p->stats;
  std::printf("[ measure  ] %s: %zu regions, %llu -> %llu tets, %.2f s (setup %.2f, proposal %.2f, cleanup %.2f); "
              "bisected %llu, stars split %llu (%llu edges), centroid splits %llu, refine rounds %u, islands %llu, "
              "joins %llu, manifold fixes %llu (%llu tets, %llu bad vertices)\n",
              sc.name, c.regions.regions.size(), (unsigned long long)stage1_tets, (unsigned long long)st.tets,
              st.total_seconds, st.setup_seconds, st.proposal_seconds, st.cleanup_seconds,
              (unsigned long long)st.bisected_edges, (unsigned long long)st.split_stars,
              (unsigned long long)st.star_split_edges, (unsigned long long)st.refined_tets, st.refine_rounds,
              (unsigned long long)st.islands, (unsigned long long)st.joins, (unsigned long long)st.manifold_fixes,
              (unsigned long long)st.manifold_tets, (unsigned long long)st.initial_nonmanifold_vertices);
  // check_partition (tets) and check_partset (the extracted part surfaces)
  // must both hold: they share no code with the cleanup.
  expect_valid(c, *p);
  std::vector<uint32_t> region_label(c.regions.regions.size());
  for (size_t r = 0; r < region_label.size(); ++r) region_label[r] = c.regions.regions[r].label;
  auto parts = extract_parts(c.tets, p->tet_region, region_label, ctx);
  ASSERT_TRUE(parts.ok()) << parts.error().to_string();
  ASSERT_EQ(parts->parts.size(), c.regions.regions.size());
  const PartSetCheck check = check_partset(*parts, c.tets, c.surface.mesh);
  EXPECT_TRUE(check.ok()) << check.message;
  EXPECT_EQ(check.conformance, 1.0);
  for (const PartCheck& pc : check.parts) EXPECT_TRUE(pc.ok() && pc.connected) << "part " << pc.part << ": " << pc.message;
}

INSTANTIATE_TEST_SUITE_P(
    Real, PartitionSweep,
    ::testing::Values(SweepCase{"knot1_geodesic4_40k", "knot1.off", PaintMethod::kGeodesic, 4, 40'000},
                      SweepCase{"knot1_geodesic6_20k", "knot1.off", PaintMethod::kGeodesic, 6, 20'000},
                      SweepCase{"knot1_bands5_40k", "knot1.off", PaintMethod::kHeightBands, 5, 40'000},
                      SweepCase{"knot1_geodesic2_100k", "knot1.off", PaintMethod::kGeodesic, 2, 100'000},
                      SweepCase{"elephant_geodesic6_20k", "elephant.off", PaintMethod::kGeodesic, 6, 20'000},
                      SweepCase{"elephant_bands5_40k", "elephant.off", PaintMethod::kHeightBands, 5, 40'000},
                      SweepCase{"fandisk_geodesic2_40k", "fandisk.off", PaintMethod::kGeodesic, 2, 40'000},
                      SweepCase{"fandisk_bands5_40k", "fandisk.off", PaintMethod::kHeightBands, 5, 40'000}),
    [](const auto& param_info) { return std::string(param_info.param.name); });

TEST(PartitionReal, WithoutRefinementAStuckVertexIsNamed) {
  // knot1 in four geodesic patches at 40k tets: without star splits the
  // cleanup is stuck (an interior edge whose ring of forced tets reads
  // 1 3 1 3); the error must say where, and a success must still be valid.
  auto read = read_mesh(test::real_mesh_path("knot1.off"));
  ASSERT_TRUE(read.ok()) << read.error().to_string();
  Context ctx;
  ValidationResult valid = validate(paint(read->mesh, {PaintMethod::kGeodesic, 4}), {}, ctx);
  ASSERT_TRUE(valid.report.ok());
  Case c = discretized_case(std::move(valid.mesh), 40'000);
  PartitionOptions o;
  o.max_refine_rounds = 0;
  auto p = partition(c.tets, c.surface, c.regions, o, ctx);
  if (p.ok()) {
    expect_valid(c, *p);
    return;
  }
  EXPECT_EQ(p.error().code, ErrorCode::kPartitionFailed) << p.error().to_string();
  const std::string& m = p.error().message;
  EXPECT_NE(m.find("vertex "), std::string::npos) << m;
  EXPECT_NE(m.find(" at ("), std::string::npos) << m;
  EXPECT_NE(m.find("forced regions "), std::string::npos) << m;
}


}  // namespace
}  // namespace volseg::ptest
