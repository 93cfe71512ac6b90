#include "partition/thin_walls.h"

#include <algorithm>
#include <array>
#include <cmath>
#include <limits>
#include <string>

#include "detail/vec3_ops.h"
#include "partition/surface_graph.h"

namespace volseg::detail {
namespace {

constexpr double kInf = std::numeric_limits<double>::infinity();
constexpr int kMaxWalk = 256;  // tets along one ray: far more than t / (tet size) on any mesh
constexpr double kSpacing = 1.0;  // rays at most this many minimum thicknesses apart (0.5: the
                                  // same moves on the CAD crystal, 3x the rays)
constexpr size_t kMaxSamplesPerFace = 1 << 14;  // a face of 8 mm² at t = 1 mm has about 16

Vec3 lerp3(const Vec3& a, const Vec3& b, const Vec3& c, double wa, double wb, double wc) {
  return {wa * a[0] + wb * b[0] + wc * c[0], wa * a[1] + wb * b[1] + wc * c[1], wa * a[2] + wb * b[2] + wc * c[2]};
}

// Normal (not unit) of tet face f pointing away from the opposite vertex (out of the tet).
Vec3 outward_normal(const TetMesh& m, uint32_t tet, int f) {
  const auto& q = m.tets[tet];
  const Vec3 &a = m.positions[q[kTetFace[f][0]]], &b = m.positions[q[kTetFace[f][1]]],
             &c = m.positions[q[kTetFace[f][2]]];
  const Vec3 n = cross(sub(b, a), sub(c, a));
  return dot(n, sub(m.positions[q[f]], a)) > 0 ? scale(n, -1) : n;
}

// Geodesic distance (along the edges of the boundary faces) of every surface
// vertex from the nearest loop vertex; +inf for vertices off the surface or
// on a component without loops. A patch's interior vertices are only joined
// to its own faces, so one search serves every region.
std::vector<double> loop_distance(const TetMesh& m, const TetTopology& topo) {
  std::vector<uint32_t> loop;
  for (uint32_t v = 0; v < m.positions.size(); ++v)
    if (topo.vertex_region[v] == kLoop) loop.push_back(v);
  return distances(surface_graph(m), loop);
}

// What the rays found, per tet: whether a ray of its own region entered it,
// and the other region whose ray entered it least deep (ties: lower index).
struct Claims {
  std::vector<uint8_t> own;
  std::vector<double> depth;
  std::vector<uint32_t> region;
  uint64_t entered = 0;

  const TetMesh& mesh;
  const std::vector<PatchHull>* hulls;  // a small patch's region claims only inside its hull

