// outer_flips.h flip_outer_faces: exact splits of long axis-parallel outer
// edges and coplanar flips of the outer faces remove the needles they can
// and nothing else. On a kite prism whose top and bottom are each split into
// a fat triangle and a 0.72° cap (the cap's edge is the kite's long
// diagonal), the flips leave no face below 1°, every new face lies exactly
// in its input triangle's plane, each plane keeps its area, the volume is
// the same to the last bit, and the part stays a closed oriented manifold; a
// quad off its plane by 2^-20 mm, a pair of two labels and a pair with an
// interface face are left alone. A 64 × 1 × 1 bar's eight 0.9° needles,
// which no flip removes, go with points exactly on its long edges, which no
// interface edge gets. Through segment(), the prism's part loses its two
// caps, and the parts' volume is unchanged.
#include <gtest/gtest.h>

#include <CGAL/Exact_predicates_inexact_constructions_kernel.h>

#include <algorithm>
#include <cmath>
#include <map>

#include "detail/vec3_ops.h"
#include "test_support.h"
#include "volseg/outer_flips.h"
#include "volseg/pipeline.h"

namespace volseg {
namespace {

using K = CGAL::Exact_predicates_inexact_constructions_kernel;

// Kite A(0,0) D(5,-10) B(10,0) C(5,1/16), counter-clockwise seen from +z;
// bottom at z = 0 (vertices 0-3), top at z = 8 (4-7). All coordinates are
// dyadic with few bits, so areas and volumes below are exact in double.
TriMesh kite_prism() {
  TriMesh m;
  const double xy[4][2] = {{0, 0}, {5, -10}, {10, 0}, {5, 0.0625}};  // A D B C
  for (double z : {0.0, 8.0})
    for (const auto& p : xy) m.positions.push_back({p[0], p[1], z});
  const uint32_t A = 0, D = 1, B = 2, C = 3, up = 4;
  m.triangles = {{A + up, D + up, B + up}, {A + up, B + up, C + up},  // top: fat, cap
                 {A, B, D}, {A, C, B}};                                // bottom: fat, cap
  for (uint32_t i = 0; i < 4; ++i) {  // sides, outward
    const uint32_t u = i, v = (i + 1) % 4;
    m.triangles.push_back({u, v, v + up});
    m.triangles.push_back({u, v + up, u + up});
  }
  m.face_labels.assign(m.triangles.size(), 0);
  return m;
}

// The mesh as the one part of a set: every face outer, on itself as input.
PartSet one_part(const TriMesh& m) {
  PartSet s;
  s.positions = m.positions;
  Part p;
  p.mesh = m;
  for (uint32_t v = 0; v < m.positions.size(); ++v) p.global_vertex.push_back(v);
  p.face_neighbor.assign(m.triangles.size(), -1);
  for (uint32_t f = 0; f < m.triangles.size(); ++f) p.face_input.push_back(f);
  p.face_tet.assign(m.triangles.size(), 0);
  s.parts.push_back(std::move(p));
  return s;
}

double min_angle(const TriMesh& m) {
  double least = 180;
  for (const Tri& t : m.triangles)
    for (int k = 0; k < 3; ++k) {
      const Vec3& o = m.positions[t[k]];
      const Vec3 u = sub(m.positions[t[(k + 1) % 3]], o), w = sub(m.positions[t[(k + 2) % 3]], o);
      least = std::min(least, std::atan2(norm(cross(u, w)), dot(u, w)) * 180 / 3.14159265358979323846);
    }
  return least;
}

K::Point_3 point(const Vec3& p) { return {p[0], p[1], p[2]}; }

// Every face of `after` exactly in the plane of its face_input's triangle of
// `input`, with the same orientation, each input plane's area kept, the
// volume the same to the last bit (dyadic coordinates) and the surface a
// closed oriented manifold.
void expect_same_solid(const TriMesh& input, const Part& after) {
  EXPECT_EQ(signed_volume(after.mesh), signed_volume(input));
  EXPECT_TRUE(test::topology(after.mesh).closed_manifold_oriented());
  std::map<uint32_t, double> area_before, area_after;  // by the input face's plane (its first face)
  auto plane_of = [&](uint32_t f) {
    for (uint32_t g = 0; g < input.triangles.size(); ++g) {
      const Tri& t = input.triangles[g];
      bool same = true;
      for (uint32_t v : input.triangles[f])
        same = same && CGAL::orientation(point(input.positions[t[0]]), point(input.positions[t[1]]),
                                         point(input.positions[t[2]]),
                                         point(input.positions[v])) == CGAL::COPLANAR;
      if (same) return g;
    }
    return f;
  };
  for (uint32_t f = 0; f < input.triangles.size(); ++f)
    area_before[plane_of(f)] += 0.5 * norm(cross(sub(input.positions[input.triangles[f][1]],
                                                     input.positions[input.triangles[f][0]]),
                                                 sub(input.positions[input.triangles[f][2]],
                                                     input.positions[input.triangles[f][0]])));
  const TriMesh& m = after.mesh;
  for (uint32_t f = 0; f < m.triangles.size(); ++f) {
    const Tri& in = input.triangles[after.face_input[f]];
    const Tri& t = m.triangles[f];
    for (uint32_t v : t)
      EXPECT_EQ(CGAL::orientation(point(input.positions[in[0]]), point(input.positions[in[1]]),
                                  point(input.positions[in[2]]), point(m.positions[v])),
                CGAL::COPLANAR)
          << "face " << f;
    const Vec3 n = cross(sub(m.positions[t[1]], m.positions[t[0]]), sub(m.positions[t[2]], m.positions[t[0]]));
    const Vec3 n0 = cross(sub(input.positions[in[1]], input.positions[in[0]]),
                          sub(input.positions[in[2]], input.positions[in[0]]));
    EXPECT_GT(dot(n, n0), 0) << "face " << f << " turned over";
    area_after[plane_of(after.face_input[f])] += 0.5 * norm(n);
  }
  EXPECT_EQ(area_before, area_after);
}

TEST(OuterFlips, KiteCapsAreFlippedAwayAndTheSurfaceIsTheSame) {
  const TriMesh input = kite_prism();
  PartSet set = one_part(input);
  ASSERT_LT(min_angle(input), 1.0);
  const OuterFlipStats s = flip_outer_faces(set);
  const Part& p = set.parts[0];
  EXPECT_EQ(s.flips, 2u);
  EXPECT_EQ(s.small_angle_before, 2u);
  EXPECT_EQ(s.small_angle_after, 0u);
  EXPECT_GT(min_angle(p.mesh), 26.0);
  EXPECT_EQ(p.mesh.triangles.size(), input.triangles.size());
  expect_same_solid(input, p);
}

TEST(OuterFlips, OffPlaneQuadIsKept) {
  TriMesh input = kite_prism();
  input.positions[7][2] += std::ldexp(1.0, -20);  // the top's C: top quad off its plane
  PartSet set = one_part(input);
  const OuterFlipStats s = flip_outer_faces(set);
  const Part& p = set.parts[0];
  EXPECT_EQ(p.mesh.triangles[0], input.triangles[0]);  // the top kept
  EXPECT_EQ(p.mesh.triangles[1], input.triangles[1]);
  EXPECT_NE(p.mesh.triangles[3], input.triangles[3]);  // the bottom's cap flipped
  EXPECT_EQ(s.small_angle_after, 1u);
  // The two sides at C, still planar (C moved in their vertical planes), may
  // flip to trapezoids' better diagonals; the surface stays the same.
  expect_same_solid(input, p);
}

TEST(OuterFlips, LabelsAndInterfacesAreKept) {
  const TriMesh input = kite_prism();
  PartSet set = one_part(input);
  set.parts[0].mesh.face_labels[1] = 1;  // top cap of another label
  set.parts[0].face_neighbor[3] = 1;     // bottom cap an interface face
  EXPECT_EQ(flip_outer_faces(set).flips, 0u);
  EXPECT_EQ(set.parts[0].mesh.triangles, input.triangles);
}

// A bar 64 × 1 × 1 mm, each side a rectangle split by its diagonal: eight
// 0.9° needles that no flip removes. Its long edges are parallel to x, so
// points exactly on them split the sides into a ladder of fat triangles.
TriMesh bar() {
  TriMesh m;
  for (int i = 0; i < 8; ++i) m.positions.push_back({64.0 * (i & 1), 1.0 * ((i >> 1) & 1), 1.0 * ((i >> 2) & 1)});
  const int quads[6][4] = {{0, 2, 3, 1}, {4, 5, 7, 6}, {0, 1, 5, 4}, {2, 6, 7, 3}, {0, 4, 6, 2}, {1, 3, 7, 5}};
  for (const auto& q : quads) {
    m.triangles.push_back({uint32_t(q[0]), uint32_t(q[1]), uint32_t(q[2])});
    m.triangles.push_back({uint32_t(q[0]), uint32_t(q[2]), uint32_t(q[3])});
  }
  m.face_labels.assign(m.triangles.size(), 0);
  return m;
}

TEST(OuterFlips, BarSidesAreSplitExactlyIntoFatTriangles) {
  const TriMesh input = bar();
  PartSet set = one_part(input);
  OuterFlipOptions off;
  off.split_strips = false;
  PartSet plain = set;
  EXPECT_EQ(flip_outer_faces(plain, off).small_angle_after, 8u);  // flips alone: all kept
  const OuterFlipStats s = flip_outer_faces(set);
  const Part& p = set.parts[0];
  EXPECT_EQ(s.small_angle_before, 8u);
  EXPECT_EQ(s.small_angle_after, 0u);
  EXPECT_GT(s.split_vertices, 0u);
  EXPECT_GT(min_angle(p.mesh), 1.0);
  expect_same_solid(input, p);
  // The new vertices: numbered after the set's, each exactly on a long edge.
  ASSERT_EQ(p.global_vertex.size(), p.mesh.positions.size());
  ASSERT_EQ(set.positions.size(), input.positions.size() + s.split_vertices);
  for (size_t v = input.positions.size(); v < p.mesh.positions.size(); ++v) {
    const Vec3& x = p.mesh.positions[v];
    EXPECT_EQ(set.positions[p.global_vertex[v]], x);
    EXPECT_TRUE(x[0] > 0 && x[0] < 64 && (x[1] == 0 || x[1] == 1) && (x[2] == 0 || x[2] == 1));
  }
}

TEST(OuterFlips, EdgesOfAnInterfaceAreNotSplit) {
  const TriMesh input = bar();
  PartSet set = one_part(input);
  for (int32_t& n : set.parts[0].face_neighbor) n = 1;  // every face on an interface
  const OuterFlipStats s = flip_outer_faces(set);
  EXPECT_EQ(s.split_vertices, 0u);
  EXPECT_EQ(set.parts[0].mesh.triangles, input.triangles);
  EXPECT_EQ(set.positions.size(), input.positions.size());
}

TEST(OuterFlips, SegmentRemovesTheKitesCaps) {
  double volumes[2] = {0, 0};
  size_t small[2] = {0, 0};
  for (int on = 0; on < 2; ++on) {
    AttributedMesh in;
    in.mesh = kite_prism();
    in.mesh.face_labels[0] = in.mesh.face_labels[1] = 1;  // the top another colour
    complete_palette(in.mesh, in.palette);
    SegmentOptions o;
    o.discretize.target_tets = 2'000;
    o.outer_flips = on == 1;
    Context ctx;
    auto seg = segment(in, o, ctx);
    ASSERT_TRUE(seg) << seg.error().message;
    ASSERT_TRUE(seg->check.ok()) << seg->check.message;
    for (const Part& p : seg->parts.parts) {
      EXPECT_TRUE(test::topology(p.mesh).closed_manifold_oriented());
      volumes[on] += signed_volume(p.mesh);
      for (const Tri& t : p.mesh.triangles) {
        TriMesh one;
        one.positions = p.mesh.positions;
        one.triangles = {t};
        small[on] += min_angle(one) < 1.0;
      }
    }
  }
  EXPECT_GE(small[0], 2u);  // the two caps, kept by TetGen -Y
  EXPECT_EQ(small[1], 0u);
  EXPECT_NEAR(volumes[1], volumes[0], 1e-9 * volumes[0]);
}

}  // namespace
}  // namespace volseg
