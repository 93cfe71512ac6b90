#include "partition/patch_hulls.h"

#include <algorithm>
#include <cmath>

#include <CGAL/Exact_predicates_inexact_constructions_kernel.h>
#include <CGAL/Surface_mesh.h>
#include <CGAL/convex_hull_3.h>

#include "detail/vec3_ops.h"

namespace volseg::detail {
namespace {

using Kernel = CGAL::Exact_predicates_inexact_constructions_kernel;
using HullMesh = CGAL::Surface_mesh<Kernel::Point_3>;

double tet_volume(const TetMesh& m, uint32_t t) {
  const auto& q = m.tets[t];
  const Vec3& a = m.positions[q[0]];
  return std::fabs(dot(sub(m.positions[q[1]], a), cross(sub(m.positions[q[2]], a), sub(m.positions[q[3]], a)))) / 6;
}

// The hull of pts as planes; unbounded (no planes) when the points span no
// volume (fewer than 4, or a flat patch: CGAL then gives no triangle mesh).
PatchHull hull_of(const std::vector<Vec3>& pts) {
  PatchHull h;
  if (pts.size() < 4) return h;
  std::vector<Kernel::Point_3> in;
  in.reserve(pts.size());
  h.lo = h.hi = pts.front();
  for (const Vec3& p : pts) {
    in.emplace_back(p[0], p[1], p[2]);
    for (int k = 0; k < 3; ++k) h.lo[k] = std::min(h.lo[k], p[k]), h.hi[k] = std::max(h.hi[k], p[k]);
  }
  HullMesh hull;
  CGAL::convex_hull_3(in.begin(), in.end(), hull);
  if (hull.number_of_faces() < 4 || !CGAL::is_triangle_mesh(hull)) return h;
  const Vec3 ref = scale(add(h.lo, h.hi), 0.5);
  for (auto f : hull.faces()) {
    std::array<Vec3, 3> c{};
    int k = 0;
    for (auto v : CGAL::vertices_around_face(hull.halfedge(f), hull)) {
      const auto& p = hull.point(v);
      c[k++] = {p.x(), p.y(), p.z()};
    }
    Vec3 n = cross(sub(c[1], c[0]), sub(c[2], c[0]));  // outward: CGAL orients the hull
    h.volume += dot(sub(c[0], ref), n) / 6;
    if (!normalize(n)) continue;
    h.planes.push_back({n[0], n[1], n[2], dot(n, c[0])});
  }
  h.tol = 1e-6 * norm(sub(h.hi, h.lo));
  h.bounded = h.volume > 0 && h.planes.size() >= 4;
  return h;
}

// Each pair of bounded hulls whose boxes overlap, separated (HullSeparator)
// when their pulls differ by at least kMinPullGap and the paintings lie on
// either side of a plane across the difference.
constexpr double kMinPullGap = 0.5;
constexpr double kMinPull = 0.1;

void separate(std::vector<PatchHull>& hulls, const std::vector<std::vector<Vec3>>& paint) {
  auto extent = [](const std::vector<Vec3>& pts, const Vec3& u, double sign) {
    double best = -1e300;
    for (const Vec3& p : pts) best = std::max(best, sign * dot(u, p));
    return sign * best;  // the highest along u (sign 1) or the lowest (sign -1)
  };
  for (uint32_t r = 0; r < hulls.size(); ++r)
    for (uint32_t s = r + 1; s < hulls.size(); ++s) {
      PatchHull &a = hulls[r], &b = hulls[s];
      if (!a.bounded || !b.bounded) continue;
      bool apart = false;
      for (int k = 0; k < 3; ++k) apart = apart || a.hi[k] < b.lo[k] || b.hi[k] < a.lo[k];
      Vec3 u = sub(b.pull, a.pull);
      if (apart || norm(u) < kMinPullGap || !normalize(u)) continue;
      const double top = extent(paint[r], u, 1), bottom = extent(paint[s], u, -1);
      if (top > bottom) continue;
      const double t = (top + bottom) / 2;
      a.separators.push_back({s, u, t});
      b.separators.push_back({r, scale(u, -1), -t});
      a.planes.push_back({u[0], u[1], u[2], t});
      b.planes.push_back({-u[0], -u[1], -u[2], -t});
    }
}

}  // namespace


bool PatchHull::contains(const Vec3& p) const {
  if (!bounded) return true;
  for (int k = 0; k < 3; ++k)
    if (p[k] < lo[k] - tol || p[k] > hi[k] + tol) return false;
  for (const auto& q : planes)
    if (q[0] * p[0] + q[1] * p[1] + q[2] * p[2] > q[3] + tol) return false;
  return true;
}

bool PatchHull::contains_tet(const TetMesh& m, uint32_t t) const {
  if (!bounded) return true;
  for (uint32_t v : m.tets[t])
    if (!contains(m.positions[v])) return false;
  return true;
}

bool admits(const std::vector<PatchHull>* hulls, uint32_t r, const TetMesh& m, uint32_t t) {
  if (!hulls) return true;
  const auto& q = m.tets[t];
  const Vec3 c = scale(add(add(m.positions[q[0]], m.positions[q[1]]), add(m.positions[q[2]], m.positions[q[3]])), 0.25);
  bool in_small = false;
  for (uint32_t s = 0; s < hulls->size(); ++s) {
    if (!(*hulls)[s].bounded || !(*hulls)[s].contains(c)) continue;
    if (s == r) return true;
    in_small = true;
  }
  return !(r < hulls->size() && (*hulls)[r].bounded) && !in_small;
}

std::vector<PatchHull> small_patch_hulls(const TetMesh& m, const TetTopology& topo, double depth_mm,
                                         double max_volume_fraction) {
  if (topo.num_regions < 2 || !(max_volume_fraction > 0)) return std::vector<PatchHull>(topo.num_regions);
  // Each boundary face's corners, and the same moved depth_mm along its
  // inward normal: the wall the thickness step may grow under the paint.
  std::vector<std::vector<Vec3>> pts(topo.num_regions), paint(topo.num_regions);
  std::vector<Vec3> pull(topo.num_regions, Vec3{0, 0, 0});
  std::vector<double> area(topo.num_regions, 0);
  for (const BoundaryFace& b : m.boundary) {
    const uint32_t r = topo.boundary_region[b.tet];
    if (r >= topo.num_regions) continue;
    const auto& q = m.tets[b.tet];
    const Vec3 &a = m.positions[q[kTetFace[b.local][0]]], &c1 = m.positions[q[kTetFace[b.local][1]]],
               &c2 = m.positions[q[kTetFace[b.local][2]]];
    Vec3 in = cross(sub(c1, a), sub(c2, a));  // into the solid: towards the tet's fourth vertex
    if (dot(in, sub(m.positions[q[b.local]], a)) < 0) in = scale(in, -1);
    pull[r] = sub(pull[r], scale(in, 0.5));  // outward, by the face's area
    area[r] += norm(in) / 2;
    const bool moved = depth_mm > 0 && normalize(in);
    for (const Vec3* p : {&a, &c1, &c2}) {
      pts[r].push_back(*p);
      paint[r].push_back(*p);
      if (moved) pts[r].push_back(add(*p, scale(in, depth_mm)));
    }
  }
  double volume = 0;
  for (uint32_t t = 0; t < m.tets.size(); ++t) volume += tet_volume(m, t);
  std::vector<PatchHull> out(topo.num_regions);
  for (uint32_t r = 0; r < topo.num_regions; ++r) {
    out[r] = hull_of(pts[r]);
    if (!(out[r].volume <= max_volume_fraction * volume)) out[r] = PatchHull{};
    // A pull of less than a tenth of the painting's area is noise (a closed painting's normals cancel).
    if (out[r].bounded && norm(pull[r]) >= kMinPull * area[r] && normalize(pull[r])) out[r].pull = pull[r];
  }
  separate(out, paint);
  return out;
}

}  // namespace volseg::detail
