#include "volseg/partition.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <fstream>
#include <functional>
#include <string>
#include <map>
#include <set>
#include <utility>

#include "test_support.h"
#include "volseg/io.h"
#include "volseg/discretize.h"
#include "volseg/fixtures.h"
#include "volseg/io.h"
#include "volseg/paint.h"
#include "volseg/parts.h"
#include "volseg/regions.h"
#include "volseg/validate.h"
#include "volseg/verify.h"
#include "detail/partition_cleanup.h"
#include "detail/rbf_proposal.h"

namespace volseg {
namespace {

using Key3 = std::array<uint32_t, 3>;
Key3 sorted(uint32_t a, uint32_t b, uint32_t c) {
  Key3 k{a, b, c};
  std::sort(k.begin(), k.end());
  return k;
}

// Boundary faces of a tet mesh matched to the input triangles by vertex
// index; labels from the input. Fails the test if a face has no match.
void attach_boundary(TetMesh& t, const TriMesh& surface) {
  build_neighbors(t);
  std::map<Key3, uint32_t> face_of;
  for (uint32_t f = 0; f < surface.num_faces(); ++f) {
    const Tri& tri = surface.triangles[f];
    face_of[sorted(tri[0], tri[1], tri[2])] = f;
  }
  t.tet_labels.assign(t.tets.size(), kNoLabel);
  t.boundary.clear();
  for (uint32_t i = 0; i < t.tets.size(); ++i) {
    for (uint8_t f = 0; f < 4; ++f) {
      if (t.neighbors[i][f] >= 0) continue;
      const auto& q = t.tets[i];
      auto it = face_of.find(sorted(q[kTetFace[f][0]], q[kTetFace[f][1]], q[kTetFace[f][2]]));
      ASSERT_NE(it, face_of.end()) << "open tet face without an input triangle";
      t.boundary.push_back({i, f, it->second, surface.face_labels[it->second]});
      t.tet_labels[i] = surface.face_labels[it->second];
    }
  }
}

// Stand-in for stage 1's split (paper Fig. 4), as discretize() does it: a
// tet whose boundary faces a, b carry different labels has the edge between
// the vertices opposite a and b bisected, with every tet around that edge, so
// the two faces end up in different tets. Children keep (halves of) their
// parent's boundary faces and so their input faces.
void split_multi_label_tets(TetMesh& t, const TriMesh& surface) {
  std::vector<std::array<int32_t, 4>> bface(t.tets.size(), {-1, -1, -1, -1});
  for (const BoundaryFace& b : t.boundary) bface[b.tet][b.local] = static_cast<int32_t>(b.input_face);
  auto label = [&](int32_t f) { return surface.face_labels[f]; };
  for (bool again = true; again;) {
    again = false;
    for (size_t i = 0; i < t.tets.size() && !again; ++i) {
      for (int a = 0; a < 4 && !again; ++a)
        for (int b = a + 1; b < 4 && !again; ++b) {
          if (bface[i][a] < 0 || bface[i][b] < 0 || label(bface[i][a]) == label(bface[i][b])) continue;
          const uint32_t p = t.tets[i][a], q = t.tets[i][b];
          const Vec3 &pa = t.positions[p], &pb = t.positions[q];
          t.positions.push_back({(pa[0] + pb[0]) / 2, (pa[1] + pb[1]) / 2, (pa[2] + pb[2]) / 2});
          const uint32_t m = static_cast<uint32_t>(t.positions.size() - 1);
          const size_t n = t.tets.size();
          for (size_t u = 0; u < n; ++u) {
            auto& tet = t.tets[u];
            const int ip = static_cast<int>(std::find(tet.begin(), tet.end(), p) - tet.begin());
            const int iq = static_cast<int>(std::find(tet.begin(), tet.end(), q) - tet.begin());
            if (ip == 4 || iq == 4) continue;
            auto keep_p = tet;
            auto fp = bface[u];
            keep_p[iq] = m;
            fp[ip] = -1;
            tet[ip] = m;
            bface[u][iq] = -1;
            t.tets.push_back(keep_p);
            bface.push_back(fp);
          }
          again = true;
        }
    }
  }
  build_neighbors(t);
  t.boundary.clear();
  t.tet_labels.assign(t.tets.size(), kNoLabel);
  for (uint32_t i = 0; i < t.tets.size(); ++i)
    for (uint8_t f = 0; f < 4; ++f) {
      ASSERT_EQ(t.neighbors[i][f] < 0, bface[i][f] >= 0) << "tet " << i << " face " << int(f);
      if (bface[i][f] < 0) continue;
      t.boundary.push_back({i, f, static_cast<uint32_t>(bface[i][f]), label(bface[i][f])});
      t.tet_labels[i] = label(bface[i][f]);
    }
}

// Freudenthal/Kuhn grid of the cube [-size/2, size/2]³, 6 tets per cell,
// matching fixtures::cube_six_colors(size, n) (whose quads are split along
// the (low, low)-(high, high) diagonal, as the Kuhn cells' faces are). The
// surface's vertices come first, in order.
TetMesh kuhn_box(const TriMesh& surface, double size, int n) {
  TetMesh t;
  t.positions = surface.positions;
  auto grid = [&](double x) { return static_cast<int>(std::lround((x + size / 2) / size * n)); };
  std::map<std::array<int, 3>, uint32_t> index;
  for (uint32_t v = 0; v < surface.num_vertices(); ++v) {
    const Vec3& p = surface.positions[v];
    index[{grid(p[0]), grid(p[1]), grid(p[2])}] = v;
  }
  auto vertex = [&](std::array<int, 3> g) {
    auto it = index.find(g);
    if (it != index.end()) return it->second;
    t.positions.push_back({-size / 2 + size * g[0] / n, -size / 2 + size * g[1] / n, -size / 2 + size * g[2] / n});
    const uint32_t id = static_cast<uint32_t>(t.positions.size() - 1);
    index.emplace(g, id);
    return id;
  };
  const int perms[6][3] = {{0, 1, 2}, {0, 2, 1}, {1, 0, 2}, {1, 2, 0}, {2, 0, 1}, {2, 1, 0}};
  for (int i = 0; i < n; ++i)
    for (int j = 0; j < n; ++j)
      for (int k = 0; k < n; ++k)
        for (const auto& p : perms) {
          std::array<int, 3> g{i, j, k};
          std::array<uint32_t, 4> tet;
          tet[0] = vertex(g);
          for (int s = 0; s < 3; ++s) {
            ++g[p[s]];
            tet[s + 1] = vertex(g);
          }
          t.tets.push_back(tet);
          if (tet_volume(t, t.tets.size() - 1) < 0) std::swap(t.tets.back()[2], t.tets.back()[3]);
        }
  attach_boundary(t, surface);
  split_multi_label_tets(t, surface);
  return t;
}

struct Case {
  AttributedMesh surface;
  TetMesh tets;
  Regions regions;
};

Case box_case(AttributedMesh surface, double size, int n) {
  Case c{std::move(surface), {}, {}};
  c.tets = kuhn_box(c.surface.mesh, size, n);
  auto r = find_regions(c.surface.mesh);
  EXPECT_TRUE(r.ok());
  if (r.ok()) c.regions = std::move(*r);
  return c;
}

Vec3 face_centroid(const TriMesh& m, size_t f) {
  Vec3 c{0, 0, 0};
  for (uint32_t v : m.triangles[f])
    for (int k = 0; k < 3; ++k) c[k] += m.positions[v][k] / 3;
  return c;
}

// A box whose faces above z = z0 (the top and a band of the sides) are label 1:
// the loop is the square at z = z0 and the ideal interface is that plane.
AttributedMesh box_with_top(double size, int n, double z0) {
  auto m = fixtures::cube_six_colors(size, n);
  for (size_t f = 0; f < m.mesh.num_faces(); ++f) m.mesh.face_labels[f] = face_centroid(m.mesh, f)[2] > z0;
  m.palette.entries.resize(2);
  return m;
}

// ---- independent checks of the guarantees -----------------------------------

// Each region: one face-connected component, containing every tet with a
// boundary face of that region.
void expect_connected_parts(const Case& c, const std::vector<uint32_t>& reg) {
  const size_t K = c.regions.regions.size();
  std::vector<int> comp(reg.size(), -1);
  std::vector<int> comps_of_region(K, 0);
  for (size_t seed = 0; seed < reg.size(); ++seed) {
    if (comp[seed] >= 0) continue;
    ++comps_of_region[reg[seed]];
    std::vector<size_t> stack{seed};
    comp[seed] = static_cast<int>(seed);
    while (!stack.empty()) {
      size_t t = stack.back();
      stack.pop_back();
      for (int32_t nb : c.tets.neighbors[t])
        if (nb >= 0 && comp[nb] < 0 && reg[nb] == reg[t]) comp[nb] = static_cast<int>(seed), stack.push_back(nb);
    }
  }
  for (size_t r = 0; r < K; ++r) EXPECT_EQ(comps_of_region[r], 1) << "region " << r;
}

// Every boundary tet is in its face's region (attribute conformance).
double conformance(const Case& c, const std::vector<uint32_t>& reg) {
  size_t ok = 0;
  for (const BoundaryFace& b : c.tets.boundary) ok += reg[b.tet] == c.regions.face_region[b.input_face];
  return static_cast<double>(ok) / static_cast<double>(c.tets.boundary.size());
}

// Each part's boundary surface (tet faces between the part and anything else)
// is a closed 2-manifold: every edge in exactly two triangles with opposite
// directions, and the triangles around every vertex form one fan.
void expect_manifold_parts(const Case& c, const std::vector<uint32_t>& reg) {
  const size_t K = c.regions.regions.size();
  for (uint32_t r = 0; r < K; ++r) {
    std::vector<std::array<uint32_t, 3>> tris;
    for (size_t t = 0; t < reg.size(); ++t) {
      if (reg[t] != r) continue;
      for (int f = 0; f < 4; ++f) {
        int32_t nb = c.tets.neighbors[t][f];
        if (nb >= 0 && reg[nb] == r) continue;
        const auto& q = c.tets.tets[t];
        tris.push_back({q[kTetFace[f][0]], q[kTetFace[f][1]], q[kTetFace[f][2]]});
      }
    }
    std::map<std::pair<uint32_t, uint32_t>, int> directed;
    for (const auto& tri : tris)
      for (int k = 0; k < 3; ++k) ++directed[{tri[k], tri[(k + 1) % 3]}];
    size_t bad_edges = 0;
    for (const auto& [e, n] : directed)
      if (n != 1 || !directed.count({e.second, e.first}) || directed.at({e.second, e.first}) != 1) ++bad_edges;
    EXPECT_EQ(bad_edges, 0u) << "region " << r;
    if (bad_edges) continue;
    // Around vertex v, triangle (v, a, b) is followed by the one holding (v, b).
    std::map<std::pair<uint32_t, uint32_t>, uint32_t> next;  // (v, a) -> b
    std::map<uint32_t, int> tris_at;
    for (const auto& tri : tris)
      for (int k = 0; k < 3; ++k) {
        next[{tri[k], tri[(k + 1) % 3]}] = tri[(k + 2) % 3];
        ++tris_at[tri[k]];
      }
    size_t bad_vertices = 0;
    for (const auto& [v, count] : tris_at) {
      auto it = next.lower_bound({v, 0});
      const uint32_t first = it->first.second;
      uint32_t a = first;
      int steps = 0;
      do {
        a = next.at({v, a});
        ++steps;
      } while (a != first && steps <= count);
      if (steps != count) ++bad_vertices;
    }
    EXPECT_EQ(bad_vertices, 0u) << "region " << r;
  }
}

void expect_volumes_add_up(const Case& c, const std::vector<uint32_t>& reg) {
  std::vector<double> vol(c.regions.regions.size(), 0);
  // (Per-tet positivity is stage 1's promise; the dumbbell's stage-1 mesh has
  // a flat tet of volume -7e-17, so it is not asserted here.)
  for (size_t t = 0; t < reg.size(); ++t) vol[reg[t]] += tet_volume(c.tets, t);
  double sum = 0;
  for (double v : vol) {
    EXPECT_GT(v, 0);
    sum += v;
  }
  EXPECT_NEAR(sum, signed_volume(c.surface.mesh), 1e-9 * sum);
}

void expect_valid(const Case& c, const Partition& p) {
  ASSERT_EQ(p.tet_region.size(), c.tets.num_tets());
  for (uint32_t r : p.tet_region) ASSERT_LT(r, c.regions.regions.size());
  EXPECT_EQ(conformance(c, p.tet_region), 1.0);
  expect_connected_parts(c, p.tet_region);
  expect_manifold_parts(c, p.tet_region);
  expect_volumes_add_up(c, p.tet_region);
  auto check = check_partition(c.tets, c.regions, p.tet_region);
  ASSERT_TRUE(check.ok());
  EXPECT_TRUE(check->ok()) << check->first_problem;
}

// Vertices of faces between tets of regions a and b.
std::vector<uint32_t> interface_vertices(const Case& c, const std::vector<uint32_t>& reg, uint32_t a, uint32_t b) {
  std::set<uint32_t> vs;
  for (size_t t = 0; t < reg.size(); ++t) {
    if (reg[t] != a) continue;
    for (int f = 0; f < 4; ++f) {
      int32_t nb = c.tets.neighbors[t][f];
      if (nb < 0 || reg[nb] != b) continue;
      for (int k = 0; k < 3; ++k) vs.insert(c.tets.tets[t][kTetFace[f][k]]);
    }
  }
  return {vs.begin(), vs.end()};
}

struct Deviation {
  double max = 0, mean = 0;
  size_t count = 0;
};
Deviation plane_deviation(const Case& c, const std::vector<uint32_t>& vs, int axis, double value) {
  Deviation d;
  for (uint32_t v : vs) {
    const double e = std::fabs(c.tets.positions[v][axis] - value);
    d.max = std::max(d.max, e);
    d.mean += e;
  }
  d.count = vs.size();
  if (!vs.empty()) d.mean /= static_cast<double>(vs.size());
  return d;
}

double mean_loop_height(const Case& c) {
  double z = 0;
  size_t n = 0;
  for (const auto& loop : c.regions.regions[0].loops)
    for (uint32_t v : loop) z += c.surface.mesh.positions[v][2], ++n;
  return z / static_cast<double>(n);
}

// Runs on c's mesh, which partition() may refine in place.
void print_stats(const char* what, const PartitionStats& s) {
  std::printf(
      "[ measure  ] %s: %llu tets (%llu with a boundary face, %llu forced), %llu edges bisected, %llu refined; "
      "proposal %.3f s cleanup %.3f s; islands %llu (%llu tets), joins %llu (%llu tets), manifold fixes %llu "
      "(%llu tets, %llu bad vertices at first), rounds %u\n",
      what, (unsigned long long)s.tets, (unsigned long long)s.fixed_tets, (unsigned long long)s.forced_tets,
      (unsigned long long)s.bisected_edges, (unsigned long long)s.refined_tets, s.proposal_seconds,
      s.cleanup_seconds, (unsigned long long)s.islands, (unsigned long long)s.island_tets,
      (unsigned long long)s.joins, (unsigned long long)s.join_tets, (unsigned long long)s.manifold_fixes,
      (unsigned long long)s.manifold_tets, (unsigned long long)s.initial_nonmanifold_vertices, s.cleanup_rounds);
}

Result<Partition> run(Case& c, ProposalMethod method = ProposalMethod::kHarmonic) {
  PartitionOptions o;
  o.method = method;
  Context ctx;
  auto p = partition(c.tets, c.surface, c.regions, o, ctx);
  if (p.ok()) {
    const auto* info = ::testing::UnitTest::GetInstance()->current_test_info();
    std::string what = std::string(info->name()) + (method == ProposalMethod::kRbf ? " [rbf]" : " [harmonic]");
    print_stats(what.c_str(), p->stats);
  }
  return p;
}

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

// ---- tests on stage-1 meshes (TetGen) ---------------------------------------

Case discretized_case(AttributedMesh surface, uint64_t target_tets) {
  Case c{std::move(surface), {}, {}};
  DiscretizeOptions o;
  o.target_tets = target_tets;
  Context ctx;
  auto d = discretize(c.surface.mesh, o, ctx);
  EXPECT_TRUE(d.ok()) << d.error().to_string();
  if (d.ok()) c.tets = std::move(d->tets);
  auto r = find_regions(c.surface.mesh);
  EXPECT_TRUE(r.ok());
  if (r.ok()) c.regions = std::move(*r);
  return c;
}

struct FixtureCase {
  const char* name;
  std::function<AttributedMesh()> make;
  size_t regions;
};

class PartitionFixtures : public ::testing::TestWithParam<FixtureCase> {};

TEST_P(PartitionFixtures, BothMethodsGiveValidParts) {
  const FixtureCase& f = GetParam();
  const Case base = discretized_case(f.make(), 30'000);
  ASSERT_GT(base.tets.num_tets(), 0u);
  ASSERT_EQ(base.regions.regions.size(), f.regions);
  for (auto method : {ProposalMethod::kHarmonic, ProposalMethod::kRbf}) {
    Case c = base;
    auto p = run(c, method);
    ASSERT_TRUE(p.ok()) << p.error().to_string();
    expect_valid(c, *p);
    EXPECT_GE(c.tets.num_tets(), base.tets.num_tets());
    // The input's vertices stay first, where they were.
    for (size_t v = 0; v < c.surface.mesh.num_vertices(); ++v) ASSERT_EQ(c.tets.positions[v], base.tets.positions[v]);
  }
}

INSTANTIATE_TEST_SUITE_P(
    All, PartitionFixtures,
    ::testing::Values(FixtureCase{"sphere_with_cap", [] { return fixtures::sphere_with_cap(); }, 2},
                      FixtureCase{"cube_six_colors", [] { return fixtures::cube_six_colors(); }, 6},
                      FixtureCase{"torus_two_bands", [] { return fixtures::torus_two_bands(20, 7, 48, 16); }, 4},
                      FixtureCase{"dumbbell_with_ring",
                                  [] { return fixtures::dumbbell_with_ring(12, 5, 25, 6, 32, 60); }, 3}),
    [](const auto& param_info) { return std::string(param_info.param.name); });

TEST(PartitionFixtures, FineCubeConvergesAtItsSharpEdges) {
  // At 300k tets, tets along the cube's edges touch both sides' patches; a
  // bisection along a surface edge would make a new patch point nearer the
  // edge and the conflict would creep along it for ever (seen before the
  // choice of edge avoided surface edges).
  Case c = discretized_case(fixtures::cube_six_colors(), 300'000);
  auto p = run(c);
  ASSERT_TRUE(p.ok()) << p.error().to_string();
  EXPECT_GT(p->stats.bisected_edges, 0u);
  EXPECT_EQ(conformance(c, p->tet_region), 1.0);
  auto check = check_partition(c.tets, c.regions, p->tet_region);
  ASSERT_TRUE(check.ok());
  EXPECT_TRUE(check->ok()) << check->first_problem;
  expect_connected_parts(c, p->tet_region);
}

TEST(PartitionFixtures, CapInterfaceSpansTheLoopInsteadOfHuggingTheSphere) {
  // The cap's loop lies near the plane z = 10 of a radius-25 sphere. An
  // interface hugging the outer surface instead would reach |z - 10| ~ 15.
  const Case base = discretized_case(fixtures::sphere_with_cap(25, 4, 10), 60'000);
  for (auto method : {ProposalMethod::kHarmonic, ProposalMethod::kRbf}) {
    Case c = base;
    auto p = run(c, method);
    ASSERT_TRUE(p.ok()) << p.error().to_string();
    expect_valid(c, *p);
    const Deviation d = plane_deviation(c, interface_vertices(c, p->tet_region, 0, 1), 2, 10.0);
    std::printf("[ measure  ] cap [%s]: interface |z - 10| max %.3f mean %.3f over %zu vertices\n",
                method == ProposalMethod::kRbf ? "rbf" : "harmonic", d.max, d.mean, d.count);
    if (method == ProposalMethod::kHarmonic) {
      // The random walker's 1/2 level set is not the minimal surface: for
      // this cap it crosses the axis at z = 6.9 (harmonic measure of the cap
      // seen from the axis), and it leaves the sphere at right angles.
      EXPECT_LT(d.max, 7.5);
      EXPECT_LT(d.mean, 2.5);
    } else {
      for (const auto& rs : p->stats.regions)
        std::printf("[ measure  ] cap [rbf] region %u: Eq.5 c = (%.2f, %.2f, %.2f), condition %.3g%s, "
                    "inner %.0f mm2 / outer %.0f mm2 -> %s, %llu claimed; %llu conflicts, %llu unclaimed\n",
                    rs.region, rs.fixed_point[0], rs.fixed_point[1], rs.fixed_point[2], rs.eq5_condition,
                    rs.eq5_fallback ? " (fallback)" : "", rs.inner_interface_mm2, rs.outer_interface_mm2,
                    rs.chose_inner ? "inner" : "outer", (unsigned long long)rs.claimed_tets,
                    (unsigned long long)p->stats.conflict_tets, (unsigned long long)p->stats.unclaimed_tets);
    }
  }
}

// A minimal OFF reader (triangles only): the I/O module is written in parallel.
TriMesh read_off_triangles(const std::filesystem::path& path) {
  auto read = read_mesh(path);
  EXPECT_TRUE(read.ok()) << read.error().to_string();
  return read.ok() ? read->mesh : TriMesh{};
}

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

// ---- internals -------------------------------------------------------------

// Mesh invariants stage 1 promises and the in-place refinements must keep.
void expect_consistent_mesh(const TetMesh& t, const TriMesh& surface) {
  TetMesh rebuilt = t;
  build_neighbors(rebuilt);
  EXPECT_EQ(rebuilt.neighbors, t.neighbors);
  size_t open = 0;
  for (size_t i = 0; i < t.tets.size(); ++i) {
    EXPECT_GT(tet_volume(t, i), 0) << "tet " << i;
    for (int32_t nb : t.neighbors[i]) open += nb < 0;
  }
  EXPECT_EQ(open, t.boundary.size());
  for (const BoundaryFace& b : t.boundary) {
    ASSERT_LT(b.tet, t.tets.size());
    EXPECT_LT(t.neighbors[b.tet][b.local], 0);
    EXPECT_EQ(b.label, surface.face_labels[b.input_face]);
    EXPECT_EQ(t.tet_labels[b.tet], b.label);
  }
}

TEST(PartitionRefine, CentroidSplitKeepsTheMeshConsistent) {
  Case c = box_case(fixtures::cube_six_colors(20, 4), 20, 4);
  const double volume = total_volume(c.tets);
  const size_t nt = c.tets.num_tets(), nb = c.tets.boundary.size();
  std::vector<uint32_t> reg(nt);
  for (size_t i = 0; i < nt; ++i) reg[i] = static_cast<uint32_t>(i % 3);
  std::vector<uint32_t> list;
  for (const BoundaryFace& b : c.tets.boundary) list.push_back(b.tet);
  list.push_back(0);  // duplicates are ignored
  const size_t split = detail::split_at_centroids(c.tets, list, reg);
  EXPECT_LE(split, list.size());
  EXPECT_EQ(c.tets.num_tets(), nt + 3 * split);
  EXPECT_EQ(reg.size(), c.tets.num_tets());
  EXPECT_EQ(c.tets.boundary.size(), nb);
  EXPECT_NEAR(total_volume(c.tets), volume, 1e-9 * volume);
  expect_consistent_mesh(c.tets, c.surface.mesh);
  // Children inherit their parent's region; each boundary face is in exactly
  // one sub-tet, which holds no other.
  for (size_t i = nt; i < c.tets.num_tets(); ++i) EXPECT_LT(reg[i], 3u);
  std::map<uint32_t, int> faces_per_tet;
  for (const BoundaryFace& b : c.tets.boundary) ++faces_per_tet[b.tet];
  for (auto [t, n] : faces_per_tet) EXPECT_TRUE(t < nt || n == 1) << "tet " << t;
}

TEST(PartitionRefine, BisectionSeparatesContactsWithTwoPatches) {
  // After stage 1's split, Kuhn tets spanning a cube edge still touch the
  // inside of both sides' patches (a vertex or an edge of each): conflicts.
  // Bisecting the edges between the contacts removes them and keeps the
  // mesh consistent.
  Case c = box_case(fixtures::cube_six_colors(20, 4), 20, 4);
  auto topo = detail::build_tet_topology(c.tets, c.surface.mesh.num_faces(), c.regions);
  ASSERT_TRUE(topo.ok());
  const size_t before = topo->conflicts.size();
  EXPECT_GT(before, 0u);  // tets spanning a cube edge touch both sides' patches
  const double volume = total_volume(c.tets);
  for (int round = 0; round < 10 && !topo->conflicts.empty(); ++round) {
    std::vector<std::pair<uint32_t, uint32_t>> edges;
    for (const auto& k : topo->conflicts) edges.push_back({k.a, k.b});
    EXPECT_GT(detail::bisect_edges(c.tets, edges), 0u);
    expect_consistent_mesh(c.tets, c.surface.mesh);
    topo = detail::build_tet_topology(c.tets, c.surface.mesh.num_faces(), c.regions);
    ASSERT_TRUE(topo.ok());
  }
  EXPECT_TRUE(topo->conflicts.empty());
  EXPECT_NEAR(total_volume(c.tets), volume, 1e-9 * volume);
}

uint32_t vertex_at(const TetMesh& t, Vec3 p) {
  for (uint32_t v = 0; v < t.positions.size(); ++v) {
    const Vec3& q = t.positions[v];
    if (std::fabs(q[0] - p[0]) + std::fabs(q[1] - p[1]) + std::fabs(q[2] - p[2]) < 1e-9) return v;
  }
  ADD_FAILURE() << "no vertex at (" << p[0] << ", " << p[1] << ", " << p[2] << ")";
  return 0;
}

TEST(PartitionRefine, StarSplitLeavesOnlyTheVertexsOwnSurfaceContacts) {
  // The cleanup's last resort at a stuck vertex: afterwards an interior
  // vertex's tets touch no surface at all, and a surface vertex's tets touch
  // it only at its surface neighbours, through new interior vertices; the
  // mesh stays consistent and no tet gains a second region's contact.
  const double h = 20.0 / 6;
  for (const bool on_surface : {false, true}) {
    SCOPED_TRACE(on_surface ? "loop vertex" : "interior vertex");
    Case c = box_case(box_with_top(20, 6, 0.1), 20, 6);  // loop at z = 0
    const uint32_t v = on_surface ? vertex_at(c.tets, {-10, 0, 0}) : vertex_at(c.tets, {-10 + h, -10 + h, 0});
    auto topo = detail::build_tet_topology(c.tets, c.surface.mesh.num_faces(), c.regions);
    ASSERT_TRUE(topo.ok());
    ASSERT_TRUE(topo->conflicts.empty());
    ASSERT_EQ(topo->on_surface(v), on_surface);
    const double volume = total_volume(c.tets);
    const size_t nv = c.tets.positions.size(), nt = c.tets.num_tets();
    std::vector<uint32_t> reg(nt);
    for (size_t i = 0; i < nt; ++i) reg[i] = static_cast<uint32_t>(i % 2);
    const std::vector<uint32_t> reg_before = reg;
    std::vector<std::pair<uint32_t, uint32_t>> edges;
    detail::star_split_edges(c.tets, *topo, v, edges);
    ASSERT_FALSE(edges.empty());
    EXPECT_EQ(detail::bisect_all(c.tets, edges, &reg), edges.size());
    expect_consistent_mesh(c.tets, c.surface.mesh);
    EXPECT_NEAR(total_volume(c.tets), volume, 1e-9 * volume);
    ASSERT_EQ(reg.size(), c.tets.num_tets());
    for (size_t i = 0; i < nt; ++i) EXPECT_EQ(reg[i], reg_before[i]);  // parents keep their index and region
    topo = detail::build_tet_topology(c.tets, c.surface.mesh.num_faces(), c.regions);
    ASSERT_TRUE(topo.ok());
    EXPECT_TRUE(topo->conflicts.empty());
    size_t star = 0;
    for (uint32_t k = topo->star_start[v]; k < topo->star_start[v + 1]; ++k, ++star) {
      const uint32_t t = topo->star_tets[k];
      if (!on_surface) {
        EXPECT_EQ(topo->fixed[t], detail::kNoRegion) << "tet " << t;
      }
      for (uint32_t s : c.tets.tets[t]) {
        if (s == v || !topo->on_surface(s)) continue;
        EXPECT_TRUE(on_surface && topo->is_surface_edge(v, s)) << "tet " << t << " reaches surface vertex " << s;
        for (uint32_t w : c.tets.tets[t]) {
          if (w != v && !topo->on_surface(w)) {
            EXPECT_GE(w, nv) << "old interior vertex " << w << " next to " << s;
          }
        }
      }
    }
    EXPECT_GT(star, 0u);
  }
}

TEST(PartitionRbf, Eq5FixedPointOfALoopOnASphereIsItsCentre) {
  // method-notes §3.2.1: every chord of a curve on a sphere is perpendicular
  // to the radius, so Eq. (5) is minimised (to zero) by the centre and the
  // system is well conditioned: the normals become the sphere's own.
  auto m = fixtures::sphere_with_cap(25, 4, 10);
  auto regions = find_regions(m.mesh);
  ASSERT_TRUE(regions.ok());
  PartitionOptions o;
  for (const Region& r : regions->regions) {
    auto fit = detail::fit_region_rbf(m.mesh, r, o, 1.0);
    ASSERT_TRUE(fit.ok()) << fit.error().to_string();
    EXPECT_FALSE(fit->fallback);
    EXPECT_LT(fit->condition, 10.0);
    EXPECT_LT(std::hypot(fit->c[0], fit->c[1], fit->c[2]), 0.5);
    EXPECT_LT(fit->residual, 1e-6);
    // Interpolation: f = 0 on the loop.
    for (uint32_t v : r.loops[0]) EXPECT_NEAR(fit->f(m.mesh.positions[v]), 0.0, 1e-6);
  }
  // The control point cap samples the loop evenly.
  o.rbf_max_control_points = 20;
  auto capped = detail::fit_region_rbf(m.mesh, regions->regions[0], o, 1.0);
  ASSERT_TRUE(capped.ok());
  EXPECT_EQ(capped->samples, 20u);
}

TEST(PartitionRbf, PlanarLoopFallsBackToTheCentroid) {
  // A loop in a plane makes the Eq. (5) system singular (all chords in the
  // plane): the paper's fallback, the centroid of the region's points.
  Case c = box_case(box_with_top(20, 8, 5.0), 20, 8);  // z = 5 is a grid line: a planar loop
  PartitionOptions o;
  for (const Region& r : c.regions.regions) {
    auto fit = detail::fit_region_rbf(c.surface.mesh, r, o, 1.0);
    ASSERT_TRUE(fit.ok());
    EXPECT_TRUE(fit->fallback) << "condition " << fit->condition;
  }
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
}  // namespace volseg
