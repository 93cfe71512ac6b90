#include "volseg/verify.h"

#include <gtest/gtest.h>

#include <chrono>
#include <cmath>
#include <cstdio>
#include <iterator>
#include <set>

#include "grid_scene.h"
#include "volseg/parts.h"

namespace volseg {
namespace {

using Scene = test::GridScene;

using test::TetGrid;

Scene halves() {
  return test::partition_grid(test::make_tet_grid(5, 4, 6, {1, 1.2, 0.9}),
                     [](const Vec3& p) { return p[0] < 2 ? 0u : 1u; }, {0, 1});
}

void remove_face(Part& p, size_t f) {
  p.mesh.triangles.erase(p.mesh.triangles.begin() + f);
  p.mesh.face_labels.erase(p.mesh.face_labels.begin() + f);
  p.face_neighbor.erase(p.face_neighbor.begin() + f);
  p.face_input.erase(p.face_input.begin() + f);
  p.face_tet.erase(p.face_tet.begin() + f);
}

size_t first_outer_face(const Part& p) {
  for (size_t f = 0; f < p.face_neighbor.size(); ++f)
    if (p.face_neighbor[f] < 0) return f;
  return 0;
}

// Only the flags named in `failing` are false.
void expect_only_failing(const PartCheck& c, const std::set<std::string>& failing) {
  const std::pair<const char*, bool> flags[] = {
      {"closed", c.closed},           {"manifold_edges", c.manifold_edges},
      {"manifold_vertices", c.manifold_vertices}, {"oriented", c.oriented},
      {"outward", c.outward},         {"connected", c.connected},
      {"intersection_free", c.intersection_free}, {"single_label", c.single_label}};
  for (const auto& [name, value] : flags)
    EXPECT_EQ(value, !failing.count(name)) << name << " — " << c.message;
  EXPECT_EQ(c.ok(), failing.empty());
  EXPECT_EQ(c.message.empty(), failing.empty()) << c.message;
}

TEST(VerifyTest, GridPartitionsPass) {
  std::vector<Scene> cases;
  cases.push_back(halves());
  cases.push_back(test::partition_grid(test::make_tet_grid(7, 6, 8, {1, 1.1, 0.8}),
                              [](const Vec3& p) {
                                double dx = p[0] - 3.4, dy = p[1] - 3.2, dz = p[2] - 3.1;
                                return dx * dx + dy * dy + dz * dz < 2.2 * 2.2 ? 1u : 0u;
                              },
                              {0, 1}));
  cases.push_back(test::partition_grid(test::make_tet_grid(4, 5, 9),
                              [](const Vec3& p) { return p[2] < 3 ? 0u : (p[2] < 6 ? 1u : 2u); },
                              {4, 2, 4}));
  cases.push_back(test::partition_grid(test::make_tet_grid(6, 6, 6),
                              [](const Vec3& p) { return p[0] + 0.5 * p[1] - 0.7 * p[2] < 1 ? 0u : 1u; },
                              {1, 0}));
  for (size_t i = 0; i < cases.size(); ++i) {
    SCOPED_TRACE("case " + std::to_string(i));
    const Scene& s = cases[i];
    PartSetCheck c = check_partset(s.ps, s.g.tets, s.g.input);
    EXPECT_TRUE(c.ok()) << c.message;
    EXPECT_TRUE(c.message.empty());
    EXPECT_EQ(c.conformance, 1.0);
    EXPECT_LT(c.relative_volume_error, 1e-9);
    EXPECT_NEAR(c.volume_sum_mm3, s.g.volume(), 1e-9 * s.g.volume());
    EXPECT_NEAR(c.tet_volume_mm3, s.g.volume(), 1e-9 * s.g.volume());
    EXPECT_LT(c.coverage_relative_error, 1e-12);
    EXPECT_EQ(c.interface_mismatches, 0u);
    EXPECT_EQ(c.missing_boundary_faces + c.extra_outer_faces, 0u);
    ASSERT_EQ(c.parts.size(), s.ps.parts.size());
    for (const PartCheck& pc : c.parts) expect_only_failing(pc, {});
    EXPECT_TRUE(c.overlap.checked_intersections);
    EXPECT_GT(c.overlap.union_faces, 0u);
    EXPECT_EQ(c.overlap.intersecting_pairs, 0u);
  }
  // The shell around the ball: one piece with one cavity.
  EXPECT_EQ(check_part(cases[1].ps.parts[0]).cavities, 1u);
  EXPECT_EQ(check_part(cases[1].ps.parts[0]).components, 2u);
  EXPECT_EQ(check_part(cases[1].ps.parts[1]).cavities, 0u);
}

TEST(VerifyTest, ConformanceIsExactlyOneOnRetiledInputFaces) {
  // 12 input triangles, each tiled by many outer faces, one label.
  TetGrid g = test::make_tet_grid(5, 5, 5, {1, 1.5, 0.7});
  for (auto& l : g.input.face_labels) l = 0;
  for (auto& bf : g.tets.boundary) bf.label = 0;
  std::vector<uint32_t> region = test::regions_by_cube(g, [](const Vec3& p) { return p[1] < 3 ? 0u : 1u; });
  Context ctx;
  auto ps = extract_parts(g.tets, region, {0, 0}, ctx);
  ASSERT_TRUE(ps.ok());
  PartSetCheck c = check_partset(*ps, g.tets, g.input);
  EXPECT_TRUE(c.ok()) << c.message;
  EXPECT_EQ(c.conformance, 1.0);
}

TEST(VerifyTest, ConformanceMeasuresTheMislabelledArea) {
  // Side-labelled box (−x:0, +x:1, …) cut in two at x = 2.5 with labels 0 and 1:
  // only the ±x sides conform.
  TetGrid g = test::make_tet_grid(5, 5, 5, {1, 1.5, 0.7});
  std::vector<uint32_t> region = test::regions_by_cube(g, [](const Vec3& p) { return p[0] < 2.5 ? 0u : 1u; });
  Context ctx;
  auto ps = extract_parts(g.tets, region, {0, 1}, ctx);
  ASSERT_TRUE(ps.ok());
  PartSetCheck c = check_partset(*ps, g.tets, g.input);
  const Vec3 L = g.size();
  EXPECT_NEAR(c.conformance, 2 * L[1] * L[2] / g.area(), 1e-12);
  EXPECT_FALSE(c.ok());
  EXPECT_NE(c.message.find("label"), std::string::npos) << c.message;
  for (const PartCheck& pc : c.parts) expect_only_failing(pc, {"single_label"});
  EXPECT_LT(c.relative_volume_error, 1e-9);
  EXPECT_EQ(c.interface_mismatches, 0u);
}

TEST(VerifyTest, OuterFaceOfAnotherLabelIsCaught) {
  Scene s = halves();
  // Relabel one input face on part 0's side: part 0 now has a face of label 1.
  const Part& p0 = s.ps.parts[0];
  const size_t f = first_outer_face(p0);
  const uint32_t input_face = p0.face_input[f];
  s.g.input.face_labels[input_face] = 1;
  for (auto& bf : s.g.tets.boundary)
    if (bf.input_face == input_face) bf.label = 1;
  Context ctx;
  auto ps = extract_parts(s.g.tets, s.region, s.labels, ctx);
  ASSERT_TRUE(ps.ok());
  PartSetCheck c = check_partset(*ps, s.g.tets, s.g.input);
  EXPECT_FALSE(c.ok());
  expect_only_failing(c.parts[0], {"single_label"});
  expect_only_failing(c.parts[1], {});
  EXPECT_EQ(c.parts[0].label_mismatches, 1u);
  TriMesh one{s.g.input.positions, {s.g.input.triangles[input_face]}, {0}};
  EXPECT_NEAR(c.conformance, 1 - triangle_area(one, 0) / s.g.area(), 1e-12);
  EXPECT_LT(c.conformance, 1.0);
}

TEST(VerifyTest, RemovedFaceIsOpen) {
  Scene s = halves();
  remove_face(s.ps.parts[0], first_outer_face(s.ps.parts[0]));
  PartCheck pc = check_part(s.ps.parts[0]);
  expect_only_failing(pc, {"closed"});
  EXPECT_EQ(pc.boundary_edges, 3u);
  EXPECT_NE(pc.message.find("3 boundary edges"), std::string::npos) << pc.message;
  PartSetCheck c = check_partset(s.ps, s.g.tets, s.g.input);
  EXPECT_FALSE(c.ok());
  EXPECT_EQ(c.failed_parts, 1u);
  EXPECT_EQ(c.missing_boundary_faces, 1u);
  EXPECT_GT(c.relative_volume_error, 0);

  // An interface face removed: its twin in the neighbour has no partner.
  Scene t = halves();
  Part& p0 = t.ps.parts[0];
  for (size_t f = 0; f < p0.face_neighbor.size(); ++f)
    if (p0.face_neighbor[f] >= 0) {
      remove_face(p0, f);
      break;
    }
  PartSetCheck ci = check_partset(t.ps, t.g.tets, t.g.input);
  EXPECT_EQ(ci.interface_mismatches, 1u);
  EXPECT_GT(ci.interface_list_mismatches, 0u);
  EXPECT_EQ(ci.missing_boundary_faces, 0u);
}

TEST(VerifyTest, FlippedFaceIsMisoriented) {
  Scene s = halves();
  Part& p = s.ps.parts[1];
  Tri& t = p.mesh.triangles[first_outer_face(p)];
  std::swap(t[1], t[2]);
  PartCheck pc = check_part(p);
  expect_only_failing(pc, {"oriented"});
  EXPECT_EQ(pc.misoriented_edges, 3u);
  EXPECT_FALSE(check_partset(s.ps, s.g.tets, s.g.input).ok());

  // Every face flipped: consistently oriented, but inward.
  Scene r = halves();
  for (Tri& f : r.ps.parts[0].mesh.triangles) std::swap(f[1], f[2]);
  PartCheck inward = check_part(r.ps.parts[0]);
  expect_only_failing(inward, {"outward", "connected"});
  EXPECT_LT(inward.volume_mm3, 0);
}

TEST(VerifyTest, CheckerboardIsNonManifold) {
  TetGrid g = test::make_tet_grid(2, 2, 2);
  std::vector<uint32_t> region(g.tets.num_tets());
  for (size_t t = 0; t < region.size(); ++t) {
    const auto& c = g.tet_cube[t];
    region[t] = static_cast<uint32_t>((c[0] + c[1] + c[2]) % 2);
  }
  std::vector<uint32_t> labels{0, 1};
  test::use_fine_input(g, [&](size_t t) { return labels[region[t]]; });
  Context ctx;
  auto ps = extract_parts(g.tets, region, labels, ctx);
  ASSERT_TRUE(ps.ok());
  for (const Part& p : ps->parts) {
    PartCheck pc = check_part(p);
    EXPECT_FALSE(pc.manifold_edges);
    EXPECT_GT(pc.nonmanifold_edges, 0u);
    EXPECT_TRUE(pc.closed);
    EXPECT_TRUE(pc.oriented);
    EXPECT_NE(pc.message.find("more than two faces"), std::string::npos) << pc.message;
  }
  PartSetCheck c = check_partset(*ps, g.tets, g.input);
  EXPECT_FALSE(c.ok());
  EXPECT_EQ(c.failed_parts, 2u);
  // Everything else about the partition is right.
  EXPECT_EQ(c.conformance, 1.0);
  EXPECT_EQ(c.interface_mismatches, 0u);
  EXPECT_LT(c.relative_volume_error, 1e-9);
}

TEST(VerifyTest, CubesTouchingAtACornerAreNonManifoldVertices) {
  TetGrid g = test::make_tet_grid(2, 2, 2);
  std::vector<uint32_t> region(g.tets.num_tets());
  for (size_t t = 0; t < region.size(); ++t) {
    const auto& c = g.tet_cube[t];
    int s = c[0] + c[1] + c[2];
    region[t] = (s == 0 || s == 3) ? 1u : 0u;  // cubes (0,0,0) and (1,1,1)
  }
  test::use_fine_input(g, [&](size_t t) { return region[t]; });
  Context ctx;
  auto ps = extract_parts(g.tets, region, {0, 1}, ctx);
  ASSERT_TRUE(ps.ok());
  PartCheck two = check_part(ps->parts[1]);
  expect_only_failing(two, {"manifold_vertices", "connected"});
  EXPECT_EQ(two.nonmanifold_vertices, 1u);
  EXPECT_NE(two.message.find(" (2 fans)"), std::string::npos) << two.message;
  EXPECT_EQ(two.components, 2u);
  PartCheck rest = check_part(ps->parts[0]);
  expect_only_failing(rest, {"manifold_vertices"});
  EXPECT_EQ(rest.nonmanifold_vertices, 1u);
}

TEST(VerifyTest, SoupIntersectionCases) {
  auto pairs = [](std::vector<Vec3> p, std::vector<Tri> t) { return soup_self_intersections(p, t); };
  // Two triangles piercing each other.
  EXPECT_EQ(pairs({{0, 0, 0}, {2, 0, 0}, {0, 2, 0}, {0.5, 0.5, -1}, {0.5, 0.5, 1}, {3, 3, 0.2}},
                  {{0, 1, 2}, {3, 4, 5}}).pairs, 1u);
  // Apart.
  EXPECT_EQ(pairs({{0, 0, 0}, {1, 0, 0}, {0, 1, 0}, {0, 0, 1}, {1, 0, 1}, {0, 1, 1}},
                  {{0, 1, 2}, {3, 4, 5}}).pairs, 0u);
  // Shared edge: a roof (0), a flat quad (0), a fold onto itself (1).
  EXPECT_EQ(pairs({{0, 0, 0}, {1, 0, 0}, {0.5, 1, 0}, {0.5, -1, 0.5}}, {{0, 1, 2}, {1, 0, 3}}).pairs, 0u);
  EXPECT_EQ(pairs({{0, 0, 0}, {1, 0, 0}, {0.5, 1, 0}, {0.5, -1, 0}}, {{0, 1, 2}, {1, 0, 3}}).pairs, 0u);
  EXPECT_EQ(pairs({{0, 0, 0}, {1, 0, 0}, {0.5, 1, 0}, {0.3, 0.5, 0}}, {{0, 1, 2}, {1, 0, 3}}).pairs, 1u);
  // Shared vertex: apart (0), the other face passing through (1).
  EXPECT_EQ(pairs({{0, 0, 0}, {1, 0, 0}, {0, 1, 0}, {-1, 0, 0.5}, {0, -1, 0.5}}, {{0, 1, 2}, {0, 3, 4}}).pairs, 0u);
  EXPECT_EQ(pairs({{0, 0, 0}, {1, 0, 0}, {0, 1, 0}, {0.3, 0.3, -1}, {0.3, 0.3, 1}}, {{0, 1, 2}, {0, 3, 4}}).pairs, 1u);
  // The same triangle twice, and two faces touching at a point under different indices.
  EXPECT_EQ(pairs({{0, 0, 0}, {1, 0, 0}, {0, 1, 0}}, {{0, 1, 2}, {0, 2, 1}}).pairs, 1u);
  EXPECT_EQ(pairs({{0, 0, 0}, {1, 0, 0}, {0, 1, 0}, {0, 0, 0}, {-1, 0, 0}, {0, -1, 1}},
                  {{0, 1, 2}, {3, 4, 5}}).pairs, 1u);
  // Degenerate and out-of-range faces are counted, not tested.
  SoupIntersections d = pairs({{0, 0, 0}, {1, 0, 0}, {2, 0, 0}}, {{0, 1, 2}, {0, 1, 7}, {1, 1, 2}});
  EXPECT_EQ(d.degenerate, 3u);
  EXPECT_EQ(d.pairs, 0u);
  EXPECT_TRUE(d.error.empty());
}

TEST(VerifyTest, SelfIntersectingPartIsCaught) {
  // One part, the whole box; a vertex of the top side pushed through the bottom.
  TetGrid g = test::make_tet_grid(3, 3, 3);
  std::vector<uint32_t> region(g.tets.num_tets(), 0);
  Context ctx;
  auto ps = extract_parts(g.tets, region, {0}, ctx);
  ASSERT_TRUE(ps.ok());
  std::vector<Vec3> moved = ps->positions;
  uint32_t top = 0;
  for (uint32_t v = 0; v < moved.size(); ++v)
    if (moved[v] == Vec3{1, 1, 3}) top = v;
  moved[top][2] = -1;
  ASSERT_TRUE(update_positions(*ps, moved).ok());
  PartCheck pc = check_part(ps->parts[0]);
  expect_only_failing(pc, {"intersection_free", "single_label"});
  EXPECT_GT(pc.self_intersections, 0u);
  EXPECT_NE(pc.message.find("intersecting face pairs"), std::string::npos) << pc.message;
  VerifyOptions no_si;
  no_si.self_intersections = false;
  EXPECT_EQ(check_part(ps->parts[0], no_si).self_intersections, 0u);
  EXPECT_GT(check_overlap(*ps, 27, {}).intersecting_pairs, 0u);
}

TEST(VerifyTest, OverlappingPartsAreCaught) {
  Scene s = halves();
  const double volume = s.g.volume();
  EXPECT_TRUE(check_overlap(s.ps, volume).ok());

  // A copy of part 0, shifted by half a cube into part 1: valid alone, overlapping.
  PartSet over = s.ps;
  Part copy = over.parts[0];
  copy.index = 2;
  copy.region = 2;
  for (uint32_t& gv : copy.global_vertex) {
    Vec3 p = over.positions[gv];
    p[0] += 0.5;
    p[1] += 0.1;
    over.positions.push_back(p);
    gv = static_cast<uint32_t>(over.positions.size() - 1);
  }
  for (size_t i = 0; i < copy.global_vertex.size(); ++i)
    copy.mesh.positions[i] = over.positions[copy.global_vertex[i]];
  std::fill(copy.face_neighbor.begin(), copy.face_neighbor.end(), -1);
  expect_only_failing(check_part(copy), {});
  over.parts.push_back(copy);
  OverlapCheck oc = check_overlap(over, volume);
  EXPECT_FALSE(oc.ok());
  EXPECT_GT(oc.intersecting_pairs, 0u);
  EXPECT_GT(oc.relative_volume_error, 0.1);
  EXPECT_TRUE(oc.first_parts.first == 2 || oc.first_parts.second == 2) << oc.message;

  // A part strictly inside another: no face meets another, the volume sum catches it.
  PartSet nested = s.ps;
  Part inner = nested.parts[0];
  inner.index = 2;
  for (uint32_t& gv : inner.global_vertex) {
    Vec3 p = nested.positions[gv];
    for (int k = 0; k < 3; ++k) p[k] = 1.0 + 0.5 * (p[k] - 1.0);
    nested.positions.push_back(p);
    gv = static_cast<uint32_t>(nested.positions.size() - 1);
  }
  std::fill(inner.face_neighbor.begin(), inner.face_neighbor.end(), -1);
  nested.parts.push_back(inner);
  OverlapCheck on = check_overlap(nested, volume);
  EXPECT_EQ(on.intersecting_pairs, 0u) << on.message;
  EXPECT_FALSE(on.ok());
  EXPECT_GT(on.relative_volume_error, 1e-3);
}

TEST(VerifyTest, MovedInterfaceVerticesPassUntilTheyPierceANeighbour) {
  Scene s = halves();  // interface at x = 2, part 1 reaches x = 5
  std::set<uint32_t> iface;
  for (const Tri& t : s.ps.interfaces.at(0).triangles) iface.insert(t.begin(), t.end());
  uint32_t inner = 0;
  size_t interior = 0;
  std::vector<Vec3> bumped = s.ps.positions;
  for (uint32_t v : iface) {
    const Vec3& p = bumped[v];
    if (p[1] > 0.5 && p[1] < 4.3 && p[2] > 0.5 && p[2] < 4.9) {
      bumped[v][0] += 0.25 * std::sin(p[1]) * std::sin(p[2]);
      inner = v;
      ++interior;
    }
  }
  ASSERT_GT(interior, 4u);
  PartSet moved = s.ps;
  ASSERT_TRUE(update_positions(moved, bumped).ok());
  PartSetCheck ok = check_partset(moved, s.g.tets, s.g.input);
  EXPECT_TRUE(ok.ok()) << ok.message;
  EXPECT_TRUE(ok.overlap.ok()) << ok.overlap.message;

  // One vertex pushed through part 1 and out of the box.
  bumped[inner][0] = 7;
  ASSERT_TRUE(update_positions(moved, bumped).ok());
  OverlapCheck pierced = check_overlap(moved, s.g.volume());
  EXPECT_FALSE(pierced.ok());
  EXPECT_GT(pierced.intersecting_pairs, 0u);
  EXPECT_FALSE(check_partset(moved, s.g.tets, s.g.input).ok());
}

// check_partset reads each part's self-intersections off the union's test
// (verify.cpp PartSoups) where the part's faces are the union's exactly, and
// runs the part's own test otherwise: either way as check_part finds them.
TEST(VerifyTest, PartsetFindsEachPartsIntersectionsAsCheckPart) {
  Scene s = halves();
  std::set<uint32_t> iface;
  for (const Tri& t : s.ps.interfaces.at(0).triangles) iface.insert(t.begin(), t.end());
  const uint32_t inner = *std::next(iface.begin(), static_cast<long>(iface.size() / 2));
  std::vector<Vec3> bumped = s.ps.positions;
  bumped[inner][0] = 7;                  // through part 1 and out of the box: pairs in both parts
  bumped[*iface.begin()] = bumped[*std::next(iface.begin())];  // two corners made one: degenerate faces
  PartSet moved = s.ps;
  ASSERT_TRUE(update_positions(moved, bumped).ok());
  PartSet stale = moved;  // part 0's own copy of a vertex no longer the global one: its own test
  stale.parts[0].mesh.positions[0][2] += 0.01;
  for (const PartSet* set : {&s.ps, &moved, &stale})
    for (const size_t listed : {size_t{1}, size_t{1000}}) {
      VerifyOptions o;
      o.max_listed = listed;
      const PartSetCheck c = check_partset(*set, s.g.tets, s.g.input, o);
      ASSERT_EQ(c.parts.size(), set->parts.size());
      for (size_t i = 0; i < set->parts.size(); ++i) {
        const PartCheck own = check_part(set->parts[i], o);
        EXPECT_EQ(c.parts[i].self_intersections, own.self_intersections) << i << " " << own.message;
        EXPECT_EQ(c.parts[i].degenerate_faces, own.degenerate_faces) << i;
        EXPECT_EQ(c.parts[i].intersection_free, own.intersection_free) << i;
        EXPECT_EQ(c.parts[i].message, own.message) << i;
      }
    }
  const PartSetCheck c = check_partset(moved, s.g.tets, s.g.input);
  EXPECT_GT(c.parts[0].self_intersections + c.parts[1].self_intersections, 0u);
  EXPECT_GT(c.parts[0].degenerate_faces + c.parts[1].degenerate_faces, 0u);
}

TEST(VerifyTest, InterfacesMustCoincide) {
  Scene s = halves();
  // Part 1 gets its own copy of one interface vertex: same place, other index.
  Part& p1 = s.ps.parts[1];
  size_t local = p1.global_vertex.size();
  for (size_t f = 0; f < p1.face_neighbor.size() && local == p1.global_vertex.size(); ++f)
    if (p1.face_neighbor[f] >= 0)
      for (uint32_t v : p1.mesh.triangles[f]) {
        const Vec3& q = p1.mesh.positions[v];
        if (q[1] > 0.5 && q[1] < 4.3 && q[2] > 0.5 && q[2] < 4.9) local = v;  // not on the box
      }
  ASSERT_LT(local, p1.global_vertex.size());
  s.ps.positions.push_back(s.ps.positions[p1.global_vertex[local]]);
  p1.global_vertex[local] = static_cast<uint32_t>(s.ps.positions.size() - 1);
  expect_only_failing(check_part(p1), {});
  PartSetCheck c = check_partset(s.ps, s.g.tets, s.g.input);
  EXPECT_FALSE(c.ok());
  EXPECT_EQ(c.failed_parts, 0u);
  EXPECT_GT(c.interface_mismatches, 0u);
  EXPECT_NE(c.message.find("do not coincide"), std::string::npos) << c.message;

  // A wrong interface list alone.
  Scene t = halves();
  t.ps.interfaces[0].triangles.pop_back();
  PartSetCheck cl = check_partset(t.ps, t.g.tets, t.g.input);
  EXPECT_EQ(cl.interface_mismatches, 0u);
  EXPECT_EQ(cl.interface_list_mismatches, 1u);
  EXPECT_FALSE(cl.ok());
}

TEST(VerifyTest, CavitiesMustBeInside) {
  // A part made of a box and a second, inverted box: inside it is a cavity,
  // outside it is an inside-out piece.
  TetGrid g = test::make_tet_grid(4, 4, 4);
  Context ctx;
  auto whole = extract_parts(g.tets, std::vector<uint32_t>(g.tets.num_tets(), 0), {0}, ctx);
  ASSERT_TRUE(whole.ok());
  auto with_inverted_box = [&](Vec3 offset, double scale) {
    Part p = whole->parts[0];
    const Part& src = whole->parts[0];
    const uint32_t base = static_cast<uint32_t>(p.mesh.positions.size());
    for (const Vec3& q : src.mesh.positions)
      p.mesh.positions.push_back({offset[0] + scale * q[0], offset[1] + scale * q[1],
                                  offset[2] + scale * q[2]});
    for (size_t f = 0; f < src.mesh.num_faces(); ++f) {
      const Tri& t = src.mesh.triangles[f];
      p.mesh.triangles.push_back({base + t[0], base + t[2], base + t[1]});
      p.mesh.face_labels.push_back(0);
    }
    std::fill(p.mesh.face_labels.begin(), p.mesh.face_labels.end(), 0u);
    p.global_vertex.clear();
    return check_part(p);
  };
  PartCheck cavity = with_inverted_box({1, 1, 1}, 0.25);
  expect_only_failing(cavity, {});
  EXPECT_EQ(cavity.cavities, 1u);
  EXPECT_EQ(cavity.cavities_outside, 0u);
  EXPECT_NEAR(cavity.volume_mm3, 64 - 1, 1e-9);
  PartCheck outside = with_inverted_box({10, 0, 0}, 0.25);
  expect_only_failing(outside, {"outward"});
  EXPECT_EQ(outside.cavities_outside, 1u);
}

TEST(VerifyTest, MalformedInputsAreReportedNotCrashed) {
  Scene s = halves();
  PartSet bad = s.ps;
  bad.parts[0].mesh.triangles[0][1] = 1u << 30;
  PartCheck pc = check_part(bad.parts[0]);
  EXPECT_GT(pc.invalid, 0u);
  EXPECT_FALSE(pc.ok());
  EXPECT_NE(pc.message.find("out of range"), std::string::npos) << pc.message;
  EXPECT_FALSE(check_partset(bad, s.g.tets, s.g.input).ok());
  EXPECT_GT(check_overlap(bad, s.g.volume()).invalid, 0u);

  PartSet labels = s.ps;
  labels.parts[1].mesh.face_labels.pop_back();
  EXPECT_GT(check_part(labels.parts[1]).invalid, 0u);

  PartSet globals = s.ps;
  globals.parts[1].global_vertex[0] = 1u << 30;
  EXPECT_FALSE(check_partset(globals, s.g.tets, s.g.input).ok());
  EXPECT_FALSE(check_overlap(globals, s.g.volume()).ok());

  PartSetCheck empty = check_partset(PartSet{}, s.g.tets, s.g.input);
  EXPECT_FALSE(empty.ok());
  EXPECT_EQ(empty.conformance, 0);
  EXPECT_GT(empty.uncovered_input_faces, 0u);
  EXPECT_FALSE(check_part(Part{}).ok());
}

// ~100k union faces: the timings go to the test log.
TEST(VerifyTest, OverlapCheckOnAThousandParts) {
  TetGrid g = test::make_tet_grid(40, 40, 40);
  std::vector<uint32_t> region(g.tets.num_tets());
  for (size_t t = 0; t < region.size(); ++t) {
    const auto& c = g.tet_cube[t];
    region[t] = static_cast<uint32_t>(c[0] / 4 + 10 * (c[1] / 4) + 100 * (c[2] / 4));
  }
  std::vector<uint32_t> labels(1000);
  for (uint32_t i = 0; i < 1000; ++i) labels[i] = i % 7;
  test::use_fine_input(g, [&](size_t t) { return labels[region[t]]; });
  Context ctx;
  auto ps = extract_parts(g.tets, region, labels, ctx);
  ASSERT_TRUE(ps.ok());
  ASSERT_EQ(ps->parts.size(), 1000u);
  auto t0 = std::chrono::steady_clock::now();
  OverlapCheck oc = check_overlap(*ps, g.volume());
  auto t1 = std::chrono::steady_clock::now();
  PartSetCheck c = check_partset(*ps, g.tets, g.input);
  auto t2 = std::chrono::steady_clock::now();
  auto ms = [](auto a, auto b) { return std::chrono::duration<double, std::milli>(b - a).count(); };
  std::printf("[ timing ] %zu union faces: check_overlap %.0f ms, check_partset %.0f ms\n",
              oc.union_faces, ms(t0, t1), ms(t1, t2));
  ::testing::Test::RecordProperty("check_overlap_ms", static_cast<int>(ms(t0, t1)));
  EXPECT_GT(oc.union_faces, 90'000u);
  EXPECT_TRUE(oc.ok()) << oc.message;
  EXPECT_TRUE(c.ok()) << c.message;
  EXPECT_EQ(ps->interfaces.size(), 3u * 10 * 10 * 9);
}

}  // namespace
}  // namespace volseg
