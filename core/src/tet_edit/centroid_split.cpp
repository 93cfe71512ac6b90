#include "tet_edit/centroid_split.h"

#include <algorithm>

namespace volseg::tet_edit {

size_t split_at_centroids(TetMesh& m, std::vector<uint32_t> list, std::vector<uint32_t>& reg) {
  std::sort(list.begin(), list.end());
  list.erase(std::unique(list.begin(), list.end()), list.end());
  // Boundary record of each (tet, local face).
  std::vector<int64_t> record;
  if (!list.empty()) {
    record.assign(4 * m.tets.size(), -1);
    for (size_t i = 0; i < m.boundary.size(); ++i) record[4 * m.boundary[i].tet + m.boundary[i].local] = static_cast<int64_t>(i);
  }
  const bool has_labels = m.tet_labels.size() == m.tets.size();
  for (uint32_t t : list) {
    const std::array<uint32_t, 4> parent = m.tets[t];
    const std::array<int32_t, 4> nbs = m.neighbors[t];
    Vec3 c{0, 0, 0};
    for (uint32_t v : parent)
      for (int k = 0; k < 3; ++k) c[k] += 0.25 * m.positions[v][k];
    const uint32_t cv = static_cast<uint32_t>(m.positions.size());
    m.positions.push_back(c);
    std::array<uint32_t, 4> child{t, 0, 0, 0};
    for (int k = 1; k < 4; ++k) {
      child[k] = static_cast<uint32_t>(m.tets.size());
      m.tets.push_back(parent);
      m.neighbors.push_back({-1, -1, -1, -1});
      reg.push_back(reg[t]);
      if (has_labels) m.tet_labels.push_back(kNoLabel);
      for (int f = 0; f < 4; ++f) record.push_back(-1);
    }
    for (int k = 0; k < 4; ++k) {
      const uint32_t u = child[k];
      m.tets[u] = parent;
      m.tets[u][k] = cv;
      for (int j = 0; j < 4; ++j) m.neighbors[u][j] = j == k ? nbs[k] : static_cast<int32_t>(child[j]);
      if (nbs[k] >= 0) {  // the outside neighbour now sees sub-tet k
        for (int32_t& back : m.neighbors[nbs[k]])
          if (back == static_cast<int32_t>(t)) back = static_cast<int32_t>(u);
      }
      const int64_t b = record[4 * t + k];
      if (has_labels) m.tet_labels[u] = b >= 0 ? m.boundary[b].label : kNoLabel;
      if (b >= 0) {
        m.boundary[b].tet = u;
        if (u != t) record[4 * u + k] = b, record[4 * t + k] = -1;
      }
    }
  }
  return list.size();
}

}  // namespace volseg::tet_edit
