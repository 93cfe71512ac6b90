// Orientation of one part for printing (plate.h): its largest planar
// interface face-down, else the hull direction with the least overhang.
#include <CGAL/Exact_predicates_inexact_constructions_kernel.h>
#include <CGAL/Surface_mesh.h>
#include <CGAL/convex_hull_2.h>
#include <CGAL/convex_hull_3.h>

#include <algorithm>
#include <cmath>
#include <numeric>

#include "detail/vec3_ops.h"
#include "plate/plate_steps.h"

namespace volseg {

double overhang_area(const TriMesh& mesh, const Vec3& down, double overhang_angle_deg,
                     double bed_tol) {
  double lowest = -INFINITY;  // the largest height along down
  for (const Vec3& x : mesh.positions) lowest = std::max(lowest, dot(down, x));
  const double s = std::sin(overhang_angle_deg * M_PI / 180);
  double area = 0;
  for (const Tri& t : mesh.triangles) {
    Vec3 n = cross(sub(mesh.positions[t[1]], mesh.positions[t[0]]),
                   sub(mesh.positions[t[2]], mesh.positions[t[0]]));
    const double a = norm(n) / 2;
    if (!normalize(n) || dot(n, down) <= s) continue;
    bool on_bed = true;
    for (uint32_t v : t) on_bed = on_bed && dot(down, mesh.positions[v]) >= lowest - bed_tol;
    if (!on_bed) area += a;
  }
  return area;
}

namespace plate {
namespace {

using K = CGAL::Exact_predicates_inexact_constructions_kernel;

struct Faces {
  std::vector<Vec3> normal;  // unit (0 for a degenerate face)
  std::vector<double> area;
  double total_area = 0;
};

Faces face_geometry(const TriMesh& m) {
  Faces f;
  for (const Tri& t : m.triangles) {
    Vec3 n = cross(sub(m.positions[t[1]], m.positions[t[0]]), sub(m.positions[t[2]], m.positions[t[0]]));
    const double a = norm(n) / 2;
    if (!normalize(n)) n = {0, 0, 0};
    f.normal.push_back(n);
    f.area.push_back(a);
    f.total_area += a;
  }
  return f;
}

// The largest supporting plane of interface faces (outward normal n: the
// part lies on the side -n), as an orientation; criterion empty if none.
Orientation planar_interface(const TriMesh& m, const std::vector<int32_t>& nb, const Faces& f,
                             const PlateOptions& o, double tol) {
  std::vector<uint32_t> order;
  for (uint32_t i = 0; i < m.triangles.size(); ++i)
    if (nb[i] >= 0 && f.area[i] > 0) order.push_back(i);
  std::sort(order.begin(), order.end(), [&](uint32_t a, uint32_t b) { return f.area[a] > f.area[b]; });
  const double cos_a = std::cos(o.plane_angle_deg * M_PI / 180);
  std::vector<char> taken(m.triangles.size(), 0);
  Orientation best;
  constexpr int kSeeds = 256;  // planes tried, largest seed faces first
  int seeds = 0;
  for (uint32_t seed : order) {
    if (taken[seed]) continue;
    if (++seeds > kSeeds) break;
    Vec3 n = f.normal[seed];
    double d = dot(n, m.positions[m.triangles[seed][0]]);
    double area = 0;
    for (int pass = 0; pass < 2; ++pass) {  // the seed's plane, then the members' mean plane
      Vec3 sum_n{0, 0, 0};
      double sum_d = 0;
      area = 0;
      for (uint32_t g : order) {
        if (taken[g] || dot(f.normal[g], n) < cos_a) continue;
        bool on = true;
        for (uint32_t v : m.triangles[g]) on = on && std::fabs(dot(n, m.positions[v]) - d) <= tol;
        if (!on) continue;
        if (pass == 1) taken[g] = 1;
        area += f.area[g];
        sum_n = add(sum_n, scale(f.normal[g], f.area[g]));
        const Tri& t = m.triangles[g];
        sum_d += f.area[g] * (dot(n, m.positions[t[0]]) + dot(n, m.positions[t[1]]) + dot(n, m.positions[t[2]])) / 3;
      }
      if (pass == 0 && area > 0 && normalize(sum_n)) n = sum_n, d = sum_d / area;
    }
    taken[seed] = 1;
    if (area < o.planar_min_fraction * f.total_area || area <= best.value) continue;
    bool supporting = true;  // the whole part on the inner side: it rests on the plane
    for (const Vec3& x : m.positions) supporting = supporting && dot(n, x) <= d + tol;
    if (supporting) best = {n, "planar_interface", area};
  }
  return best;
}

// Candidate down directions: the convex hull's facet normals, largest facet
// area first, merged within 1°, then the six axes.
std::vector<Vec3> hull_directions(const TriMesh& m, int limit) {
  std::vector<std::pair<double, Vec3>> facets;
  try {
    std::vector<K::Point_3> pts;
    pts.reserve(m.positions.size());
    for (const Vec3& x : m.positions) pts.emplace_back(x[0], x[1], x[2]);
    CGAL::Surface_mesh<K::Point_3> hull;
    CGAL::convex_hull_3(pts.begin(), pts.end(), hull);
    for (auto fd : hull.faces()) {
      std::vector<Vec3> c;
      for (auto v : CGAL::vertices_around_face(hull.halfedge(fd), hull)) {
        const auto& p = hull.point(v);
        c.push_back({p.x(), p.y(), p.z()});
      }
      if (c.size() != 3) continue;
      Vec3 n = cross(sub(c[1], c[0]), sub(c[2], c[0]));
      const double a = norm(n) / 2;
      if (normalize(n)) facets.push_back({a, n});
    }
  } catch (...) {
    facets.clear();  // a flat point set: the axes only
  }
  std::sort(facets.begin(), facets.end(), [](const auto& a, const auto& b) { return a.first > b.first; });
  std::vector<Vec3> out;
  const double cos1 = std::cos(M_PI / 180);
  for (const auto& [a, n] : facets) {
    if (static_cast<int>(out.size()) >= limit) break;
    bool near = false;
    for (const Vec3& k : out) near = near || dot(k, n) > cos1;
    if (!near) out.push_back(n);
  }
  for (const Vec3& axis : {Vec3{0, 0, -1}, Vec3{0, 0, 1}, Vec3{1, 0, 0}, Vec3{-1, 0, 0},
                           Vec3{0, 1, 0}, Vec3{0, -1, 0}})
    out.push_back(axis);
  return out;
}

// Area of the faces lying on the bed when resting along down.
double contact_area(const TriMesh& m, const Faces& f, const Vec3& down, double tol) {
  double lowest = -INFINITY;
  for (const Vec3& x : m.positions) lowest = std::max(lowest, dot(down, x));
  double area = 0;
  for (size_t i = 0; i < m.triangles.size(); ++i) {
    bool on = true;
    for (uint32_t v : m.triangles[i]) on = on && dot(down, m.positions[v]) >= lowest - tol;
    if (on) area += f.area[i];
  }
  return area;
}

}  // namespace

Orientation choose_orientation(const TriMesh& m, const std::vector<int32_t>& nb,
                               const PlateOptions& o) {
  const Faces f = face_geometry(m);
  const double tol = o.plane_tol_mm;
  if (Orientation p = planar_interface(m, nb, f, o, tol); !p.criterion.empty()) return p;
  Orientation best{{0, 0, -1}, "least_overhang", INFINITY};
  double best_contact = 0;
  for (const Vec3& d : hull_directions(m, o.hull_directions)) {
    const double over = overhang_area(m, d, o.overhang_angle_deg, tol);
    const double slack = 1e-9 * f.total_area;  // ties: the larger contact with the bed
    if (over < best.value - slack ||
        (over <= best.value + slack && contact_area(m, f, d, tol) > best_contact)) {
      best.down = d;
      best.value = over;
      best_contact = contact_area(m, f, d, tol);
    }
  }
  return best;
}

double footprint_turn(const std::vector<Vec3>& points) {
  std::vector<K::Point_2> xy, hull;
  for (const Vec3& p : points) xy.emplace_back(p[0], p[1]);
  CGAL::convex_hull_2(xy.begin(), xy.end(), std::back_inserter(hull));
  double best_area = INFINITY, best_turn = 0;
  for (size_t i = 0; i < hull.size(); ++i) {  // an edge of the minimum rectangle lies on the hull
    const K::Point_2 &a = hull[i], &b = hull[(i + 1) % hull.size()];
    const double theta = std::atan2(b.y() - a.y(), b.x() - a.x());
    const double c = std::cos(-theta), s = std::sin(-theta);
    double x0 = INFINITY, x1 = -INFINITY, y0 = INFINITY, y1 = -INFINITY;
    for (const K::Point_2& p : hull) {
      const double x = c * p.x() - s * p.y(), y = s * p.x() + c * p.y();
      x0 = std::min(x0, x), x1 = std::max(x1, x), y0 = std::min(y0, y), y1 = std::max(y1, y);
    }
    const double area = (x1 - x0) * (y1 - y0);
    if (area < best_area * (1 - 1e-12)) {
      best_area = area;
      best_turn = (x1 - x0) >= (y1 - y0) ? -theta : -theta + M_PI / 2;
    }
  }
  return best_turn;
}

}  // namespace plate
}  // namespace volseg
