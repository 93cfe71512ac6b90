// End-to-end properties of segment() on the procedural fixtures and on real
// meshes painted deterministically (issue 3's acceptance tests).
#include "volseg/pipeline.h"

#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>
#include <map>
#include <set>

#include "plan_check.h"
#include "test_support.h"
#include "volseg/fixtures.h"
#include "volseg/io.h"
#include "volseg/paint.h"

namespace volseg {
namespace {

SegmentOptions small_options(uint64_t target_tets = 20'000) {
  SegmentOptions o;
  o.discretize.target_tets = target_tets;
  return o;
}

Segmentation run(AttributedMesh mesh, const SegmentOptions& options) {
  Context ctx;
  auto seg = segment(std::move(mesh), options, ctx);
  EXPECT_TRUE(seg.ok()) << seg.error().to_string();
  if (!seg.ok()) return {};
  return std::move(seg.value());
}

// The properties every segmentation must have, checked here on top of (and
// partly independently of) verify.h's check_partset.
void expect_valid(const Segmentation& seg) {
  ASSERT_FALSE(seg.parts.parts.empty());
  EXPECT_TRUE(seg.check.ok()) << seg.check.message;
  // Volumes add up (independent sum over part meshes).
  double sum = 0;
  for (const auto& p : seg.parts.parts) sum += signed_volume(p.mesh);
  const double input = signed_volume(seg.input.mesh);
  EXPECT_LT(std::fabs(sum - input) / input, 1e-6);
  // One part per region plus one per extra piece of a bi-split (§3.4), each
  // single-label, closed, manifold, outward, connected.
  size_t extra_pieces = 0;
  for (const auto& s : seg.extraction.splits) extra_pieces += s.pieces.size() - 1;
  EXPECT_EQ(seg.parts.parts.size(), seg.regions.regions.size() + extra_pieces);
  for (const auto& p : seg.parts.parts) {
    auto topo = test::topology(p.mesh);
    EXPECT_TRUE(topo.closed_manifold_oriented()) << "part " << p.index;
    EXPECT_GT(signed_volume(p.mesh), 0) << "part " << p.index;
    for (uint32_t l : p.mesh.face_labels) ASSERT_EQ(l, p.label);
    EXPECT_TRUE(seg.check.parts[p.index].connected) << "part " << p.index;
  }
  // Attribute conformance: every input face's area lands on a part of its label.
  EXPECT_EQ(seg.check.conformance, 1.0);
  std::map<uint32_t, double> input_area, outer_area;
  for (size_t f = 0; f < seg.input.mesh.num_faces(); ++f)
    input_area[seg.input.mesh.face_labels[f]] += triangle_area(seg.input.mesh, f);
  for (const auto& p : seg.parts.parts)
    for (size_t f = 0; f < p.mesh.num_faces(); ++f)
      if (p.face_neighbor[f] < 0) outer_area[p.label] += triangle_area(p.mesh, f);
  for (const auto& [label, area] : input_area)
    EXPECT_NEAR(outer_area[label], area, 1e-9 * area) << "label " << label;
  // Neighbouring parts' interface triangles coincide.
  EXPECT_EQ(seg.check.interface_mismatches, 0u);
}

// The extraction plan of a segmentation, re-checked independently in the
// reported order (check_extractable and a sampled sweep): every part the plan
// calls verified passes, every other one fails and is listed with its reason.
// Split pieces keep their part's label.
enum class PlanExpect {
  kUnsplit,   // verified without any split
  kVerified,  // verified, splits allowed
  kHonest,    // may be unverified, but then it must say which parts and why
};
void expect_plan(const Segmentation& seg, PlanExpect expect) {
  const ExtractionPlan& plan = seg.extraction;
  std::printf("[ plan ] %zu parts, %llu tets: %s (%.2f s)\n", seg.parts.parts.size(),
              static_cast<unsigned long long>(seg.tets), plan.message.c_str(), plan.seconds);
  if (expect != PlanExpect::kHonest) {
    EXPECT_TRUE(plan.verified) << plan.message;
    EXPECT_TRUE(plan.unextractable.empty());
  }
  if (expect == PlanExpect::kUnsplit) {
    EXPECT_TRUE(plan.splits.empty()) << plan.splits.size() << " splits";
  }
  if (!plan.verified) {
    EXPECT_FALSE(plan.unextractable.empty()) << "an unverified plan names its parts";
    for (uint32_t p : plan.unextractable) EXPECT_FALSE(plan.parts[p].problem.empty()) << p;
    EXPECT_NE(plan.message.find("unextractable"), std::string::npos) << plan.message;
  }
  for (const auto& s : plan.splits)
    for (uint32_t piece : s.pieces) EXPECT_EQ(seg.parts.parts[piece].label, s.label);
  test::expect_plan_holds(seg.parts, plan, bounding_box(seg.parts.positions).diagonal() / 40);
}

TEST(Pipeline, SphereWithCapInterfaceSpansTheLoop) {
  Segmentation seg = run(fixtures::sphere_with_cap(25, 4, 10), small_options(30'000));
  expect_valid(seg);
  ASSERT_EQ(seg.parts.parts.size(), 2u);
  ASSERT_EQ(seg.parts.interfaces.size(), 1u);
  // The interface should span the cap's boundary circle (z ≈ 10, radius ≈ 22.9) near its
  // plane. A wrong side choice (an interface hugging the sphere) reaches |z - 10| ≈ 15.
  std::set<uint32_t> verts;
  for (const auto& t : seg.parts.interfaces[0].triangles) verts.insert(t.begin(), t.end());
  double max_dev = 0, mean_dev = 0;
  for (uint32_t v : verts) {
    double d = std::fabs(seg.parts.positions[v][2] - 10.0);
    max_dev = std::max(max_dev, d);
    mean_dev += d / verts.size();
  }
  RecordProperty("interface_max_dev_mm", std::to_string(max_dev));
  RecordProperty("interface_mean_dev_mm", std::to_string(mean_dev));
  EXPECT_LT(max_dev, 7.0);
  EXPECT_LT(mean_dev, 3.0);
  // The interface is a disk-like sheet: its area is near the flat disk's, far from the
  // cap's outer area (an interface hugging the surface would have the cap's area).
  const double disk = M_PI * (25.0 * 25.0 - 10.0 * 10.0);
  EXPECT_LT(seg.parts.interfaces[0].area_mm2, 2.0 * disk);
  EXPECT_GT(seg.parts.interfaces[0].area_mm2, 0.9 * disk);
  expect_plan(seg, PlanExpect::kUnsplit);
}

// Six regions; the interfaces meet the cube's edges and corners in a band that
// smoothing leaves as tet faces (the thickness limit), and their tet-scale
// overhangs lock some parts, which are split (docs/method-extraction.md).
TEST(Pipeline, CubeSixColorsGivesSixRegions) {
  Segmentation seg = run(fixtures::cube_six_colors(20, 8), small_options());
  expect_valid(seg);
  EXPECT_EQ(seg.regions.regions.size(), 6u);
  expect_plan(seg, PlanExpect::kVerified);
}

TEST(Pipeline, TorusTwoBands) {
  // The two bands cut the body's tube into two patches: four regions, four parts.
  Segmentation seg = run(fixtures::torus_two_bands(), small_options(30'000));
  expect_valid(seg);
  EXPECT_EQ(seg.parts.parts.size(), 4u);
  expect_plan(seg, PlanExpect::kUnsplit);
}

TEST(Pipeline, DumbbellWithRing) {
  Segmentation seg = run(fixtures::dumbbell_with_ring(), small_options(30'000));
  expect_valid(seg);
  EXPECT_EQ(seg.parts.parts.size(), 3u);  // two ends, one ring
  // The painted band's region is a slab across the bar (fixtures.h): not locked.
  expect_plan(seg, PlanExpect::kUnsplit);
}

// The collar is an annulus around the bar, held by the balls: it must be cut
// into pieces of its own label, and then the plan verifies.
TEST(Pipeline, DumbbellCollarIsSplitAndVerifies) {
  // Locked before any split: without extraction the collar's part cannot
  // leave along the axis, across it or obliquely.
  {
    SegmentOptions off = small_options(30'000);
    off.extraction = false;
    Segmentation before = run(fixtures::dumbbell_with_collar(), off);
    ASSERT_EQ(before.parts.parts.size(), 2u);  // the body (one region, thanks to the key), the ring
    EXPECT_TRUE(before.extraction.extraction_order.empty());
    for (const auto& p : before.parts.parts) {
      if (p.label != 1) continue;
      std::vector<uint32_t> others;
      for (const auto& q : before.parts.parts)
        if (q.index != p.index) others.push_back(q.index);
      for (Vec3 d : {Vec3{0, 0, 1}, Vec3{0, 0, -1}, Vec3{1, 0, 0}, Vec3{0, -1, 0},
                     Vec3{0.6, 0.6, 0.529}, Vec3{-0.3, 0.2, -0.933}})
        EXPECT_FALSE(check_extractable(before.parts, p.index, d, others).ok())
            << "direction " << d[0] << " " << d[1] << " " << d[2];
    }
  }
  Segmentation seg = run(fixtures::dumbbell_with_collar(), small_options(30'000));
  expect_valid(seg);
  ASSERT_EQ(seg.regions.regions.size(), 2u);
  size_t ring_pieces = 0;
  for (const auto& p : seg.parts.parts) ring_pieces += p.label == 1;
  EXPECT_GE(ring_pieces, 2u) << "the collar is cut into pieces";
  ASSERT_GE(seg.extraction.splits.size(), 1u);
  for (const auto& s : seg.extraction.splits) EXPECT_EQ(s.label, 1u) << "only the collar is cut";
  expect_plan(seg, PlanExpect::kVerified);
}

// libcgal-demo meshes scaled to 100 mm (as shipped they are about 1 mm
// across, thinner than the minimum wall) and painted with 4 geodesic patches.
Segmentation real_mesh_run(const char* name, int max_splits = 16) {
  auto read = read_mesh(test::real_mesh_path(name));
  EXPECT_TRUE(read.ok()) << read.error().to_string();
  if (!read.ok()) return {};
  scale_to_longest_side(read->mesh.positions, 100);
  AttributedMesh painted = paint(read->mesh, {PaintMethod::kGeodesic, 4});
  SegmentOptions options = small_options(40'000);
  options.extract.max_splits = max_splits;
  Segmentation seg = run(std::move(painted), options);
  expect_valid(seg);
  EXPECT_EQ(seg.regions.regions.size(), 4u);
  return seg;
}

TEST(Pipeline, RealMeshesPaintedGeodesicallyVerify) {
  for (const char* name : {"elephant.off", "knot1.off"}) {
    SCOPED_TRACE(name);
    expect_plan(real_mesh_run(name), PlanExpect::kVerified);
  }
}

// A finer mesh has more tet-scale locks at the loops (370k tets here). Carving
// the material under the locking tets frees every part without a split.
// Without carving, the part-sized planes leave such a lock inside one piece
// and the same part is cut again; planes through the blocking faces are tried
// for them, and some split uses one. Either way every property of the
// earlier stages and of the plan holds (docs/method-extraction.md).
TEST(Pipeline, ElephantFineMeshIsFreedByCarving) {
  auto read = read_mesh(test::real_mesh_path("elephant.off"));
  ASSERT_TRUE(read.ok()) << read.error().to_string();
  scale_to_longest_side(read->mesh.positions, 100);
  SegmentOptions options;
  options.discretize.target_tets = 300'000;
  Segmentation seg = run(paint(read->mesh, {PaintMethod::kGeodesic, 4}), options);
  expect_valid(seg);
  expect_plan(seg, PlanExpect::kVerified);
  EXPECT_TRUE(seg.extraction.splits.empty());
  EXPECT_GE(seg.extraction.carved_parts, 1u);

  // Without carving the same mesh needs splits, and the plan stays honest:
  // what it claims verified is (the local planes through a small lock's
  // blocking faces: ExtractSplitRank.LocalPlanesGoThroughASmallLocksBlockingFaces).
  options.extract.carve = false;
  Segmentation planes = run(paint(read->mesh, {PaintMethod::kGeodesic, 4}), options);
  expect_valid(planes);
  expect_plan(planes, PlanExpect::kHonest);
  EXPECT_FALSE(planes.extraction.splits.empty());
}

// fandisk's patches meet its creases the way the six-colour cube's meet its
// edges. Before carving, 16 splits did not free it (docs/method-extraction.md);
// carving frees it without any (four allowed keep a regression short).
TEST(Pipeline, FandiskIsFreedWithoutSplits) {
  Segmentation seg = real_mesh_run("fandisk.off", 4);
  expect_plan(seg, PlanExpect::kVerified);
  EXPECT_TRUE(seg.extraction.splits.empty());
  EXPECT_GE(seg.extraction.carved_parts, 1u);
}

// The quick start's sample with the defaults. Its locks are one tet across,
// at the loop, where the painted boundary zigzags along the mesh edges.
// Carving frees both parts without a split. Without carving, straightening
// (which tries the least blocked direction's runners-up too) leaves 3 splits.
TEST(Pipeline, BundledSampleSplitsLittle) {
  auto read = read_mesh(std::filesystem::path(VOLSEG_SOURCE_DIR) / "samples" / "sphere_cap.obj");
  ASSERT_TRUE(read.ok()) << read.error().to_string();
  for (bool carve : {true, false}) {
    SCOPED_TRACE(carve ? "carving" : "no carving");
    SegmentOptions options;
    options.extract.carve = carve;
    Context ctx;
    auto seg = segment(*read, options, ctx);
    ASSERT_TRUE(seg.ok()) << seg.error().to_string();
    expect_valid(*seg);
    expect_plan(*seg, PlanExpect::kVerified);
    if (carve) {
      EXPECT_TRUE(seg->extraction.splits.empty());
      EXPECT_GE(seg->extraction.carved_parts, 1u);
    } else {
      EXPECT_LE(seg->extraction.splits.size(), 3u);
      EXPECT_GE(seg->extraction.straightened_parts, 1u);
    }
  }
}

TEST(Pipeline, DeterministicForTheSameOptions) {
  auto a = run(fixtures::sphere_with_cap(), small_options(15'000));
  auto b = run(fixtures::sphere_with_cap(), small_options(15'000));
  ASSERT_EQ(a.parts.parts.size(), b.parts.parts.size());
  EXPECT_EQ(a.tet_region, b.tet_region);
  for (size_t i = 0; i < a.parts.parts.size(); ++i)
    EXPECT_EQ(a.parts.parts[i].mesh.triangles, b.parts.parts[i].mesh.triangles);
}

TEST(Pipeline, BadInputIsAnInputError) {
  auto cube = fixtures::cube_six_colors(20, 2);
  cube.mesh.triangles.pop_back();
  cube.mesh.face_labels.pop_back();
  Context ctx;
  auto seg = segment(std::move(cube), small_options(), ctx);
  ASSERT_FALSE(seg.ok());
  EXPECT_EQ(seg.error().code, ErrorCode::kOpenBoundary);
  EXPECT_TRUE(is_input_error(seg.error().code));
}

TEST(Pipeline, CancelledContextStops) {
  Context ctx;
  ctx.cancel();
  auto seg = segment(fixtures::sphere_with_cap(), small_options(), ctx);
  ASSERT_FALSE(seg.ok());
  EXPECT_EQ(seg.error().code, ErrorCode::kCancelled);
}

}  // namespace
}  // namespace volseg
