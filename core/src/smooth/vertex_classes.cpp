// The vertex roles of smoothing (smoother.h, Role): outer, free (one
// interface), junction (two or more), frozen (in a non-positive input tet);
// the input tets' volumes and the vertex -> tets lists the guards use.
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
  // The volumes and exact signs in parallel, the roles they change in tet order.
  vol0_.resize(tets_.tets.size());
  std::vector<uint8_t> positive(tets_.tets.size());
  for_each(tets_.tets.size(), [&](size_t t) {
    const auto& q = tets_.tets[t];
    vol0_[t] = dot(sub(pos_[q[1]], pos_[q[0]]), cross(sub(pos_[q[2]], pos_[q[0]]), sub(pos_[q[3]], pos_[q[0]]))) / 6;
    positive[t] = vol0_[t] > 0 && positively_oriented(pos_[q[0]], pos_[q[1]], pos_[q[2]], pos_[q[3]]);
  });
  for (size_t t = 0; t < tets_.tets.size(); ++t) {
    if (positive[t]) continue;
    stats_.degenerate_tets++;
    for (uint32_t v : tets_.tets[t])
      if (role_[v] != kOuter) role_[v] = kFrozen;
  }
  // vertex -> tets
  vt_off_.assign(n + 1, 0);
  for (const auto& q : tets_.tets)
    for (uint32_t v : q) vt_off_[v + 1]++;
  for (size_t v = 0; v < n; ++v) vt_off_[v + 1] += vt_off_[v];
  vt_.resize(vt_off_[n]);
  std::vector<uint32_t> fill(vt_off_.begin(), vt_off_.end() - 1);
  for (uint32_t t = 0; t < tets_.tets.size(); ++t)
    for (uint32_t v : tets_.tets[t]) vt_[fill[v]++] = t;
}

}  // namespace volseg::smooth
