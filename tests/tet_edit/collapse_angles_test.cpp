// The collapse step's small-angle pass (tet_edit/collapse_angles.cpp): part
// faces with an angle below 1° that exact cuts leave (needles with an edge of
// a few µm, caps with a corner nearly on the opposite edge) are edited away,
// and every invariant of the step still holds.
#include <gtest/gtest.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdio>
#include <string>
#include <string_view>

#include "detail/rebuild_parts.h"
#include "stage4_cases.h"
#include "tet_edit/collapse.h"
#include "tet_edit/plane_cut.h"
#include "test_support.h"
#include "volseg/export.h"
#include "volseg/io.h"
#include "volseg/paint.h"
#include "volseg/pipeline.h"

namespace volseg {
namespace {

using namespace test;  // NOLINT: the shared cases

constexpr int kEdge[6][2] = {{0, 1}, {0, 2}, {0, 3}, {1, 2}, {1, 3}, {2, 3}};

Vec3 minus(const Vec3& a, const Vec3& b) { return {a[0] - b[0], a[1] - b[1], a[2] - b[2]}; }
Vec3 cross3(const Vec3& u, const Vec3& v) {
  return {u[1] * v[2] - u[2] * v[1], u[2] * v[0] - u[0] * v[2], u[0] * v[1] - u[1] * v[0]};
}

// The angles (degrees) of a triangle.
std::array<double, 3> angles(const Vec3& a, const Vec3& b, const Vec3& c) {
  const std::array<Vec3, 3> p{a, b, c};
  std::array<double, 3> out{};
  for (int k = 0; k < 3; ++k) {
    const Vec3 u = minus(p[(k + 1) % 3], p[k]), w = minus(p[(k + 2) % 3], p[k]);
    out[k] = std::atan2(norm(cross3(u, w)), dot(u, w)) * 180 / M_PI;
  }
  return out;
}

struct FaceFigures {
  size_t faces = 0, below_1deg = 0, edges_below_1um = 0, caps = 0;
};

// Over the part faces as delivered (each part's triangles): angles below 1°
// (caps: those with an angle above 170°) and edges below 1 µm.
FaceFigures part_faces(const PartSet& ps) {
  FaceFigures f;
  for (const Part& p : ps.parts)
    for (const Tri& t : p.mesh.triangles) {
      const Vec3 &a = p.mesh.positions[t[0]], &b = p.mesh.positions[t[1]], &c = p.mesh.positions[t[2]];
      ++f.faces;
      const std::array<double, 3> x = angles(a, b, c);
      const double least = std::min({x[0], x[1], x[2]}), most = std::max({x[0], x[1], x[2]});
      if (least < 1) ++f.below_1deg;
      if (least < 1 && most > 170) ++f.caps;
      for (const auto& [u, v] : {std::pair{a, b}, std::pair{b, c}, std::pair{c, a}})
        if (norm(minus(u, v)) < 1e-3) ++f.edges_below_1um;
    }
  return f;
}

// The least corner height over the longest edge, over all tets.
double flattest(const TetMesh& m) {
  double f = 1;
  for (const auto& q : m.tets) {
    double longest = 0, h = 1e300;
    for (const auto& e : kEdge) longest = std::max(longest, norm(minus(m.positions[q[e[0]]], m.positions[q[e[1]]])));
    for (int k = 0; k < 4; ++k) {
      const Vec3& o = m.positions[q[kTetFace[k][0]]];
      const Vec3 n = cross3(minus(m.positions[q[kTetFace[k][1]]], o), minus(m.positions[q[kTetFace[k][2]]], o));
      h = std::min(h, std::fabs(dot(minus(m.positions[q[k]], o), n)) / norm(n));
    }
    f = std::min(f, h / longest);
  }
  return f;
}

// Two regions of a 4×4×4 box (x < 2 and the rest). Region 0 is cut exactly by
// two planes that pass 3 and 6 µm from grid vertices (above the 2 µm of the
// short edges, far below the 1 mm of the tets): the cuts leave faces below 1°
// on the interface and inside, a cap among them.
Case cut_near_the_grid() {
  Case c = box_case(4, 4, 4, {1, 1, 1}, {0, 0, 0}, [](const Vec3& p) { return p[0] < 2 ? 0u : 1u; },
                    {0, 1});
  Context ctx;
  // Each plane at a slant through a point 3 or 6 µm off a grid vertex: the
  // cut points on the edges steep to the plane land µm from the vertex, those
  // on edges along it far away, and the faces between them are needles, and
  // a cap where a far cut point lies nearly on the line to a near one.
  const std::array<std::pair<Vec3, Vec3>, 2> near{{{{1, 1, 1}, {0.3, 0.5, 0.8}}, {{1, 2, 2}, {-0.4, 0.7, 0.2}}}};
  for (size_t i = 0; i < near.size(); ++i) {
    const Vec3 n = unit(near[i].second);
    const double off = 3e-3 * static_cast<double>(1 + i % 3);
    const Vec3& x = near[i].first;
    const tet_edit::Plane plane{{x[0] + off * n[0], x[1] + off * n[1], x[2] + off * n[2]}, n};
    auto cut = tet_edit::cut_region(c.tets, c.region, 0, plane, 1e-12, ctx);
    EXPECT_TRUE(cut.ok()) << cut.error().to_string();
  }
  finish(c);
  return c;
}

struct Collapsed {
  Case c;
  tet_edit::CollapseResult r;
  FaceFigures before, after;
};

Collapsed collapse(double min_angle_deg) {
  Collapsed out{cut_near_the_grid(), {}, {}, {}};
  Case& c = out.c;
  out.before = part_faces(c.parts);
  Context ctx;
  tet_edit::CollapseOptions co;
  co.min_edge_mm = 2e-3;
  co.min_edge_rel = min_angle_deg > 0 ? 0.025 : 0;  // as stage 4 runs it, and as it was
  co.min_angle_deg = min_angle_deg;
  auto r = tet_edit::collapse_short_edges(c.tets, c.region, co, ctx);
  EXPECT_TRUE(r.ok()) << r.error().to_string();
  if (r.ok()) out.r = *r;
  auto parts = detail::rebuild_parts(c.tets, c.region, c.region_label, ctx);
  EXPECT_TRUE(parts.ok()) << parts.error().to_string();
  if (parts.ok()) c.parts = std::move(*parts);
  out.after = part_faces(c.parts);
  return out;
}

// Without the pass (min_angle_deg 0, the step as it was) the cuts' needles
// and caps stay; with it none is left, and the step's invariants hold: every
// tet positive and no flatter than 1e-6 of its longest edge (or than the
// flattest the cuts made), neighbours as rebuilt from scratch, every outer
// face in its input triangle's plane, the parts valid, conforming, and of the
// same total volume.
TEST(TetEditCollapseAngles, CutsNearTheGridLeaveNoFaceBelowOneDegree) {
  const Collapsed old_way = collapse(0);
  std::printf("[ measure ] part faces below 1 deg: %zu of %zu after the cuts (%zu caps), %zu after "
              "the short-edge collapses alone\n",
              old_way.before.below_1deg, old_way.before.faces, old_way.before.caps, old_way.after.below_1deg);
  ASSERT_GT(old_way.before.below_1deg, 20u);
  ASSERT_GT(old_way.before.caps, 0u);
  ASSERT_GT(part_faces(cut_near_the_grid().parts).below_1deg, 20u);  // the case is deterministic
  EXPECT_GT(old_way.after.below_1deg, 10u);  // what the pass is for

  Case fresh = cut_near_the_grid();
  const double volume0 = fresh.parts.parts[0].volume_mm3 + fresh.parts.parts[1].volume_mm3;
  const double flat_before = flattest(fresh.tets);
  Collapsed now = collapse(1);
  const Case& c = now.c;
  std::printf("[ measure ] with the pass: %zu of %zu below 1 deg, %zu edges below 1 um; %zu poor faces "
              "found, %zu left, %zu edits, %zu collapses\n",
              now.after.below_1deg, now.after.faces, now.after.edges_below_1um, now.r.small_angle_faces,
              now.r.small_angle_left, now.r.angle_edits, now.r.collapsed);
  EXPECT_EQ(now.after.below_1deg, 0u);
  EXPECT_EQ(now.after.edges_below_1um, 0u);
  EXPECT_EQ(now.r.small_angle_left, 0u);
  EXPECT_GT(now.r.angle_edits, 0u);

  for (size_t t = 0; t < c.tets.num_tets(); ++t) ASSERT_GT(tet_volume(c.tets, t), 0) << "tet " << t;
  EXPECT_GE(flattest(c.tets), std::min(1e-6, flat_before));
  TetMesh rebuilt = c.tets;
  build_neighbors(rebuilt);
  EXPECT_EQ(rebuilt.neighbors, c.tets.neighbors);
  for (const BoundaryFace& bf : c.tets.boundary) {
    const Tri& it = c.input.triangles[bf.input_face];
    const Vec3& o = c.input.positions[it[0]];
    const Vec3 n = unit(cross3(minus(c.input.positions[it[1]], o), minus(c.input.positions[it[2]], o)));
    for (int k = 0; k < 3; ++k)
      EXPECT_NEAR(dot(n, minus(c.tets.positions[c.tets.tets[bf.tet][kTetFace[bf.local][k]]], o)), 0, 1e-12);
  }
  expect_valid(c);
  EXPECT_NEAR(c.parts.parts[0].volume_mm3 + c.parts.parts[1].volume_mm3, volume0, 1e-9 * volume0);
}

// A caller that refuses every interface change keeps the interfaces, so the
// pass can only fix what lies off them; the invariants hold all the same.
TEST(TetEditCollapseAngles, TheCallerStillKeepsTheInterfaces) {
  Case c = cut_near_the_grid();
  Context ctx;
  auto r = tet_edit::collapse_short_edges(c.tets, c.region, {}, ctx,
                                          [](uint32_t, uint32_t, const Vec3&) { return false; });
  ASSERT_TRUE(r.ok()) << r.error().to_string();
  auto parts = detail::rebuild_parts(c.tets, c.region, c.region_label, ctx);
  ASSERT_TRUE(parts.ok()) << parts.error().to_string();
  c.parts = std::move(*parts);
  expect_valid(c);
}

// Issue 21 item 4 on a real run: the elephant in four geodesic patches at
// 100k tets (bench row scaling-elephant-100k, its flags). Its interfaces kept
// needles whose short-edge collapse the plan's clearance check refused both
// ways: 47 of 45,788 part faces below 1° (0.103 %), none of them input
// triangles. With an interface needle's short edge also contracted onto its
// midpoint (each end moving half as far), and a cap's collapses tried after
// flips, at most 0.1 % are left, the plan the same.
TEST(TetEditCollapseAngles, ElephantPartFacesBelowOneDegreeWithinATenthOfAPercent) {
  auto read = read_mesh(test::real_mesh_path("elephant.off"));
  ASSERT_TRUE(read.ok()) << read.error().to_string();
  for (Vec3& p : read->mesh.positions) p = {100 * p[0], 100 * p[1], 100 * p[2]};  // as bench/inputs has it
  SegmentOptions options;
  options.discretize.target_tets = 100'000;
  options.discretize.radius_edge_ratio = 2.0;
  options.smooth.min_thickness_mm = 1.0;
  options.partition.interface = InterfaceMethod::kStaircase;  // volseg_eval's default
  set_thin_walls(options, true);
  Context ctx;
  auto seg = segment(paint(read->mesh, {PaintMethod::kGeodesic, 4}), options, ctx);
  ASSERT_TRUE(seg.ok()) << seg.error().to_string();
  EXPECT_TRUE(seg->extraction.verified);
  EXPECT_TRUE(seg->extraction.splits.empty());
  // As delivered: binary STL (float32), read back by the delivered-file check.
  std::vector<std::string> files, names;
  for (size_t i = 0; i < seg->parts.parts.size(); ++i) {
    auto bytes = write_mesh_to_memory(part_mesh(*seg, i), MeshFormat::kStl);
    ASSERT_TRUE(bytes.ok()) << bytes.error().to_string();
    files.push_back(std::move(*bytes));
    names.push_back(part_file_name(*seg, i, MeshFormat::kStl));
  }
  const std::vector<std::string_view> views(files.begin(), files.end());
  const DeliveryCheck d = check_delivered_bytes(views, names, MeshFormat::kStl, *seg);
  ASSERT_TRUE(d.ok()) << d.message;
  size_t faces = 0, made = 0, short_edges = 0;
  for (const DeliveredPart& p : d.parts)
    faces += p.faces, made += p.small_angle_faces - p.input_small_angle_faces, short_edges += p.short_edges;
  std::printf("[ measure ] elephant 100k: %zu of %zu delivered part faces below 1 deg that the pipeline made "
              "(%.3f %%), %zu edges below 1 um\n", made, faces, 100.0 * made / faces, short_edges);
  ASSERT_GT(faces, 40'000u);
  EXPECT_LE(1000 * made, faces);
  EXPECT_EQ(short_edges, 0u);
}

TEST(TetEditCollapseAngles, BadAngleIsATypedError) {
  Case c = cut_near_the_grid();
  Context ctx;
  tet_edit::CollapseOptions co;
  co.min_angle_deg = 45;
  auto r = tet_edit::collapse_short_edges(c.tets, c.region, co, ctx);
  ASSERT_FALSE(r.ok());
  EXPECT_EQ(r.error().code, ErrorCode::kInvalidOption);
}

}  // namespace
}  // namespace volseg
