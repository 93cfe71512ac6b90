// The vertex roles of smoothing (smoother.h, Role): outer, free (one
// interface), junction (two or more), frozen (in a non-positive input tet);
// the input tets' signs and the guard's tet lists.
#include "detail/vec3_ops.h"
#include "smooth/smoother.h"

namespace volseg::smooth {

void Smoother::classify() {
  const size_t n = pos_.size();
  role_.assign(n, kInterior);
  owner_.assign(n, kNone);
  // Outer: any vertex of an outer face (tet-mesh boundary or a part's outer face).
  for (const BoundaryFace& bf : tets_.boundary)
    for (int k = 0; k < 3; ++k) role_[tets_.tets[bf.tet][kTetFace[bf.local][k]]] = kOuter;
  for (const Part& p : ps_.parts)
    for (size_t f = 0; f < p.mesh.triangles.size(); ++f)
      if (p.face_neighbor[f] < 0)
        for (uint32_t v : p.mesh.triangles[f]) role_[p.global_vertex[v]] = kOuter;
  // Interfaces per vertex.
  std::vector<uint32_t> count(n, 0), last(n, kNone);
  for (size_t i = 0; i < ps_.interfaces.size(); ++i)
    for (const Tri& t : ps_.interfaces[i].triangles)
      for (uint32_t v : t)
        if (last[v] != i) last[v] = static_cast<uint32_t>(i), count[v]++;
  for (size_t v = 0; v < n; ++v) {
    if (role_[v] == kOuter || count[v] == 0) continue;
    if (count[v] == 1) {
      role_[v] = kFree;
      owner_[v] = last[v];
    } else {
      role_[v] = kJunctionFixed;
    }
  }
  // Vertices of non-positive tets never move: the tiling argument needs positive tets.
  // The exact signs in parallel, the roles they change in tet order.
  std::vector<uint8_t> positive(tets_.tets.size());
  for_each(tets_.tets.size(), [&](size_t t) {
    const auto& q = tets_.tets[t];
    const Vec3 &a = pos_[q[0]], &b = pos_[q[1]], &c = pos_[q[2]], &d = pos_[q[3]];
    const double det = dot(sub(b, a), cross(sub(c, a), sub(d, a)));
    positive[t] = det / 6 > 0 && positive_given_det(a, b, c, d, det);
  });
  for (size_t t = 0; t < tets_.tets.size(); ++t) {
    if (positive[t]) continue;
    stats_.degenerate_tets++;
    for (uint32_t v : tets_.tets[t])
      if (role_[v] != kOuter) role_[v] = kFrozen;
  }
}

// The guard's tet lists, for every vertex a move list can hold: free,
// junction-curve and (relax_interior) interior vertices.
void Smoother::build_guard() {
  std::vector<uint8_t> movable(pos_.size());
  for (size_t v = 0; v < pos_.size(); ++v)
    movable[v] = role_[v] == kFree || role_[v] == kJunctionCurve || (o_.relax_interior && role_[v] == kInterior);
  guard_.build(tets_, pos_, movable, o_.min_volume_ratio);
  in_check_.assign(pos_.size(), 0);
}

}  // namespace volseg::smooth
