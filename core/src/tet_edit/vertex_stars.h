// The tets at a vertex of a tet mesh, and its outer vertices, for
// straightening (extract.cpp).
#pragma once

#include <algorithm>
#include <cstdint>
#include <unordered_map>
#include <vector>

#include "volseg/tet_mesh.h"

namespace volseg::tet_edit {

// The outer vertices, and the tets at a vertex, found when first asked for
// by a walk across the faces at the vertex from a tet that has it (a
// vertex's tets are connected through its faces: the input has no pinched
// vertices, and cuts keep that), listed by index as a pass over the tets
// would list them. Straightening asks about the few thousand vertices of
// blocking faces; a table for every vertex is a pass over all tets, 16 bytes
// a tet, after every carving or split. Moving vertices leaves it valid;
// reset() when the tets change.
class VertexStars {
 public:
  void reset(const TetMesh& tets) {
    outer_.assign(tets.positions.size(), 0);
    for (const BoundaryFace& bf : tets.boundary)
      for (int k = 0; k < 3; ++k) outer_[tets.tets[bf.tet][kTetFace[bf.local][k]]] = 1;
    stars_.clear();
  }
  bool outer(uint32_t v) const { return outer_[v] != 0; }
  // The tets at v; seed, a tet that has v, is needed only the first time.
  const std::vector<uint32_t>& at(const TetMesh& tets, uint32_t v, uint32_t seed) {
    std::vector<uint32_t>& s = stars_[v];  // unordered_map: references stay valid
    if (!s.empty()) return s;
    s.push_back(seed);
    for (size_t i = 0; i < s.size(); ++i)
      for (int f = 0; f < 4; ++f) {
        // The face opposite corner f has v unless v is that corner.
        const uint32_t t = s[i];
        if (tets.tets[t][f] == v) continue;
        const int32_t nb = tets.neighbors[t][f];
        if (nb >= 0 && std::find(s.begin(), s.end(), static_cast<uint32_t>(nb)) == s.end())
          s.push_back(static_cast<uint32_t>(nb));
      }
    std::sort(s.begin(), s.end());
    return s;
  }

 private:
  std::vector<char> outer_;
  std::unordered_map<uint32_t, std::vector<uint32_t>> stars_;
};

}  // namespace volseg::tet_edit
