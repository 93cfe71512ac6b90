// The inversion guard's tet test (guards.cpp): each tet around a moved vertex
// must stay positive in exact arithmetic and keep min_volume_ratio of its
// input volume. The tets are stored again per movable vertex (their corners
// and volume floor side by side, in the vertex's order), so a check reads one
// contiguous list instead of vertex -> tet -> corners -> volume; and the exact
// sign is only asked for when a floating-point error bound cannot settle it.
#pragma once

#include <array>
#include <cstdint>
#include <vector>

#include "volseg/mesh.h"
#include "volseg/tet_mesh.h"

namespace volseg::smooth {

struct GuardTet {
  std::array<uint32_t, 4> q;  // the tet's corners, in the input's order
  double min_volume;          // min_volume_ratio * the input volume
};

// Exactly CGAL's orientation(a, b, c, d) == POSITIVE, given
// det = dot(b - a, cross(c - a, d - a)) computed in that order: a positive det
// above its rounding error bound answers without CGAL.
bool positive_given_det(const Vec3& a, const Vec3& b, const Vec3& c, const Vec3& d, double det);

class TetGuard {
 public:
  // The tets around every vertex with movable[v] != 0; positions: the input's.
  void build(const TetMesh& tets, const std::vector<Vec3>& positions, const std::vector<uint8_t>& movable,
             double min_volume_ratio);
  // Tet g at positions p: positive and above its volume floor (what the guard accepts).
  static bool ok(const GuardTet& g, const std::vector<Vec3>& p);
  // The tets around verts (vertices given to build as movable, no repeats)
  // that fail ok(), each once, as indices into tet(): a tet is checked from
  // the first of its corners in verts. in_verts: one zero byte per vertex on
  // entry and on return (the membership marks). Any order (parallel); the
  // set does not depend on the thread count.
  void failing(const std::vector<uint32_t>& verts, const std::vector<Vec3>& p, std::vector<uint8_t>& in_verts,
               bool parallel, std::vector<uint32_t>& bad) const;
  const GuardTet& tet(uint32_t index) const { return around_[index]; }

 private:
  std::vector<uint32_t> off_;     // vertex -> its range in around_
  std::vector<GuardTet> around_;
};

}  // namespace volseg::smooth
