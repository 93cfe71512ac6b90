// Fit clearance (clearance.h): the printed gap between neighbours, the outer
// surface unchanged, valid parts and the assembly plan re-checked.
#include "volseg/clearance.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <fstream>
#include <nlohmann/json.hpp>

#include "test_support.h"
#include "volseg/export.h"
#include "volseg/fixtures.h"
#include "volseg/pipeline.h"
#include "volseg/verify.h"

namespace volseg {
namespace {

SegmentOptions small_options(double clearance) {
  SegmentOptions o;
  o.discretize.target_tets = 20'000;
  o.clearance.clearance_mm = clearance;
  return o;
}

Segmentation run(const AttributedMesh& mesh, const SegmentOptions& o) {
  Context ctx;
  auto seg = segment(mesh, o, ctx);
  EXPECT_TRUE(seg.ok()) << seg.error().to_string();
  return seg.ok() ? std::move(seg.value()) : Segmentation{};
}

// Interface-only vertices of a part (on no outer face), by local index.
std::vector<uint32_t> interface_only(const Part& p) {
  std::vector<char> outer(p.mesh.positions.size(), 0), iface(p.mesh.positions.size(), 0);
  for (size_t f = 0; f < p.mesh.triangles.size(); ++f)
    for (uint32_t v : p.mesh.triangles[f]) (p.face_neighbor[f] < 0 ? outer : iface)[v] = 1;
  std::vector<uint32_t> out;
  for (uint32_t v = 0; v < p.mesh.positions.size(); ++v)
    if (iface[v] && !outer[v]) out.push_back(v);
  return out;
}

// Vertices on a face that has a corner on an outer face (the seam's ring).
std::vector<char> next_to_seam(const Part& p) {
  std::vector<char> outer(p.mesh.positions.size(), 0), ring(p.mesh.positions.size(), 0);
  for (size_t f = 0; f < p.mesh.triangles.size(); ++f)
    if (p.face_neighbor[f] < 0)
      for (uint32_t v : p.mesh.triangles[f]) outer[v] = 1;
  for (const Tri& t : p.mesh.triangles)
    if (outer[t[0]] || outer[t[1]] || outer[t[2]])
      for (uint32_t v : t) ring[v] = 1;
  return ring;
}

double median(std::vector<double> v) {
  std::sort(v.begin(), v.end());
  return v.empty() ? 0 : v[v.size() / 2];
}

// The sphere's body and cap, 0.4 mm apart: measured independently (brute-force
// point-triangle distances), the gap from each part's interface vertices to
// the other part is the clearance; the outer faces are bit-identical to the
// run without clearance; each part is valid and gave up about
// clearance/2 × its interface area; the plan holds on the shrunk parts.
TEST(Clearance, GapBetweenNeighboursIsTheClearance) {
  const auto model = fixtures::sphere_with_cap();
  const double c = 0.4;
  const Segmentation exact = run(model, small_options(0));
  const Segmentation shrunk = run(model, small_options(c));
  ASSERT_EQ(exact.parts.parts.size(), 2u);
  ASSERT_EQ(shrunk.parts.parts.size(), 2u);
  EXPECT_FALSE(exact.clearance.applied);
  ASSERT_TRUE(shrunk.clearance.applied);
  EXPECT_TRUE(shrunk.clearance.plan_checked);
  EXPECT_TRUE(shrunk.clearance.plan_verified) << shrunk.clearance.plan_message;
  EXPECT_EQ(shrunk.clearance.turned_faces, 0u);
  EXPECT_EQ(shrunk.clearance.invalid_parts, 0u);
  for (size_t i = 0; i < 2; ++i) {
    const Part &a = shrunk.parts.parts[i], &b = shrunk.parts.parts[1 - i], &e = exact.parts.parts[i];
    ASSERT_EQ(a.mesh.triangles, e.mesh.triangles);
    // Outer surface: every outer face's corners exactly where they were.
    size_t outer = 0;
    for (size_t f = 0; f < a.mesh.triangles.size(); ++f)
      if (a.face_neighbor[f] < 0)
        for (uint32_t v : a.mesh.triangles[f]) {
          ASSERT_EQ(a.mesh.positions[v], e.mesh.positions[v]) << "part " << i << " vertex " << v;
          ++outer;
        }
    EXPECT_GT(outer, 100u);
    // The gap: exact parts touch, shrunk ones are c apart.
    // Away from the seam every vertex has a gap; next to it (a face from a
    // fixed vertex) a move that would make the part meet its own outer
    // surface is set to 0 (docs/method.md, "The move"): counted as shortened.
    const std::vector<char> by_seam = next_to_seam(a);
    std::vector<double> gap, touching;
    size_t closed_by_seam = 0;
    for (uint32_t v : interface_only(a)) {
      gap.push_back(test::surface_distance(b.mesh, a.mesh.positions[v]));
      touching.push_back(test::surface_distance(exact.parts.parts[1 - i].mesh, e.mesh.positions[v]));
      if (by_seam[v] && gap.back() == 0) ++closed_by_seam;
      else EXPECT_GT(gap.back(), 0) << "part " << i << " vertex " << v;
    }
    ASSERT_GT(gap.size(), 50u);
    EXPECT_LT(*std::max_element(touching.begin(), touching.end()), 1e-9);
    EXPECT_NEAR(median(gap), c, 0.1 * c) << "part " << i;
    EXPECT_LE(closed_by_seam, shrunk.clearance.shortened_vertices) << "part " << i;
    EXPECT_LE(closed_by_seam, gap.size() / 100) << "part " << i;
    // The part's own interface moved by c/2: the lost volume is about that
    // times its interface area.
    const double lost = e.volume_mm3 - signed_volume(a.mesh);
    EXPECT_NEAR(lost, c / 2 * e.interface_area_mm2, 0.2 * c / 2 * e.interface_area_mm2) << "part " << i;
    const PartCheck check = check_part(a);
    EXPECT_TRUE(check.ok()) << check.message;
    EXPECT_TRUE(test::topology(a.mesh).closed_manifold_oriented());
  }
  // Interface vertices are no longer shared between the parts.
  const OverlapCheck overlap = check_overlap(shrunk.parts, shrunk.clearance.volume_after_mm3);
  EXPECT_TRUE(overlap.ok()) << overlap.message;
  EXPECT_LT(shrunk.clearance.volume_after_mm3, shrunk.clearance.volume_before_mm3);
}

// The collar: bi-split ring pieces, junctions of three parts, acute creases.
// Every part stays valid, none overlaps another, the outer surface is kept,
// the plan holds with the clearance, and every interface side's median gap
// is the clearance.
TEST(Clearance, SplitPiecesAndJunctionsStayValid) {
  const double c = 0.2;
  const Segmentation seg = run(fixtures::dumbbell_with_collar(), small_options(c));
  ASSERT_TRUE(seg.clearance.applied);
  EXPECT_GE(seg.extraction.splits.size(), 1u);
  EXPECT_TRUE(seg.clearance.plan_verified) << seg.clearance.plan_message;
  EXPECT_EQ(seg.clearance.outer_vertices_moved, 0u);
  for (const Part& p : seg.parts.parts) {
    const PartCheck check = check_part(p);
    EXPECT_TRUE(check.ok()) << check.message;
  }
  EXPECT_TRUE(check_overlap(seg.parts, seg.clearance.volume_after_mm3).ok());
  ASSERT_FALSE(seg.clearance.gaps.empty());
  for (const InterfaceGap& g : seg.clearance.gaps)
    EXPECT_NEAR(g.gap.median_mm, c, 0.25 * c) << g.a << " across " << g.b;
}

// report.json records the clearance, and the delivered part files (read back)
// add up to the shrunk volume.
TEST(Clearance, RecordedInReportAndDelivered) {
  const SegmentOptions o = small_options(0.3);
  const Segmentation seg = run(fixtures::sphere_with_cap(), o);
  ExportOptions eo;
  const auto dir = test::temp_dir();
  auto out = export_segmentation(seg, o, eo, dir);
  ASSERT_TRUE(out.ok()) << out.error().to_string();
  EXPECT_TRUE(out->delivery.ok()) << out->delivery.message;
  std::ifstream f(out->report);
  const auto j = nlohmann::json::parse(f);
  EXPECT_EQ(j["parameters"]["clearance_mm"], 0.3);
  ASSERT_TRUE(j["clearance"].is_object());
  EXPECT_EQ(j["clearance"]["clearance_mm"], 0.3);
  EXPECT_EQ(j["clearance"]["plan_verified"], true);
  ASSERT_EQ(j["clearance"]["gaps"].size(), 2u);  // one interface, both sides
  EXPECT_NEAR(j["clearance"]["gaps"][0]["median_mm"].get<double>(), 0.3, 0.03);
}

TEST(Clearance, ZeroChangesNothing) {
  const Segmentation seg = run(fixtures::sphere_with_cap(), small_options(0));
  PartSet parts = seg.parts;
  Context ctx;
  auto r = apply_clearance(parts, &seg.extraction, ClearanceOptions{}, ctx);
  ASSERT_TRUE(r.ok());
  EXPECT_FALSE(r->applied);
  EXPECT_EQ(parts.positions, seg.parts.positions);
}

TEST(Clearance, BadValuesAreTypedErrors) {
  const Segmentation seg = run(fixtures::sphere_with_cap(), small_options(0));
  for (double bad : {-0.1, double(NAN), double(INFINITY)}) {
    PartSet parts = seg.parts;
    Context ctx;
    ClearanceOptions o;
    o.clearance_mm = bad;
    auto r = apply_clearance(parts, &seg.extraction, o, ctx);
    ASSERT_FALSE(r.ok());
    EXPECT_EQ(r.error().code, ErrorCode::kInvalidOption);
  }
  // Far more than the cap is thick: the shrunk parts would be invalid; the
  // error names the clearance and the parts stay as they were.
  PartSet parts = seg.parts;
  Context ctx;
  ClearanceOptions o;
  o.clearance_mm = 30;
  auto r = apply_clearance(parts, &seg.extraction, o, ctx);
  ASSERT_FALSE(r.ok());
  EXPECT_EQ(r.error().code, ErrorCode::kInvalidOption);
  EXPECT_NE(r.error().message.find("clearance"), std::string::npos) << r.error().message;
  EXPECT_EQ(parts.positions, seg.parts.positions);
}

}  // namespace
}  // namespace volseg
