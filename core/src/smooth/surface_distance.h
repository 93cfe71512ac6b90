// Distance to the outer surface (Algorithm 1's F_o), from a CGAL AABB tree
// kept behind this class so that only surface_distance.cpp includes CGAL's tree.
#pragma once

#include <memory>

#include "volseg/mesh.h"

namespace volseg::smooth {

class SurfaceDistance {
 public:
  SurfaceDistance();
  ~SurfaceDistance();
  // Builds the tree over the surface's non-degenerate faces. Throws what CGAL throws.
  void build(const TriMesh& surface);
  // Distance from p to the surface; infinity before build() or without faces.
  // Safe to call concurrently after build().
  double operator()(const Vec3& p) const;

 private:
  struct Tree;
  std::unique_ptr<Tree> tree_;
};

}  // namespace volseg::smooth
