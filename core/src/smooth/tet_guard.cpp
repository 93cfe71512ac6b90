// The inversion guard's tet test (tet_guard.h): per movable vertex, its tets'
// corners and volume floors; the sign filtered before CGAL's exact predicate.
#include "smooth/tet_guard.h"

#include <tbb/blocked_range.h>
#include <tbb/enumerable_thread_specific.h>
#include <tbb/parallel_for.h>

#include <cmath>

#include "detail/vec3_ops.h"
#include "smooth/smoother.h"

namespace volseg::smooth {

bool positive_given_det(const Vec3& a, const Vec3& b, const Vec3& c, const Vec3& d, double det) {
  // det = ba . (ca x da) from rounded differences: the form of Shewchuk's
  // orient3d, whose error is below (7 + 56 eps) eps ~ 7.8e-16 times the
  // permanent (the same sum of products in absolute values). 1e-14 leaves a
  // wide margin; below 1e-200 an underflow could hide in the products.
  const Vec3 ba = sub(b, a), ca = sub(c, a), da = sub(d, a);
  using std::fabs;
  const double permanent = fabs(ba[0]) * (fabs(ca[1] * da[2]) + fabs(ca[2] * da[1])) +
                           fabs(ba[1]) * (fabs(ca[2] * da[0]) + fabs(ca[0] * da[2])) +
                           fabs(ba[2]) * (fabs(ca[0] * da[1]) + fabs(ca[1] * da[0]));
  if (permanent > 1e-200 && det > 1e-14 * permanent) return true;
  return positively_oriented(a, b, c, d);
}

void TetGuard::build(const TetMesh& tets, const std::vector<Vec3>& positions, const std::vector<uint8_t>& movable,
                     double min_volume_ratio) {
  const size_t n = positions.size();
  off_.assign(n + 1, 0);
  for (const auto& q : tets.tets)
    for (uint32_t v : q)
      if (movable[v]) off_[v + 1]++;
  for (size_t v = 0; v < n; ++v) off_[v + 1] += off_[v];
  around_.resize(off_[n]);
  std::vector<uint32_t> fill(off_.begin(), off_.end() - 1);
  for (const auto& q : tets.tets) {
    bool any = false;
    for (uint32_t v : q) any |= movable[v] != 0;
    if (!any) continue;
    const Vec3 &a = positions[q[0]], &b = positions[q[1]], &c = positions[q[2]], &d = positions[q[3]];
    const double vol = dot(sub(b, a), cross(sub(c, a), sub(d, a))) / 6;
    const GuardTet g{q, min_volume_ratio * vol};
    for (uint32_t v : q)
      if (movable[v]) around_[fill[v]++] = g;
  }
}

bool TetGuard::ok(const GuardTet& g, const std::vector<Vec3>& p) {
  const Vec3 &a = p[g.q[0]], &b = p[g.q[1]], &c = p[g.q[2]], &d = p[g.q[3]];
  const double det = dot(sub(b, a), cross(sub(c, a), sub(d, a)));
  if (!(det / 6 > g.min_volume)) return false;
  // Exact sign: a positive tet in floating point that is flat in exact arithmetic would
  // give parts that touch.
  return positive_given_det(a, b, c, d, det);
}

void TetGuard::failing(const std::vector<uint32_t>& verts, const std::vector<Vec3>& p, std::vector<uint8_t>& in_verts,
                       bool parallel, std::vector<uint32_t>& bad) const {
  for (uint32_t v : verts) in_verts[v] = 1;
  auto first_in_verts = [&](const GuardTet& g) {
    for (uint32_t u : g.q)
      if (in_verts[u]) return u;
    return kNone;
  };
  tbb::enumerable_thread_specific<std::vector<uint32_t>> local;
  auto range = [&](size_t b, size_t e) {
    std::vector<uint32_t>& out = local.local();
    for (size_t i = b; i < e; ++i) {
      const uint32_t v = verts[i];
      for (uint32_t k = off_[v]; k < off_[v + 1]; ++k)
        if (first_in_verts(around_[k]) == v && !ok(around_[k], p)) out.push_back(k);
    }
  };
  if (parallel && verts.size() > 256)
    tbb::parallel_for(tbb::blocked_range<size_t>(0, verts.size(), 256),
                      [&](const tbb::blocked_range<size_t>& r) { range(r.begin(), r.end()); });
  else
    range(0, verts.size());
  bad.clear();
  for (const std::vector<uint32_t>& l : local) bad.insert(bad.end(), l.begin(), l.end());
  for (uint32_t v : verts) in_verts[v] = 0;
}

}  // namespace volseg::smooth
