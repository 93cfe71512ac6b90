#include "smooth/surface_distance.h"

#include <CGAL/AABB_traits.h>
#include <CGAL/AABB_tree.h>
#include <CGAL/AABB_triangle_primitive.h>
#include <CGAL/Exact_predicates_inexact_constructions_kernel.h>

#include <cmath>
#include <limits>
#include <optional>
#include <vector>

namespace volseg::smooth {
namespace {

using K = CGAL::Exact_predicates_inexact_constructions_kernel;
using Triangles = std::vector<K::Triangle_3>;
using Primitive = CGAL::AABB_triangle_primitive<K, Triangles::const_iterator>;
using AabbTree = CGAL::AABB_tree<CGAL::AABB_traits<K, Primitive>>;

}  // namespace

struct SurfaceDistance::Tree {
  Triangles tris;
  std::optional<AabbTree> tree;
};

SurfaceDistance::SurfaceDistance() = default;
SurfaceDistance::~SurfaceDistance() = default;

void SurfaceDistance::build(const TriMesh& input) {
  tree_ = std::make_unique<Tree>();
  Triangles& input_tris = tree_->tris;
  input_tris.reserve(input.triangles.size());
  for (const Tri& t : input.triangles) {
    const Vec3 &a = input.positions[t[0]], &b = input.positions[t[1]], &c = input.positions[t[2]];
    K::Triangle_3 tri(K::Point_3(a[0], a[1], a[2]), K::Point_3(b[0], b[1], b[2]),
                      K::Point_3(c[0], c[1], c[2]));
    if (!tri.is_degenerate()) input_tris.push_back(tri);
  }
  tree_->tree.emplace(input_tris.begin(), input_tris.end());
  tree_->tree->build();
  tree_->tree->accelerate_distance_queries();
  // First query builds the internal search tree before any parallel query.
  if (!input_tris.empty()) (void)tree_->tree->squared_distance(input_tris[0].vertex(0));
}

double SurfaceDistance::operator()(const Vec3& p) const {
  if (!tree_ || !tree_->tree || tree_->tris.empty()) return std::numeric_limits<double>::infinity();
  return std::sqrt(tree_->tree->squared_distance(K::Point_3(p[0], p[1], p[2])));
}

}  // namespace volseg::smooth
