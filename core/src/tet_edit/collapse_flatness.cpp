// The collapse's flatness rule (tet_edit/collapse.h): every tet a collapse
// changes stays positive and not flat. Part of the Collapser
// (tet_edit/collapser.h).
#include <CGAL/Exact_predicates_inexact_constructions_kernel.h>

#include <algorithm>
#include <cmath>
#include <limits>

#include "detail/vec3_ops.h"
#include "tet_edit/collapser.h"

namespace volseg::tet_edit::detail {

using K = CGAL::Exact_predicates_inexact_constructions_kernel;

// Every tet at a without b, with b for a, is positive (exact predicate) and
// not flat (flat_enough: each corner at least kFlatFraction of the longest
// edge off the plane of its opposite face, or, for a tet the cuts made
// flatter than that, at least half as high as it was and above a hard floor).
// A positive sign alone let tets of 1e-20 mm³ through
// (457 below 1e-9 mm on the fine elephant, 10 without the collapse), whose
// needle faces any rounding turns over: a float32 file, or a part moved along
// its direction (the tests' sampled sweep found such a part's own faces
// crossing once its coordinates were translated by 24 mm).
bool Collapser::stays_positive(uint32_t a, uint32_t b) const {
  for (uint32_t t : star_[a])
    if (!has(m_.tets[t], b) && !moved_ok(t, a, b)) return false;
  return true;
}

// Tet t at a (without b), with b for a, is positive and not flat.
bool Collapser::moved_ok(uint32_t t, uint32_t a, uint32_t b) const {
  const auto& tt = m_.tets[t];
  std::array<K::Point_3, 4> p;
  std::array<Vec3, 4> before, after;
  for (int k = 0; k < 4; ++k) {
    before[k] = m_.positions[tt[k]];
    after[k] = m_.positions[tt[k] == a ? b : tt[k]];
    p[k] = K::Point_3(after[k][0], after[k][1], after[k][2]);
  }
  return CGAL::orientation(p[0], p[1], p[2], p[3]) == CGAL::POSITIVE && flat_enough(before, after);
}

// The least distance of a corner from the plane of the face opposite it.
double Collapser::min_height(const std::array<Vec3, 4>& x) {
  double h = std::numeric_limits<double>::infinity();
  for (int k = 0; k < 4; ++k) {
    const Vec3& o = x[kTetFace[k][0]];
    const Vec3 n = cross(sub(x[kTetFace[k][1]], o), sub(x[kTetFace[k][2]], o));
    const double len = norm(n);
    h = std::min(h, len > 0 ? std::fabs(dot(sub(x[k], o), n)) / len : 0.0);
  }
  return h;
}

// A tet the cuts left flatter than the floor may lose up to half of its
// least height in one collapse, down to kHardFraction of its longest edge
// (seven orders of magnitude above double rounding). "No flatter at all"
// refused every collapse in the clusters of vertices 1e-10 to 1e-7 mm apart
// that exact cuts leave, for heights lost in the fourth digit: on the
// 300k-tet elephant two such vertices stayed 6e-11 mm apart (one point in
// float32), their interface faces degenerate in the part files.
constexpr double kHardFraction = 1e-9;
constexpr double kShrink = 0.5;

double Collapser::longest_edge(const std::array<Vec3, 4>& x) {
  double longest = 0;
  for (int e = 0; e < 6; ++e) longest = std::max(longest, norm(sub(x[kEdge[e][0]], x[kEdge[e][1]])));
  return longest;
}

// The floor under a tet's heights.
double Collapser::floor_of(const std::array<Vec3, 4>& x) { return kFlatFraction * longest_edge(x); }

// The changed tet `after` (was `before`) is not too flat: at the floor, or no
// flatter than it was, or (a tet the cuts left below the floor) at least half
// as high as it was and above the hard floor.
bool Collapser::flat_enough(const std::array<Vec3, 4>& before, const std::array<Vec3, 4>& after) {
  const double h = min_height(after), was = min_height(before);
  if (h >= std::min(floor_of(after), was)) return true;
  return h >= kShrink * was && h >= kHardFraction * longest_edge(after);
}

}  // namespace volseg::tet_edit::detail
