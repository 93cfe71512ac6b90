#include "volseg/parts.h"

#include <gtest/gtest.h>
#include <tbb/global_control.h>

#include <chrono>
#include <cstdio>
#include <cmath>
#include <map>
#include <set>

#include "test_support.h"
#include "tet_grid.h"
#include "volseg/discretize.h"
#include "volseg/fixtures.h"
#include "volseg/verify.h"

namespace volseg {
namespace {

using test::TetGrid;

double rel(double a, double b) { return std::fabs(a - b) / std::fabs(b); }

double tets_volume(const TetGrid& g, const std::vector<uint32_t>& region, uint32_t r) {
  double v = 0;
  for (size_t t = 0; t < region.size(); ++t)
    if (region[t] == r) v += tet_volume(g.tets, t);
  return v;
}

Tri global_tri(const Part& p, size_t f) {
  const Tri& t = p.mesh.triangles[f];
  return {p.global_vertex[t[0]], p.global_vertex[t[1]], p.global_vertex[t[2]]};
}

std::set<std::array<uint32_t, 3>> rotations_of(const Tri& t) {
  return {{t[0], t[1], t[2]}, {t[1], t[2], t[0]}, {t[2], t[0], t[1]}};
}

// The properties every part set must have, checked here without verify.h.
void expect_valid_parts(const TetGrid& g, const std::vector<uint32_t>& region,
                        const std::vector<uint32_t>& region_label, const PartSet& ps) {
  // One part per used region, in region order.
  std::set<uint32_t> used(region.begin(), region.end());
  ASSERT_EQ(ps.parts.size(), used.size());
  auto it = used.begin();
  for (size_t i = 0; i < ps.parts.size(); ++i, ++it) {
    const Part& p = ps.parts[i];
    EXPECT_EQ(p.index, i);
    EXPECT_EQ(p.region, *it);
    EXPECT_EQ(p.label, region_label[p.region]);
  }
  EXPECT_EQ(ps.positions, g.tets.positions);

  double sum = 0;
  for (const Part& p : ps.parts) {
    SCOPED_TRACE("part " + std::to_string(p.index));
    const size_t nf = p.mesh.num_faces();
    ASSERT_EQ(p.mesh.face_labels.size(), nf);
    ASSERT_EQ(p.face_neighbor.size(), nf);
    ASSERT_EQ(p.face_input.size(), nf);
    ASSERT_EQ(p.face_tet.size(), nf);
    ASSERT_EQ(p.global_vertex.size(), p.mesh.num_vertices());
    for (size_t v = 0; v < p.global_vertex.size(); ++v)
      EXPECT_EQ(p.mesh.positions[v], g.tets.positions[p.global_vertex[v]]);
    std::set<uint32_t> distinct(p.global_vertex.begin(), p.global_vertex.end());
    EXPECT_EQ(distinct.size(), p.global_vertex.size()) << "a global vertex appears twice";

    EXPECT_TRUE(test::topology(p.mesh).closed_manifold_oriented());
    // The surface volume equals the volume of the region's tets.
    double tv = tets_volume(g, region, p.region);
    EXPECT_LT(rel(p.volume_mm3, tv), 1e-9) << p.volume_mm3 << " vs " << tv;
    EXPECT_LT(rel(signed_volume(p.mesh), tv), 1e-9);
    sum += p.volume_mm3;

    double outer = 0, inner = 0;
    for (size_t f = 0; f < nf; ++f) {
      const uint32_t t = p.face_tet[f];
      ASSERT_LT(t, region.size());
      EXPECT_EQ(region[t], p.region) << "face " << f << " owned by a tet of another region";
      // The face is a face of its tet, and lies between the part and the outside/neighbour.
      bool found = false;
      for (int k = 0; k < 4 && !found; ++k) {
        Tri tf{g.tets.tets[t][kTetFace[k][0]], g.tets.tets[t][kTetFace[k][1]],
               g.tets.tets[t][kTetFace[k][2]]};
        if (!rotations_of(tf).count(global_tri(p, f))) continue;
        found = true;
        int32_t n = g.tets.neighbors[t][k];
        if (p.face_neighbor[f] < 0) {
          EXPECT_EQ(n, -1);
          EXPECT_NE(p.face_input[f], kNoInputFace);
          EXPECT_EQ(p.mesh.face_labels[f], g.input.face_labels[p.face_input[f]]);
        } else {
          ASSERT_GE(n, 0);
          EXPECT_EQ(ps.parts[p.face_neighbor[f]].region, region[n]);
          EXPECT_EQ(p.face_input[f], kNoInputFace);
          EXPECT_EQ(p.mesh.face_labels[f], p.label);
        }
      }
      EXPECT_TRUE(found) << "face " << f << " is not a face of tet " << t << " in its orientation";
      (p.face_neighbor[f] < 0 ? outer : inner) += triangle_area(p.mesh, f);
    }
    EXPECT_NEAR(p.outer_area_mm2, outer, 1e-9 * (outer + 1));
    EXPECT_NEAR(p.interface_area_mm2, inner, 1e-9 * (inner + 1));
  }
  EXPECT_LT(rel(sum, total_volume(g.tets)), 1e-9);
  EXPECT_LT(rel(sum, g.volume()), 1e-9);

  // Interfaces: sorted pairs, each triangle a face of part a towards b and,
  // reversed, of part b towards a.
  std::map<std::pair<uint32_t, uint32_t>, size_t> faces_towards;
  for (const Part& p : ps.parts)
    for (size_t f = 0; f < p.mesh.num_faces(); ++f)
      if (p.face_neighbor[f] >= 0) faces_towards[{p.index, p.face_neighbor[f]}]++;
  size_t listed = 0;
  for (size_t i = 0; i < ps.interfaces.size(); ++i) {
    const Interface& in = ps.interfaces[i];
    EXPECT_LT(in.a, in.b);
    if (i > 0) {
      EXPECT_LT(std::make_pair(ps.interfaces[i - 1].a, ps.interfaces[i - 1].b),
                std::make_pair(in.a, in.b));
    }
    EXPECT_EQ(in.triangles.size(), (faces_towards[{in.a, in.b}]));
    EXPECT_EQ(in.triangles.size(), (faces_towards[{in.b, in.a}]));
    std::set<std::array<uint32_t, 3>> in_a, in_b;
    for (size_t f = 0; f < ps.parts[in.a].mesh.num_faces(); ++f)
      if (ps.parts[in.a].face_neighbor[f] == static_cast<int32_t>(in.b))
        for (const auto& r : rotations_of(global_tri(ps.parts[in.a], f))) in_a.insert(r);
    for (size_t f = 0; f < ps.parts[in.b].mesh.num_faces(); ++f)
      if (ps.parts[in.b].face_neighbor[f] == static_cast<int32_t>(in.a))
        for (const auto& r : rotations_of(global_tri(ps.parts[in.b], f))) in_b.insert(r);
    double area = 0;
    for (const Tri& t : in.triangles) {
      EXPECT_TRUE(in_a.count(t));
      EXPECT_TRUE(in_b.count({t[0], t[2], t[1]})) << "not reversed in part b";
      TriMesh one{ps.positions, {t}, {0}};
      area += triangle_area(one, 0);
    }
    EXPECT_NEAR(in.area_mm2, area, 1e-9 * (area + 1));
    listed += 2 * in.triangles.size();
  }
  size_t interface_faces = 0;
  for (const auto& [pair, n] : faces_towards) interface_faces += n;
  EXPECT_EQ(listed, interface_faces) << "an interface face is missing from PartSet::interfaces";
}

struct Case {
  TetGrid g;
  std::vector<uint32_t> region, region_label;
};

Case make_case(int n, const std::function<uint32_t(const Vec3&)>& rule,
               std::vector<uint32_t> region_label) {
  Case c{test::make_tet_grid(n, n + 1, n + 2, {1.0, 0.7, 1.3}, {-3, 2, 0.5}), {}, {}};
  c.region = test::regions_by_cube(c.g, rule);
  c.region_label = std::move(region_label);
  test::use_fine_input(c.g, [&](size_t t) { return c.region_label[c.region[t]]; });
  return c;
}

TEST(PartsTest, HalvesByAnObliquePlane) {
  Case c = make_case(6, [](const Vec3& p) { return p[0] + 0.4 * p[1] - 0.3 * p[2] < 0.5 ? 0u : 1u; },
                     {3, 7});
  Context ctx;
  auto ps = extract_parts(c.g.tets, c.region, c.region_label, ctx);
  ASSERT_TRUE(ps.ok()) << ps.error().to_string();
  expect_valid_parts(c.g, c.region, c.region_label, *ps);
  ASSERT_EQ(ps->interfaces.size(), 1u);
  EXPECT_GT(ps->interfaces[0].area_mm2, 0);
  EXPECT_NEAR(ps->parts[0].interface_area_mm2, ps->interfaces[0].area_mm2, 1e-9);
  EXPECT_NEAR(ps->parts[1].interface_area_mm2, ps->interfaces[0].area_mm2, 1e-9);
  EXPECT_NEAR(ps->parts[0].outer_area_mm2 + ps->parts[1].outer_area_mm2, c.g.area(), 1e-9);
}

TEST(PartsTest, BallInsideHasOnlyInterfaceFaces) {
  Case c = make_case(8, [](const Vec3& p) {
    double dx = p[0] - 1, dy = p[1] - 5.2, dz = p[2] - 6;
    return dx * dx + dy * dy + dz * dz < 2.5 * 2.5 ? 1u : 0u;
  }, {0, 1});
  Context ctx;
  auto ps = extract_parts(c.g.tets, c.region, c.region_label, ctx);
  ASSERT_TRUE(ps.ok()) << ps.error().to_string();
  expect_valid_parts(c.g, c.region, c.region_label, *ps);
  const Part& ball = ps->parts[1];
  EXPECT_EQ(ball.outer_area_mm2, 0);
  for (int32_t n : ball.face_neighbor) EXPECT_EQ(n, 0);
  EXPECT_NEAR(ps->parts[0].outer_area_mm2, c.g.area(), 1e-9);
  EXPECT_NEAR(ball.interface_area_mm2, ps->parts[0].interface_area_mm2, 1e-9);
  // The shell's surface: box plus cavity, the cavity facing into the ball.
  EXPECT_NEAR(ps->parts[0].volume_mm3 + ball.volume_mm3, c.g.volume(), 1e-9 * c.g.volume());
}

TEST(PartsTest, ThreeSlabsHaveTwoInterfaces) {
  Case c = make_case(5, [](const Vec3& p) { return p[2] < 3 ? 0u : (p[2] < 6 ? 1u : 2u); },
                     {0, 1, 0});
  Context ctx;
  auto ps = extract_parts(c.g.tets, c.region, c.region_label, ctx);
  ASSERT_TRUE(ps.ok()) << ps.error().to_string();
  expect_valid_parts(c.g, c.region, c.region_label, *ps);
  ASSERT_EQ(ps->interfaces.size(), 2u);
  EXPECT_EQ(ps->interfaces[0].a, 0u);
  EXPECT_EQ(ps->interfaces[0].b, 1u);
  EXPECT_EQ(ps->interfaces[1].a, 1u);
  EXPECT_EQ(ps->interfaces[1].b, 2u);
  const Vec3 L = c.g.size();
  for (const Interface& in : ps->interfaces) EXPECT_NEAR(in.area_mm2, L[0] * L[1], 1e-9);
  // Interface triangles face out of part a: +z for the lower slab.
  for (const Tri& t : ps->interfaces[0].triangles) {
    const Vec3 &a = ps->positions[t[0]], &b = ps->positions[t[1]], &d = ps->positions[t[2]];
    double nz = (b[0] - a[0]) * (d[1] - a[1]) - (b[1] - a[1]) * (d[0] - a[0]);
    EXPECT_GT(nz, 0);
  }
}

TEST(PartsTest, RegionIdsWithGapsAndOneRegion) {
  TetGrid g = test::make_tet_grid(3, 3, 3);
  std::vector<uint32_t> region = test::regions_by(g, [](const Vec3& p) { return p[0] < 1.5 ? 5u : 2u; });
  std::vector<uint32_t> labels{9, 9, 4, 9, 9, 1, 9};
  test::use_fine_input(g, [&](size_t t) { return labels[region[t]]; });
  Context ctx;
  auto ps = extract_parts(g.tets, region, labels, ctx);
  ASSERT_TRUE(ps.ok()) << ps.error().to_string();
  expect_valid_parts(g, region, labels, *ps);
  EXPECT_EQ(ps->parts[0].region, 2u);
  EXPECT_EQ(ps->parts[0].label, 4u);
  EXPECT_EQ(ps->parts[1].region, 5u);

  // The whole box as one part: no interfaces, the box's surface.
  std::vector<uint32_t> one(g.tets.num_tets(), 0);
  test::use_fine_input(g, [](size_t) { return 0u; });
  auto whole = extract_parts(g.tets, one, {0}, ctx);
  ASSERT_TRUE(whole.ok());
  ASSERT_EQ(whole->parts.size(), 1u);
  EXPECT_TRUE(whole->interfaces.empty());
  EXPECT_EQ(whole->parts[0].mesh.num_faces(), g.tets.boundary.size());
  EXPECT_NEAR(whole->parts[0].volume_mm3, 27, 1e-9);
}

// The input check runs over the tets in parallel; the error names the first
// bad tet, as a scan in tet order would, on one thread and on all.
TEST(PartsTest, BadTetsNameTheFirstOneOnAnyThreadCount) {
  TetGrid g = test::make_tet_grid(40, 40, 20);  // 192k tets: many blocks
  const size_t nt = g.tets.num_tets();
  ASSERT_GT(nt, 100'000u);
  std::vector<uint32_t> region(nt, 0);
  region[nt - 10] = 7;  // a region past region_label
  region[70'001] = 7;
  g.tets.neighbors[150'000][2] = static_cast<int32_t>(nt);  // a neighbour out of range
  for (int threads : {1, 2}) {
    tbb::global_control limit(tbb::global_control::max_allowed_parallelism, threads);
    Context ctx;
    auto ps = extract_parts(g.tets, region, {0}, ctx);
    ASSERT_FALSE(ps.ok());
    EXPECT_NE(ps.error().message.find("tet 70001 has region 7"), std::string::npos) << ps.error().message;
  }
  region.assign(nt, 0);
  Context ctx;
  auto ps = extract_parts(g.tets, region, {0}, ctx);
  ASSERT_FALSE(ps.ok());
  EXPECT_NE(ps.error().message.find("tet 150000"), std::string::npos) << ps.error().message;
}

TEST(PartsTest, CoarseInputFacesAreNamed) {
  TetGrid g = test::make_tet_grid(4, 4, 4, {1, 2, 3});
  std::vector<uint32_t> region = test::regions_by(g, [](const Vec3& p) { return p[1] < 4 ? 0u : 1u; });
  Context ctx;
  auto ps = extract_parts(g.tets, region, {2, 3}, ctx);
  ASSERT_TRUE(ps.ok());
  // Each outer face lies in the input triangle it names (same plane, inside).
  for (const Part& p : ps->parts)
    for (size_t f = 0; f < p.mesh.num_faces(); ++f) {
      if (p.face_neighbor[f] >= 0) continue;
      ASSERT_LT(p.face_input[f], g.input.num_faces());
      const Tri& it = g.input.triangles[p.face_input[f]];
      Vec3 c{0, 0, 0};
      for (uint32_t v : p.mesh.triangles[f])
        for (int k = 0; k < 3; ++k) c[k] += p.mesh.positions[v][k] / 3;
      // Barycentric area test: the three sub-triangles' areas add up to the input's.
      TriMesh m{{g.input.positions[it[0]], g.input.positions[it[1]], g.input.positions[it[2]], c},
                {{0, 1, 2}, {3, 1, 2}, {0, 3, 2}, {0, 1, 3}}, {0, 0, 0, 0}};
      EXPECT_NEAR(triangle_area(m, 1) + triangle_area(m, 2) + triangle_area(m, 3),
                  triangle_area(m, 0), 1e-9)
          << "outer face " << f << " of part " << p.index << " is outside its input face";
      EXPECT_EQ(p.mesh.face_labels[f], g.input.face_labels[p.face_input[f]]);
    }
}

TEST(PartsTest, BadInputIsAnErrorNotACrash) {
  TetGrid g = test::make_tet_grid(2, 2, 2);
  std::vector<uint32_t> region(g.tets.num_tets(), 0);
  Context ctx;
  auto short_region = extract_parts(g.tets, std::vector<uint32_t>(3, 0), {0}, ctx);
  ASSERT_FALSE(short_region.ok());
  EXPECT_EQ(short_region.error().code, ErrorCode::kInvalidOption);

  auto no_label = extract_parts(g.tets, region, {}, ctx);
  ASSERT_FALSE(no_label.ok());
  EXPECT_EQ(no_label.error().code, ErrorCode::kInvalidOption);
  EXPECT_NE(no_label.error().message.find("tet 0"), std::string::npos) << no_label.error().message;

  TetMesh open = g.tets;
  open.boundary.pop_back();
  auto missing = extract_parts(open, region, {0}, ctx);
  ASSERT_FALSE(missing.ok());
  EXPECT_EQ(missing.error().code, ErrorCode::kInternal);
  EXPECT_NE(missing.error().message.find("no boundary record"), std::string::npos)
      << missing.error().message;

  // Two records for one face; and two for one tet's two faces is fine.
  TetMesh twice = g.tets;
  twice.boundary.push_back(twice.boundary[3]);
  auto doubled = extract_parts(twice, region, {0}, ctx);
  ASSERT_FALSE(doubled.ok());
  EXPECT_EQ(doubled.error().code, ErrorCode::kInternal);
  EXPECT_NE(doubled.error().message.find("boundary faces 3 and " +
                                         std::to_string(twice.boundary.size() - 1) + " are both"),
            std::string::npos)
      << doubled.error().message;
  bool two_faces = false;
  for (size_t i = 0; i < g.tets.boundary.size() && !two_faces; ++i)
    for (size_t j = i + 1; j < g.tets.boundary.size(); ++j)
      two_faces = two_faces || g.tets.boundary[i].tet == g.tets.boundary[j].tet;
  EXPECT_TRUE(two_faces) << "the grid has a tet with two outer faces";
  EXPECT_TRUE(extract_parts(g.tets, region, {0}, ctx).ok());

  TetMesh one_sided = g.tets;
  const auto last = static_cast<int32_t>(one_sided.num_tets() - 1);
  for (int32_t n : one_sided.neighbors[last]) ASSERT_NE(n, 0);
  for (auto& n : one_sided.neighbors[0])
    if (n >= 0) {
      n = last;  // tet `last` does not list tet 0 back
      break;
    }
  auto not_mutual = extract_parts(one_sided, region, {0}, ctx);
  ASSERT_FALSE(not_mutual.ok());
  EXPECT_EQ(not_mutual.error().code, ErrorCode::kInternal);

  TetMesh wrong_face = g.tets;  // mutual, but the tets share no face
  for (auto& n : wrong_face.neighbors[0])
    if (n >= 0) {
      n = last;
      break;
    }
  wrong_face.neighbors[last][0] = 0;
  auto no_shared_face = extract_parts(wrong_face, region, {0}, ctx);
  ASSERT_FALSE(no_shared_face.ok());
  EXPECT_EQ(no_shared_face.error().code, ErrorCode::kInternal);
  EXPECT_NE(no_shared_face.error().message.find("does not contain"), std::string::npos)
      << no_shared_face.error().message;

  TetMesh bad_vertex = g.tets;
  bad_vertex.tets[4][2] = 100000;
  auto out_of_range = extract_parts(bad_vertex, region, {0}, ctx);
  ASSERT_FALSE(out_of_range.ok());
  EXPECT_EQ(out_of_range.error().code, ErrorCode::kInternal);

  TetMesh bad_neighbors = g.tets;
  bad_neighbors.neighbors.pop_back();
  EXPECT_FALSE(extract_parts(bad_neighbors, region, {0}, ctx).ok());

  Context cancelled;
  cancelled.cancel();
  auto c = extract_parts(g.tets, region, {0}, cancelled);
  ASSERT_FALSE(c.ok());
  EXPECT_EQ(c.error().code, ErrorCode::kCancelled);
}

TEST(PartsTest, UpdatePositionsMovesSharedVerticesOnBothSides) {
  Case c = make_case(4, [](const Vec3& p) { return p[0] < -1 ? 0u : 1u; }, {0, 1});
  Context ctx;
  auto ps = extract_parts(c.g.tets, c.region, c.region_label, ctx);
  ASSERT_TRUE(ps.ok());
  // Push interior interface vertices along +x by a bump: volume moves from part 1 to part 0.
  std::vector<Vec3> moved = ps->positions;
  std::set<uint32_t> iface;
  for (const Tri& t : ps->interfaces.at(0).triangles) iface.insert(t.begin(), t.end());
  size_t pushed = 0;
  for (uint32_t v : iface) {
    const Vec3& p = moved[v];
    bool interior = p[1] > 2.1 && p[1] < 2 + 5 * 0.7 - 0.1 && p[2] > 0.6 && p[2] < 0.5 + 6 * 1.3 - 0.1;
    if (interior) moved[v][0] += 0.3, ++pushed;
  }
  ASSERT_GT(pushed, 0u);
  double v0 = ps->parts[0].volume_mm3, v1 = ps->parts[1].volume_mm3;
  ASSERT_TRUE(update_positions(*ps, moved).ok());
  EXPECT_EQ(ps->positions, moved);
  for (const Part& p : ps->parts)
    for (size_t i = 0; i < p.global_vertex.size(); ++i)
      EXPECT_EQ(p.mesh.positions[i], moved[p.global_vertex[i]]);
  EXPECT_GT(ps->parts[0].volume_mm3, v0);
  EXPECT_LT(ps->parts[1].volume_mm3, v1);
  EXPECT_NEAR(ps->parts[0].volume_mm3 + ps->parts[1].volume_mm3, v0 + v1, 1e-9 * (v0 + v1));
  EXPECT_GT(ps->interfaces[0].area_mm2, c.g.size()[1] * c.g.size()[2]);

  auto wrong = update_positions(*ps, std::vector<Vec3>(3));
  EXPECT_FALSE(wrong.ok());
  EXPECT_EQ(wrong.error().code, ErrorCode::kInvalidOption);
  EXPECT_EQ(ps->positions, moved) << "a failed update must change nothing";
}

// update_positions measures again only what moved: the result must be that
// of measuring everything, whichever vertices moved.
TEST(PartsTest, UpdatePositionsMeasuresLikeAFreshExtraction) {
  Case c = make_case(4, [](const Vec3& p) { return p[0] < -1 ? 0u : (p[1] < 3 ? 1u : 2u); }, {0, 1, 2});
  Context ctx;
  auto ps = extract_parts(c.g.tets, c.region, c.region_label, ctx);
  ASSERT_TRUE(ps.ok());
  ASSERT_EQ(ps->parts.size(), 3u);
  auto expect_as_fresh = [&](const std::vector<Vec3>& positions) {
    TetMesh moved_mesh = c.g.tets;
    moved_mesh.positions = positions;
    auto fresh = extract_parts(moved_mesh, c.region, c.region_label, ctx);
    ASSERT_TRUE(fresh.ok());
    for (size_t i = 0; i < fresh->parts.size(); ++i) {
      EXPECT_NEAR(ps->parts[i].volume_mm3, fresh->parts[i].volume_mm3, 1e-12) << "part " << i;
      EXPECT_NEAR(ps->parts[i].outer_area_mm2, fresh->parts[i].outer_area_mm2, 1e-12) << "part " << i;
      EXPECT_NEAR(ps->parts[i].interface_area_mm2, fresh->parts[i].interface_area_mm2, 1e-12);
      EXPECT_EQ(ps->parts[i].mesh.positions, fresh->parts[i].mesh.positions);
    }
    for (size_t i = 0; i < fresh->interfaces.size(); ++i)
      EXPECT_NEAR(ps->interfaces[i].area_mm2, fresh->interfaces[i].area_mm2, 1e-12);
  };
  // One vertex of part 0's interface with part 1 only (away from part 2).
  std::vector<Vec3> moved = ps->positions;
  uint32_t pick = 0xFFFFFFFFu;
  for (const Interface& in : ps->interfaces)
    if (in.a == 0 && in.b == 1)
      for (const Tri& t : in.triangles)
        for (uint32_t v : t)
          if (moved[v][1] < 2.5 && moved[v][1] > 1.0 && moved[v][2] > 1 && moved[v][2] < 6) pick = v;
  ASSERT_NE(pick, 0xFFFFFFFFu);
  moved[pick][0] += 0.2;
  const double v2 = ps->parts[2].volume_mm3;
  ASSERT_TRUE(update_positions(*ps, moved).ok());
  expect_as_fresh(moved);
  EXPECT_EQ(ps->parts[2].volume_mm3, v2);
  // Back, and then nothing at all.
  ASSERT_TRUE(update_positions(*ps, c.g.tets.positions).ok());
  expect_as_fresh(c.g.tets.positions);
  ASSERT_TRUE(update_positions(*ps, c.g.tets.positions).ok());
  expect_as_fresh(c.g.tets.positions);
}

// 1M tets: extract_parts is linear; the timings go to the test log.
TEST(PartsTest, MillionTetGrid) {
  const int n = 55;  // 55³ · 6 = 998,250 tets
  auto t0 = std::chrono::steady_clock::now();
  TetGrid g = test::make_tet_grid(n, n, n);
  std::vector<uint32_t> region = test::regions_by_cube(g, [](const Vec3& p) {
    // A ball inside region 0, clear of the plane (where a combined rule could
    // leave two cubes of a region meeting along an edge only).
    double dx = p[0] - 20, dy = p[1] - 27.5, dz = p[2] - 27.5;
    if (dx * dx + dy * dy + dz * dz < 10.0 * 10.0) return 2u;
    return p[0] + 0.3 * p[1] < 45 ? 0u : 1u;
  });
  std::vector<uint32_t> labels{0, 1, 2};
  test::use_fine_input(g, [&](size_t t) { return labels[region[t]]; });
  auto t1 = std::chrono::steady_clock::now();
  Context ctx;
  auto ps = extract_parts(g.tets, region, labels, ctx);
  auto t2 = std::chrono::steady_clock::now();
  ASSERT_TRUE(ps.ok()) << ps.error().to_string();
  PartSetCheck check = check_partset(*ps, g.tets, g.input);
  auto t3 = std::chrono::steady_clock::now();
  auto ms = [](auto a, auto b) { return std::chrono::duration<double, std::milli>(b - a).count(); };
  size_t faces = 0;
  for (const Part& p : ps->parts) faces += p.mesh.num_faces();
  std::printf("[ timing ] %zu tets, %zu part faces: grid %.0f ms, extract_parts %.0f ms, "
              "check_partset %.0f ms\n",
              g.tets.num_tets(), faces, ms(t0, t1), ms(t1, t2), ms(t2, t3));
  ::testing::Test::RecordProperty("extract_parts_ms", static_cast<int>(ms(t1, t2)));
  ::testing::Test::RecordProperty("check_partset_ms", static_cast<int>(ms(t2, t3)));
  EXPECT_TRUE(check.ok()) << check.message;
  EXPECT_EQ(check.conformance, 1.0);
  ASSERT_EQ(ps->parts.size(), 3u);
  EXPECT_LT(rel(check.volume_sum_mm3, double(n) * n * n), 1e-9);
}


// Every geometric flag holds, and single_label unless `except_label`.
void expect_flags_except(const PartCheck& c, const std::string& except) {
  EXPECT_TRUE(c.closed) << c.message;
  EXPECT_TRUE(c.manifold_edges) << c.message;
  EXPECT_TRUE(c.manifold_vertices) << c.message;
  EXPECT_TRUE(c.oriented) << c.message;
  EXPECT_TRUE(c.outward) << c.message;
  EXPECT_TRUE(c.connected) << c.message;
  EXPECT_TRUE(c.intersection_free) << c.message;
  EXPECT_EQ(c.single_label, except != "single_label") << c.message;
}

// Regions grown from the input's label patches (edge-connected faces of one
// label): boundary tets take their face's patch, the others the patch of the
// nearest boundary tet by breadth-first search over shared faces. A stand-in
// for the partition stage: it conforms by construction but may leave
// non-manifold contacts between regions.
std::vector<uint32_t> grow_patches(const TetMesh& tm, const TriMesh& input,
                                   std::vector<uint32_t>& region_label) {
  std::map<std::pair<uint32_t, uint32_t>, std::vector<uint32_t>> edge_faces;
  for (uint32_t f = 0; f < input.num_faces(); ++f)
    for (int k = 0; k < 3; ++k) {
      uint32_t a = input.triangles[f][k], b = input.triangles[f][(k + 1) % 3];
      edge_faces[{std::min(a, b), std::max(a, b)}].push_back(f);
    }
  std::vector<uint32_t> patch(input.num_faces(), kNoLabel);
  region_label.clear();
  for (uint32_t s = 0; s < input.num_faces(); ++s) {
    if (patch[s] != kNoLabel) continue;
    const uint32_t id = static_cast<uint32_t>(region_label.size());
    region_label.push_back(input.face_labels[s]);
    std::vector<uint32_t> stack{s};
    patch[s] = id;
    while (!stack.empty()) {
      uint32_t f = stack.back();
      stack.pop_back();
      for (int k = 0; k < 3; ++k) {
        uint32_t a = input.triangles[f][k], b = input.triangles[f][(k + 1) % 3];
        for (uint32_t g : edge_faces[{std::min(a, b), std::max(a, b)}])
          if (patch[g] == kNoLabel && input.face_labels[g] == input.face_labels[f]) {
            patch[g] = id;
            stack.push_back(g);
          }
      }
    }
  }
  std::vector<uint32_t> region(tm.num_tets(), kNoLabel);
  std::vector<uint32_t> queue;
  for (const BoundaryFace& bf : tm.boundary)
    if (region[bf.tet] == kNoLabel) {
      region[bf.tet] = patch[bf.input_face];
      queue.push_back(bf.tet);
    }
  for (size_t i = 0; i < queue.size(); ++i)
    for (int32_t n : tm.neighbors[queue[i]])
      if (n >= 0 && region[n] == kNoLabel) {
        region[n] = region[queue[i]];
        queue.push_back(static_cast<uint32_t>(n));
      }
  return region;
}

class PartsFixtures : public ::testing::TestWithParam<int> {};

AttributedMesh fixture(int i) {
  switch (i) {
    case 0: return fixtures::sphere_with_cap(25, 3, 10);
    case 1: return fixtures::cube_six_colors(20, 4);
    case 2: return fixtures::torus_two_bands(20, 7, 48, 16, 0.7);
    default: return fixtures::dumbbell_with_ring(12, 5, 25, 6, 32, 80);
  }
}

TEST_P(PartsFixtures, TetrahedralizedFixturesGiveValidParts) {
  const AttributedMesh input = fixture(GetParam());
  DiscretizeOptions opt;
  opt.target_tets = 20'000;
  Context ctx;
  auto d = discretize(input.mesh, opt, ctx);
  ASSERT_TRUE(d.ok()) << d.error().to_string();
  const TetMesh& tm = d->tets;
  const double input_volume = signed_volume(input.mesh);

  // The whole solid as one part: its surface re-tiles the input exactly.
  auto one = extract_parts(tm, std::vector<uint32_t>(tm.num_tets(), 0), {0}, ctx);
  ASSERT_TRUE(one.ok()) << one.error().to_string();
  ASSERT_EQ(one->parts.size(), 1u);
  PartSetCheck c1 = check_partset(*one, tm, input.mesh);
  expect_flags_except(c1.parts[0], used_labels(input.mesh).size() > 1 ? "single_label" : "");
  EXPECT_LT(std::fabs(one->parts[0].volume_mm3 - input_volume) / input_volume, 1e-9);
  EXPECT_LT(c1.coverage_relative_error, 1e-9);
  EXPECT_EQ(c1.missing_boundary_faces + c1.extra_outer_faces, 0u);
  double label0 = 0;
  for (size_t f = 0; f < input.mesh.num_faces(); ++f)
    if (input.mesh.face_labels[f] == 0) label0 += triangle_area(input.mesh, f);
  EXPECT_NEAR(c1.conformance, label0 / surface_area(input.mesh), 1e-9);

  // Regions grown from the label patches: conforming by construction.
  std::vector<uint32_t> labels;
  std::vector<uint32_t> region = grow_patches(tm, input.mesh, labels);
  auto ps = extract_parts(tm, region, labels, ctx);
  ASSERT_TRUE(ps.ok()) << ps.error().to_string();
  EXPECT_EQ(ps->parts.size(), labels.size());
  PartSetCheck c = check_partset(*ps, tm, input.mesh);
  EXPECT_EQ(c.conformance, 1.0);
  EXPECT_LT(c.relative_volume_error, 1e-9);
  EXPECT_LT(std::fabs(c.volume_sum_mm3 - total_volume(tm)) / total_volume(tm), 1e-9);
  EXPECT_EQ(c.interface_mismatches, 0u);
  EXPECT_EQ(c.interface_list_mismatches, 0u);
  EXPECT_EQ(c.missing_boundary_faces + c.extra_outer_faces, 0u);
  EXPECT_EQ(c.overlap.intersecting_pairs, 0u) << c.overlap.message;
  size_t nonmanifold = 0;
  for (const PartCheck& pc : c.parts) {
    // Always true of a region's boundary; manifoldness depends on the partition.
    EXPECT_TRUE(pc.closed) << pc.message;
    EXPECT_TRUE(pc.oriented) << pc.message;
    EXPECT_TRUE(pc.outward) << pc.message;
    EXPECT_TRUE(pc.single_label) << pc.message;
    EXPECT_GT(pc.volume_mm3, 0);
    nonmanifold += pc.nonmanifold_edges + pc.nonmanifold_vertices;
  }
  std::printf("[ fixture ] %d: %zu tets, %zu parts, %zu non-manifold edges+vertices from the "
              "grown partition\n",
              GetParam(), tm.num_tets(), ps->parts.size(), nonmanifold);
}

INSTANTIATE_TEST_SUITE_P(Fixtures, PartsFixtures, ::testing::Range(0, 4));

}  // namespace
}  // namespace volseg