  Claims(const TetMesh& m, const std::vector<PatchHull>* h)
      : own(m.tets.size(), 0), depth(m.tets.size(), kInf), region(m.tets.size(), kNoRegion), mesh(m), hulls(h) {}
  void add(uint32_t tet, uint32_t r, double d, const std::vector<uint32_t>& tet_region) {
    ++entered;
    if (tet_region[tet] == r) own[tet] = 1;
    else if ((d < depth[tet] || (d == depth[tet] && r < region[tet])) && admits(hulls, r, mesh, tet))
      depth[tet] = d, region[tet] = r;
  }
};

// Walks the ray p + λu (λ in [0, t)) from boundary face `local` of `tet` into
// the solid, tet by tet, and claims every tet it enters for region r. Stops
// at the outer surface and at a tet forced into another region (the wall is
// thin there because the paint is: nothing behind it would help).
void walk_ray(const TetMesh& m, const TetTopology& topo, const std::vector<uint32_t>& region, uint32_t tet, int entry,
              const Vec3& p, const Vec3& u, uint32_t r, double t, Claims& claims) {
  double depth = 0;
  for (int step = 0; step < kMaxWalk; ++step) {
    if (region[tet] != r && topo.fixed[tet] != kNoRegion) return;
    claims.add(tet, r, depth, region);
    // The exit: the nearest of the other faces the ray heads out through.
    double exit = kInf;
    int through = -1;
    for (int f = 0; f < 4; ++f) {
      if (f == entry) continue;
      const Vec3 n = outward_normal(m, tet, f);
      const double un = dot(n, u);
      if (!(un > 1e-12)) continue;
      const double lambda = dot(n, sub(m.positions[m.tets[tet][kTetFace[f][0]]], p)) / un;
      if (lambda < exit) exit = lambda, through = f;
    }
    if (through < 0 || exit >= t) return;
    const int32_t next = m.neighbors[tet][through];
    if (next < 0) return;
    depth = std::max(depth, exit);
    entry = -1;
    for (int f = 0; f < 4; ++f)
      if (m.neighbors[next][f] == static_cast<int32_t>(tet)) entry = f;
    tet = static_cast<uint32_t>(next);
  }
}

// Rays from points at most kSpacing * t apart on boundary face b of region
// r (the centroids of its longest-edge bisection down to edges that long),
// where they lie at least t from the loops (g interpolated): CAD faces can be
// long strips from the loop, so one ray per face would miss what is near it.
void shoot_from_face(const TetMesh& m, const TetTopology& topo, const std::vector<uint32_t>& region,
                     const BoundaryFace& b, uint32_t r, const std::vector<double>& g, double t,
                     std::vector<std::array<Vec3, 3>>& pieces, Claims& claims) {
  const auto& q = m.tets[b.tet];
  const std::array<uint32_t, 3> v{q[kTetFace[b.local][0]], q[kTetFace[b.local][1]], q[kTetFace[b.local][2]]};
  if (std::max({g[v[0]], g[v[1]], g[v[2]]}) < t) return;  // every point of it is nearer a loop
  Vec3 inward = scale(outward_normal(m, b.tet, b.local), -1);
  if (!normalize(inward)) return;
  auto at = [&](const Vec3& w) {
    return lerp3(m.positions[v[0]], m.positions[v[1]], m.positions[v[2]], w[0], w[1], w[2]);
  };
  pieces.assign(1, {Vec3{1, 0, 0}, Vec3{0, 1, 0}, Vec3{0, 0, 1}});  // barycentric corners
  for (size_t leaves = 0; !pieces.empty();) {
    const auto piece = pieces.back();
    pieces.pop_back();
    int longest = 0;
    double len = 0;
    for (int k = 0; k < 3; ++k) {
      const double l = norm(sub(at(piece[k]), at(piece[(k + 1) % 3])));
      if (l > len) len = l, longest = k;
    }
    if (len > kSpacing * t && leaves + pieces.size() < kMaxSamplesPerFace) {
      const Vec3 &p0 = piece[longest], &p1 = piece[(longest + 1) % 3], &p2 = piece[(longest + 2) % 3];
      const Vec3 mid = scale(add(p0, p1), 0.5);
      pieces.push_back({p0, mid, p2});
      pieces.push_back({mid, p1, p2});
      continue;
    }
    ++leaves;
    const Vec3 w = scale(add(add(piece[0], piece[1]), piece[2]), 1.0 / 3);
    if (w[0] * g[v[0]] + w[1] * g[v[1]] + w[2] * g[v[2]] < t) continue;
    walk_ray(m, topo, region, b.tet, b.local, at(w), inward, r, t, claims);
  }
}

// The claimed tets (those no ray of their own region entered) move, whole,
// as fronts grown from their claimants' parts: a tet moves once it shares a
// face with a tet of the region claiming it, so no claim behind another
// part's tets makes an island. Breadth-first from the tets next to their
// claimant, in index order. Returns the number of tets moved.
//
// Whole tets, not only the part of them within the depth: a cut at 1.05 t
// (tet_edit's level-set cut, merged 2026-12-24) flattened the LQFP label's
// top into a shelf beside its rim and then lost that row's plan on today's
// stage 4 (16 splits, not verified), which whole tets verify with 6; it also
// added the cut's tets to the mesh (docs/method-partition.md, "The cut at the
// depth, undone").
uint64_t grow_fronts(const TetMesh& m, const Claims& claims, std::vector<uint32_t>& region) {
  const uint32_t nt = static_cast<uint32_t>(m.tets.size());
  auto wanted = [&](uint32_t t) { return claims.region[t] != kNoRegion && !claims.own[t] && region[t] != claims.region[t]; };
  std::vector<uint8_t> queued(nt, 0);
  std::vector<uint32_t> queue;
  for (uint32_t t = 0; t < nt; ++t) {
    if (!wanted(t)) continue;
    for (int32_t nb : m.neighbors[t])
      if (nb >= 0 && region[nb] == claims.region[t]) {
        queued[t] = 1, queue.push_back(t);
        break;
      }
  }
  for (size_t head = 0; head < queue.size(); ++head) {
    const uint32_t t = queue[head];
    region[t] = claims.region[t];
    for (int32_t nb : m.neighbors[t])
      if (nb >= 0 && !queued[nb] && wanted(static_cast<uint32_t>(nb)) && claims.region[nb] == region[t])
        queued[nb] = 1, queue.push_back(static_cast<uint32_t>(nb));
  }
  return queue.size();
}

}  // namespace

Status thicken_thin_walls(const TetMesh& m, const TetTopology& topo, const Regions& regions, double t,
                          std::vector<uint32_t>& region, ThinWallStats& st, Context& ctx,
                          const std::vector<PatchHull>* hulls) {
  if (!(t > 0) || topo.num_regions < 2) return Status::Ok();
  if (m.neighbors.size() != m.tets.size())
    return make_error(ErrorCode::kInternal, "partition: the tet mesh has no neighbours for the thickness step");
  const std::vector<double> g = loop_distance(m, topo);
  if (Status s = ctx.check(); !s) return s;
  Claims claims(m, hulls);
  std::vector<std::array<Vec3, 3>> pieces;  // scratch
  for (size_t i = 0; i < m.boundary.size(); ++i) {
    if ((i & 1023) == 1023) {
      if (Status s = ctx.check(); !s) return s;
    }
    const BoundaryFace& b = m.boundary[i];
    if (b.input_face >= regions.face_region.size() || regions.face_region[b.input_face] >= topo.num_regions)
      return make_error(ErrorCode::kInternal, "partition: boundary face of tet " + std::to_string(b.tet) +
                                                  " has no region (input face " + std::to_string(b.input_face) + ")");
    shoot_from_face(m, topo, region, b, regions.face_region[b.input_face], g, t, pieces, claims);
  }
  // A tet any of its own region's rays entered stays (the donor keeps what
  // its own paint needs); the others go, as fronts, to the region whose ray
  // entered them least deep.
  st.ray_tets += claims.entered;
  st.moved_tets += grow_fronts(m, claims, region);
  return ctx.check();
}

}  // namespace volseg::detail
