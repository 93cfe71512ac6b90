// The interior-point sweep of plan_check.h: CGAL's point-in-solid test
// (Side_of_triangle_mesh, ray parity on an AABB tree) on each part's surface.
#include "plan_check.h"

#include <CGAL/AABB_face_graph_triangle_primitive.h>
#include <CGAL/AABB_traits.h>
#include <CGAL/AABB_tree.h>
#include <CGAL/Exact_predicates_inexact_constructions_kernel.h>
#include <CGAL/Side_of_triangle_mesh.h>
#include <CGAL/Surface_mesh.h>

#include <memory>

namespace volseg::test {
namespace {

using K = CGAL::Exact_predicates_inexact_constructions_kernel;
using Point = K::Point_3;
using Mesh = CGAL::Surface_mesh<Point>;
using Tree = CGAL::AABB_tree<CGAL::AABB_traits<K, CGAL::AABB_face_graph_triangle_primitive<Mesh>>>;

// One part's closed surface with its tree, for "strictly inside" and distance.
struct Solid {
  Mesh mesh;
  std::unique_ptr<Tree> tree;
  std::unique_ptr<CGAL::Side_of_triangle_mesh<Mesh, K, CGAL::Default, Tree>> side;
  Vec3 lo{1e300, 1e300, 1e300}, hi{-1e300, -1e300, -1e300};

  explicit Solid(const Part& p) {
    std::vector<Mesh::Vertex_index> v;
    for (const Vec3& x : p.mesh.positions) {
      v.push_back(mesh.add_vertex(Point(x[0], x[1], x[2])));
      for (int k = 0; k < 3; ++k) lo[k] = std::min(lo[k], x[k]), hi[k] = std::max(hi[k], x[k]);
    }
    for (const Tri& t : p.mesh.triangles)
      EXPECT_NE(mesh.add_face(v[t[0]], v[t[1]], v[t[2]]), Mesh::null_face())
          << "part " << p.index << " is not a manifold surface";
    tree = std::make_unique<Tree>(faces(mesh).first, faces(mesh).second, mesh);
    tree->accelerate_distance_queries();
    side = std::make_unique<CGAL::Side_of_triangle_mesh<Mesh, K, CGAL::Default, Tree>>(*tree);
  }
  bool strictly_inside(const Vec3& x) const {
    for (int k = 0; k < 3; ++k)
      if (x[k] <= lo[k] || x[k] >= hi[k]) return false;
    return (*side)(Point(x[0], x[1], x[2])) == CGAL::ON_BOUNDED_SIDE;
  }
  double distance(const Vec3& x) const {
    return std::sqrt(CGAL::to_double(tree->squared_distance(Point(x[0], x[1], x[2]))));
  }
};

double median_edge(const Part& p) {
  std::vector<double> e;
  for (const Tri& t : p.mesh.triangles)
    for (int k = 0; k < 3; ++k) {
      const Vec3 &a = p.mesh.positions[t[k]], &b = p.mesh.positions[t[(k + 1) % 3]];
      const Vec3 ab{b[0] - a[0], b[1] - a[1], b[2] - a[2]};
      e.push_back(std::sqrt(plan_dot(ab, ab)));
    }
  if (e.empty()) return 0;
  std::nth_element(e.begin(), e.begin() + static_cast<std::ptrdiff_t>(e.size() / 2), e.end());
  return e[e.size() / 2];
}

// Points `depth` inside the part under each face (its centroid and three
// points toward its corners, moved along the inward normal), kept when they
// are strictly inside the solid and at least depth / 2 from its surface.
std::vector<Vec3> interior_points(const Part& p, const Solid& s, double depth) {
  std::vector<Vec3> out;
  const double w[4][3] = {{1. / 3, 1. / 3, 1. / 3}, {0.6, 0.2, 0.2}, {0.2, 0.6, 0.2}, {0.2, 0.2, 0.6}};
  for (const Tri& t : p.mesh.triangles) {
    const Vec3 &a = p.mesh.positions[t[0]], &b = p.mesh.positions[t[1]], &c = p.mesh.positions[t[2]];
    const Vec3 u{b[0] - a[0], b[1] - a[1], b[2] - a[2]}, v{c[0] - a[0], c[1] - a[1], c[2] - a[2]};
    Vec3 n{u[1] * v[2] - u[2] * v[1], u[2] * v[0] - u[0] * v[2], u[0] * v[1] - u[1] * v[0]};
    const double len = std::sqrt(plan_dot(n, n));
    if (!(len > 0)) continue;
    for (const auto& wk : w) {
      Vec3 x;
      for (int k = 0; k < 3; ++k) x[k] = wk[0] * a[k] + wk[1] * b[k] + wk[2] * c[k] - depth * n[k] / len;
      if (s.strictly_inside(x) && s.distance(x) >= 0.5 * depth) out.push_back(x);
    }
  }
  return out;
}

}  // namespace

SweepPenetration sampled_sweep_penetration(const PartSet& set, uint32_t part, const Vec3& dir,
                                           const std::vector<uint32_t>& remaining, double step,
                                           double distance, double depth_rel) {
  SweepPenetration out;
  const double len = std::sqrt(plan_dot(dir, dir));
  const Vec3 d{dir[0] / len, dir[1] / len, dir[2] / len};
  const Part& moving = set.parts[part];
  out.depth = depth_rel * median_edge(moving);
  const Solid mover(moving);
  const std::vector<Vec3> own = interior_points(moving, mover, out.depth);
  std::vector<std::unique_ptr<Solid>> fixed;
  std::vector<std::vector<Vec3>> theirs;
  double p_min = 1e300, r_max = -1e300;
  for (const Vec3& x : moving.mesh.positions) p_min = std::min(p_min, plan_dot(x, d));
  for (uint32_t r : remaining) {
    fixed.push_back(std::make_unique<Solid>(set.parts[r]));
    theirs.push_back(interior_points(set.parts[r], *fixed.back(), out.depth));
    for (const Vec3& x : set.parts[r].mesh.positions) r_max = std::max(r_max, plan_dot(x, d));
  }
  out.samples = own.size();
  for (const auto& q : theirs) out.samples += q.size();
  distance = std::min(distance, r_max - p_min + step);
  for (double t = step; t <= distance && out.first_step == 0; t += step) {
    // The moving part's points, moved, in a remaining part; a remaining
    // part's points in the moving part, moved (one it would swallow).
    for (const Vec3& x : own)
      for (const auto& s : fixed) out.points += s->strictly_inside({x[0] + t * d[0], x[1] + t * d[1], x[2] + t * d[2]});
    for (const auto& q : theirs)
      for (const Vec3& x : q) out.points += mover.strictly_inside({x[0] - t * d[0], x[1] - t * d[1], x[2] - t * d[2]});
    if (out.points > 0) out.first_step = t;
  }
  return out;
}

}  // namespace volseg::test
