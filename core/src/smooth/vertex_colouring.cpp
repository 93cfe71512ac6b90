// Classes of an interface's free vertices whose genes the per-vertex DE may
// set side by side: two vertices share an Eq. 11 term (a triangle, or the
// |d_j| of a free vertex next to both) only if they are neighbours or have a
// free common neighbour, so no two vertices of one colour are. Greedy in
// local-id order: the same colours on every run and thread count.
#include <algorithm>

#include "smooth/interface_mesh.h"

namespace volseg::smooth {

void colour_free_vertices(IfaceMesh& m) {
  const size_t n = m.global.size();
  m.colour.assign(n, kNone);
  std::vector<uint8_t> is_free(n, 0);
  for (uint32_t v : m.free) is_free[v] = 1;
  std::vector<uint32_t> used;  // used[c] == v + 1: colour c is taken near v
  uint32_t colours = 0;
  for (uint32_t v : m.free) {
    auto take = [&](uint32_t u) {
      if (u != v && m.colour[u] != kNone) used[m.colour[u]] = v + 1;
    };
    for (uint32_t k = m.adj_off[v]; k < m.adj_off[v + 1]; ++k) {
      const uint32_t j = m.adj[k];
      take(j);
      if (!is_free[j]) continue;
      for (uint32_t l = m.adj_off[j]; l < m.adj_off[j + 1]; ++l) take(m.adj[l]);
    }
    uint32_t c = 0;
    while (c < colours && used[c] == v + 1) ++c;
    if (c == colours) ++colours, used.push_back(0);
    m.colour[v] = c;
  }
  // CSR of the classes, each in local-id order.
  m.colour_off.assign(colours + 1, 0);
  for (uint32_t v : m.free) m.colour_off[m.colour[v] + 1]++;
  for (uint32_t c = 0; c < colours; ++c) m.colour_off[c + 1] += m.colour_off[c];
  m.by_colour.resize(m.free.size());
  std::vector<uint32_t> fill(m.colour_off.begin(), m.colour_off.end() - 1);
  for (uint32_t v : m.free) m.by_colour[fill[m.colour[v]]++] = v;
}

}  // namespace volseg::smooth
