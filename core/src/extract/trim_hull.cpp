// The hull a trim cuts a part to (docs/method-extraction.md, "Trimming a part
// to the hull of its patch"): the convex hull of the part's painted (outer)
// vertices, with a plate behind every painted facet. A facet of that hull on
// which painted faces lie with their outer normals pointing into the hull has
// the part's material beyond it (a slider's floor in its window): the faces'
// corners are repeated `plate_mm` beyond the facet and the hull retaken, so
// the floor keeps a plate under it. A flat patch (a label) spans no volume:
// its points are repeated `plate_mm` behind it, into the solid, and its hull
// is the prism of its outline. A hull of more than max_facets facets (a
// curved patch: a round pin; found before the plates when the painting's own
// hull has that many) is replaced by the 26-DOP around it, which costs a few
// cuts instead of hundreds.
#include "extract/internal.h"

#include <algorithm>
#include <cmath>

#include <CGAL/Exact_predicates_inexact_constructions_kernel.h>
#include <CGAL/Surface_mesh.h>
#include <CGAL/convex_hull_3.h>

namespace volseg::extract {
namespace {

using Kernel = CGAL::Exact_predicates_inexact_constructions_kernel;
using HullMesh = CGAL::Surface_mesh<Kernel::Point_3>;

struct PaintedFace {
  std::array<uint32_t, 3> vertex;  // in the part's mesh
  std::array<Vec3, 3> corner;
  Vec3 normal;  // unit, out of the solid
  double area = 0;
};

std::vector<PaintedFace> painted_faces(const Part& part) {
  std::vector<PaintedFace> out;
  for (size_t f = 0; f < part.mesh.triangles.size(); ++f) {
    if (part.face_neighbor[f] != -1) continue;
    PaintedFace pf;
    for (int k = 0; k < 3; ++k) {
      pf.vertex[k] = part.mesh.triangles[f][k];
      pf.corner[k] = part.mesh.positions[pf.vertex[k]];
    }
    pf.normal = cross(sub(pf.corner[1], pf.corner[0]), sub(pf.corner[2], pf.corner[0]));
    pf.area = 0.5 * norm(pf.normal);
    if (!normalize(pf.normal)) continue;
    out.push_back(pf);
  }
  return out;
}

// The facets of the points' hull, one plane per facet (the hull's triangles
// merged by plane, the largest first, so a sliver triangle does not set a
// facet's normal). Empty when the points span no volume or a plane found
// leaves a point beyond it by more than tol. Past `limit` facets it stops
// and says so in *too_many (a curved patch: merging its thousands of
// triangles against each other was most of a trim's cost, and such a hull is
// not cut along anyway).
std::vector<Plane> hull_facets(const std::vector<Vec3>& pts, double tol, size_t limit, bool* too_many) {
  *too_many = false;
  if (pts.size() < 4) return {};
  std::vector<Kernel::Point_3> in;
  in.reserve(pts.size());
  for (const Vec3& p : pts) in.emplace_back(p[0], p[1], p[2]);
  HullMesh hull;
  CGAL::convex_hull_3(in.begin(), in.end(), hull);
  std::vector<std::pair<double, std::array<Vec3, 3>>> tris;
  for (auto f : hull.faces()) {
    std::array<Vec3, 3> c{};
    int k = 0;
    for (auto v : CGAL::vertices_around_face(hull.halfedge(f), hull)) {
      if (k == 3) return {};  // not a triangle: a flat hull
      const auto& p = hull.point(v);
      c[k++] = {p.x(), p.y(), p.z()};
    }
    if (k != 3) return {};
    tris.emplace_back(norm(cross(sub(c[1], c[0]), sub(c[2], c[0]))), c);
  }
  std::stable_sort(tris.begin(), tris.end(), [](const auto& a, const auto& b) { return a.first > b.first; });
  std::vector<Plane> out;
  for (const auto& [area2, c] : tris) {
    bool known = false;
    for (const Plane& p : out) {
      bool on = true;
      for (const Vec3& x : c) on = on && std::fabs(dot(p.normal, sub(x, p.anchor))) <= tol;
      known = known || on;
    }
    if (known) continue;
    Vec3 n = cross(sub(c[1], c[0]), sub(c[2], c[0]));
    if (!normalize(n)) continue;
    out.push_back({c[0], n});
    if (out.size() > limit) {
      *too_many = true;
      return out;
    }
  }
  for (const Plane& p : out)
    for (const Vec3& x : pts)
      if (dot(p.normal, sub(x, p.anchor)) > tol) return {};
  return out;
}

// The 26-DOP of the points: their supporting planes along the axes, the
// face diagonals and the corner diagonals, the ones that cut nothing off
// (a direction whose plane repeats another's) left out.
std::vector<Plane> dop_facets(const std::vector<Vec3>& pts) {
  std::vector<Plane> out;
  for (int a = -1; a <= 1; ++a)
    for (int b = -1; b <= 1; ++b)
      for (int c = -1; c <= 1; ++c) {
        Vec3 d{double(a), double(b), double(c)};
        if (!normalize(d)) continue;
        size_t best = 0;
        for (size_t i = 1; i < pts.size(); ++i)
          if (dot(d, pts[i]) > dot(d, pts[best])) best = i;
        out.push_back({pts[best], d});
      }
  return out;
}

}  // namespace

TrimHull trim_hull(const Part& part, double plate_mm, double tol, size_t max_facets) {
  TrimHull out;
  const std::vector<PaintedFace> faces = painted_faces(part);
  if (faces.empty()) {
    out.reason = "no painted face";
    return out;
  }
  // Each painted vertex once (a corner repeated by its ~6 faces made the
  // hulls of a fine mesh's patches 6 x the work), in the order first met.
  std::vector<Vec3> pts;
  std::vector<char> seen(part.mesh.positions.size(), 0);
  Vec3 mean{0, 0, 0};
  for (const PaintedFace& f : faces) {
    for (int k = 0; k < 3; ++k)
      if (!seen[f.vertex[k]]) {
        seen[f.vertex[k]] = 1;
        pts.push_back(f.corner[k]);
      }
    mean = add(mean, scale(f.normal, f.area));
  }
  bool flat = normalize(mean);
  for (const Vec3& x : pts) flat = flat && std::fabs(dot(mean, sub(x, pts[0]))) <= tol;
  const size_t painted = pts.size();
  bool too_many = false;
  if (flat) {
    for (size_t i = 0; i < painted; ++i) pts.push_back(sub(pts[i], scale(mean, plate_mm)));
  } else {
    const std::vector<Plane> first = hull_facets(pts, tol, max_facets, &too_many);
    for (const Plane& facet : too_many ? std::vector<Plane>{} : first)
      for (const PaintedFace& f : faces) {
        if (!(dot(f.normal, facet.normal) < 0)) continue;
        bool on = true;
        for (const Vec3& x : f.corner) on = on && std::fabs(dot(facet.normal, sub(x, facet.anchor))) <= tol;
        if (!on) continue;
        ++out.plates;
        for (const Vec3& x : f.corner) pts.push_back(add(x, scale(facet.normal, plate_mm)));
      }
  }
  out.flat = flat;
  out.box = bounding_box(pts);
  if (!too_many) out.facets = hull_facets(pts, tol, max_facets, &too_many);
  if (out.facets.empty() && !too_many) {
    out.reason = "the painting spans no hull";
  } else if (too_many) {
    out.facets = dop_facets(pts);  // a curved patch: its 26-DOP, which holds the hull
    out.dop = true;
  }
  return out;
}

}  // namespace volseg::extract
