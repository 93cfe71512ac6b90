#include "volseg/regions.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <map>
#include <set>
#include <utility>

#include "volseg/fixtures.h"

namespace volseg {
namespace {

using Edge = std::pair<uint32_t, uint32_t>;

// Directed edge -> face, straight from the triangles (independent of the
// implementation's adjacency).
std::map<Edge, uint32_t> directed_edges(const TriMesh& m) {
  std::map<Edge, uint32_t> e;
  for (uint32_t f = 0; f < m.num_faces(); ++f)
    for (int k = 0; k < 3; ++k) e[{m.triangles[f][k], m.triangles[f][(k + 1) % 3]}] = f;
  return e;
}

// Properties every result must have, checked from first principles.
void expect_valid_regions(const TriMesh& m, const Regions& r) {
  ASSERT_EQ(r.face_region.size(), m.num_faces());
  const auto edges = directed_edges(m);
  // Faces partitioned; region lists match face_region; labels constant.
  std::vector<int> seen(m.num_faces(), 0);
  double area_sum = 0;
  for (size_t i = 0; i < r.regions.size(); ++i) {
    const Region& reg = r.regions[i];
    EXPECT_EQ(reg.id, i);
    EXPECT_TRUE(std::is_sorted(reg.faces.begin(), reg.faces.end()));
    double area = 0;
    for (uint32_t f : reg.faces) {
      ++seen[f];
      EXPECT_EQ(r.face_region[f], reg.id);
      EXPECT_EQ(m.face_labels[f], reg.label);
      area += triangle_area(m, f);
    }
    EXPECT_NEAR(reg.area, area, 1e-9 * (1 + area));
    area_sum += reg.area;
    // Edge-connected: BFS from the first face over same-region neighbours.
    std::set<uint32_t> reached{reg.faces.front()};
    std::vector<uint32_t> stack{reg.faces.front()};
    while (!stack.empty()) {
      uint32_t f = stack.back();
      stack.pop_back();
      for (int k = 0; k < 3; ++k) {
        auto it = edges.find({m.triangles[f][(k + 1) % 3], m.triangles[f][k]});
        if (it != edges.end() && r.face_region[it->second] == reg.id && reached.insert(it->second).second)
          stack.push_back(it->second);
      }
    }
    EXPECT_EQ(reached.size(), reg.faces.size()) << "region " << i << " is not edge-connected";
  }
  for (size_t f = 0; f < m.num_faces(); ++f) EXPECT_EQ(seen[f], 1) << "face " << f;
  EXPECT_NEAR(area_sum, surface_area(m), 1e-9 * area_sum);
  // Maximal: neighbouring faces with one label are in one region.
  for (const auto& [e, f] : edges) {
    auto it = edges.find({e.second, e.first});
    if (it == edges.end()) continue;
    if (m.face_labels[f] == m.face_labels[it->second]) {
      EXPECT_EQ(r.face_region[f], r.face_region[it->second]);
    }
  }
  // Loops: closed chains of the region's own directed edges whose opposite face
  // is another region's, covering every such half-edge exactly once.
  std::map<Edge, int> loop_edges;
  for (const Region& reg : r.regions) {
    for (const auto& loop : reg.loops) {
      ASSERT_GE(loop.size(), 3u);
      for (size_t k = 0; k < loop.size(); ++k) {
        Edge e{loop[k], loop[(k + 1) % loop.size()]};
        auto it = edges.find(e);
        ASSERT_NE(it, edges.end()) << "loop edge is not a face edge";
        EXPECT_EQ(r.face_region[it->second], reg.id) << "loop edge not on the region's own face";
        auto op = edges.find({e.second, e.first});
        ASSERT_NE(op, edges.end());
        EXPECT_NE(r.face_region[op->second], reg.id) << "loop edge inside the region";
        ++loop_edges[e];
      }
    }
  }
  size_t boundary_half_edges = 0;
  for (const auto& [e, f] : edges) {
    auto op = edges.find({e.second, e.first});
    if (op != edges.end() && r.face_region[op->second] != r.face_region[f]) {
      ++boundary_half_edges;
      EXPECT_EQ(loop_edges[e], 1);
    }
  }
  EXPECT_EQ(loop_edges.size(), boundary_half_edges);
}

// True when b is a traversed backwards, from any starting vertex.
bool reversed_cycle(const std::vector<uint32_t>& a, std::vector<uint32_t> b) {
  if (a.size() != b.size() || a.empty()) return false;
  std::reverse(b.begin(), b.end());
  for (size_t s = 0; s < b.size(); ++s) {
    std::rotate(b.begin(), b.begin() + 1, b.end());
    if (a == b) return true;
  }
  return false;
}

std::vector<size_t> loop_counts(const Regions& r) {
  std::vector<size_t> c;
  for (const Region& reg : r.regions) c.push_back(reg.loops.size());
  return c;
}

TEST(Regions, SphereWithCapHasTwoRegionsSharingOneLoop) {
  auto m = fixtures::sphere_with_cap(25, 4, 10);
  auto r = find_regions(m.mesh);
  ASSERT_TRUE(r.ok()) << r.error().to_string();
  expect_valid_regions(m.mesh, *r);
  ASSERT_EQ(r->regions.size(), 2u);
  EXPECT_EQ(loop_counts(*r), (std::vector<size_t>{1, 1}));
  // Both sides see the same cycle, traversed in opposite directions.
  auto a = r->regions[0].loops[0], b = r->regions[1].loops[0];
  ASSERT_EQ(a.size(), b.size());
  EXPECT_EQ(std::set<uint32_t>(a.begin(), a.end()), std::set<uint32_t>(b.begin(), b.end()));
  EXPECT_TRUE(reversed_cycle(a, b));
  for (uint32_t v : a) EXPECT_NEAR(m.mesh.positions[v][2], 10.0, 1.5);
  const Region& cap = r->regions[0].label == 1 ? r->regions[0] : r->regions[1];
  EXPECT_EQ(cap.label, 1u);
  // Spherical cap area 2πRh with h = 15, a little less on the inscribed mesh.
  EXPECT_NEAR(cap.area / (2 * 3.141592653589793 * 25 * 15), 1.0, 0.05);
}

TEST(Regions, CubeHasSixSquareLoops) {
  auto m = fixtures::cube_six_colors(20, 4);
  auto r = find_regions(m.mesh);
  ASSERT_TRUE(r.ok()) << r.error().to_string();
  expect_valid_regions(m.mesh, *r);
  ASSERT_EQ(r->regions.size(), 6u);
  for (const Region& reg : r->regions) {
    ASSERT_EQ(reg.loops.size(), 1u);
    EXPECT_EQ(reg.loops[0].size(), 16u);  // 4 sides of 4 edges
    EXPECT_NEAR(reg.area, 400.0, 1e-9);
  }
}

TEST(Regions, TorusBandsSplitTheBodyInTwo) {
  // The two bands cut the label-0 tube into two patches: four regions, each
  // a tube segment bounded by two meridian circles of nv vertices.
  auto m = fixtures::torus_two_bands(20, 7, 96, 32, 0.7);
  auto r = find_regions(m.mesh);
  ASSERT_TRUE(r.ok()) << r.error().to_string();
  expect_valid_regions(m.mesh, *r);
  ASSERT_EQ(r->regions.size(), 4u);
  std::multiset<uint32_t> labels;
  for (const Region& reg : r->regions) {
    labels.insert(reg.label);
    ASSERT_EQ(reg.loops.size(), 2u);
    for (const auto& loop : reg.loops) EXPECT_EQ(loop.size(), 32u);
  }
  EXPECT_EQ(labels, (std::multiset<uint32_t>{0, 0, 1, 2}));
}

TEST(Regions, DumbbellRingSeparatesTwoBodyPatches) {
  auto m = fixtures::dumbbell_with_ring();
  auto r = find_regions(m.mesh);
  ASSERT_TRUE(r.ok()) << r.error().to_string();
  expect_valid_regions(m.mesh, *r);
  ASSERT_EQ(r->regions.size(), 3u);
  for (const Region& reg : r->regions) EXPECT_EQ(reg.loops.size(), reg.label == 1 ? 2u : 1u);
}

TEST(Regions, SingleLabelMeshIsOneRegionWithoutLoops) {
  auto m = fixtures::sphere_with_cap(10, 2, 100);  // nothing above z = 100
  auto r = find_regions(m.mesh);
  ASSERT_TRUE(r.ok());
  expect_valid_regions(m.mesh, *r);
  ASSERT_EQ(r->regions.size(), 1u);
  EXPECT_TRUE(r->regions[0].loops.empty());
}

TEST(Regions, LoopsStayApartAtAVertexWhereARegionTouchesItself) {
  // On the +z face of a 4x4 cube grid, paint a ring of cells around cell (1,2)
  // that closes on itself at grid vertex (2,2): cells (1,1) and (2,2) meet
  // only there. The painted region has an outer loop and a 4-vertex hole loop,
  // both through that vertex.
  auto m = fixtures::cube_six_colors(4, 4);  // grid step 1, coordinates -2..2
  const std::set<std::pair<int, int>> ring{{1, 1}, {0, 1}, {0, 2}, {0, 3}, {1, 3}, {2, 3}, {2, 2}};
  for (size_t f = 0; f < m.mesh.num_faces(); ++f) {
    if (m.mesh.face_labels[f] != 5) continue;  // +z face
    Vec3 c{0, 0, 0};
    for (uint32_t v : m.mesh.triangles[f])
      for (int k = 0; k < 3; ++k) c[k] += m.mesh.positions[v][k] / 3;
    std::pair<int, int> cell{static_cast<int>(std::floor(c[0] + 2)), static_cast<int>(std::floor(c[1] + 2))};
    if (ring.count(cell)) m.mesh.face_labels[f] = 7;
  }
  auto r = find_regions(m.mesh);
  ASSERT_TRUE(r.ok()) << r.error().to_string();
  expect_valid_regions(m.mesh, *r);
  ASSERT_EQ(r->regions.size(), 8u);  // 6 sides (+z in two pieces: outside and hole) + ring
  const Region* painted = nullptr;
  for (const Region& reg : r->regions)
    if (reg.label == 7) painted = &reg;
  ASSERT_NE(painted, nullptr);
  ASSERT_EQ(painted->loops.size(), 2u);
  auto shorter = std::min_element(painted->loops.begin(), painted->loops.end(),
                                  [](const auto& a, const auto& b) { return a.size() < b.size(); });
  ASSERT_EQ(shorter->size(), 4u);
  std::set<std::pair<double, double>> corners;
  for (uint32_t v : *shorter) corners.insert({m.mesh.positions[v][0], m.mesh.positions[v][1]});
  EXPECT_EQ(corners, (std::set<std::pair<double, double>>{{-1, 0}, {0, 0}, {0, 1}, {-1, 1}}));
  // The hole's own loop is the same cycle, reversed.
  const Region* hole = nullptr;
  for (const Region& reg : r->regions)
    if (reg.label == 5 && reg.faces.size() == 2) hole = &reg;
  ASSERT_NE(hole, nullptr);
  ASSERT_EQ(hole->loops.size(), 1u);
  EXPECT_TRUE(reversed_cycle(*shorter, hole->loops[0]));
  // The pinch vertex (x, y) = (0, 0) lies on both loops.
  for (const auto& loop : painted->loops) {
    bool has = std::any_of(loop.begin(), loop.end(), [&](uint32_t v) {
      return m.mesh.positions[v][0] == 0 && m.mesh.positions[v][1] == 0 && m.mesh.positions[v][2] == 2;
    });
    EXPECT_TRUE(has);
  }
}

TEST(Regions, RejectsBadInput) {
  TriMesh empty;
  EXPECT_EQ(find_regions(empty).error().code, ErrorCode::kNoFaces);
  auto m = fixtures::cube_six_colors(20, 2);
  m.mesh.triangles[3][1] = 100000;
  EXPECT_EQ(find_regions(m.mesh).error().code, ErrorCode::kIndexOutOfRange);
  auto n = fixtures::cube_six_colors(20, 2);
  n.mesh.face_labels.pop_back();
  EXPECT_EQ(find_regions(n.mesh).error().code, ErrorCode::kParseError);
}

}  // namespace
}  // namespace volseg
