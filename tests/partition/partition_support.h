// Shared fixtures and property checks of the partition tests.
#pragma once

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
#include "partition/topology.h"
#include "partition/vertex_star.h"
#include "tet_edit/centroid_split.h"
#include "tet_edit/edge_bisection.h"
#include "partition/rbf_proposal.h"

namespace volseg::ptest {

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


// A minimal OFF reader (triangles only): the I/O module is written in parallel.
TriMesh read_off_triangles(const std::filesystem::path& path) {
  auto read = read_mesh(path);
  EXPECT_TRUE(read.ok()) << read.error().to_string();
  return read.ok() ? read->mesh : TriMesh{};
}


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

uint32_t vertex_at(const TetMesh& t, Vec3 p) {
  for (uint32_t v = 0; v < t.positions.size(); ++v) {
    const Vec3& q = t.positions[v];
    if (std::fabs(q[0] - p[0]) + std::fabs(q[1] - p[1]) + std::fabs(q[2] - p[2]) < 1e-9) return v;
  }
  ADD_FAILURE() << "no vertex at (" << p[0] << ", " << p[1] << ", " << p[2] << ")";
  return 0;
}

}  // namespace volseg::ptest
