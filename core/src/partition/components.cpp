#include "partition/components.h"

namespace volseg::detail {

void compute_components(const TetMesh& m, const TetTopology& topo, const std::vector<uint32_t>& reg,
                        Components& c) {
  const uint32_t nt = static_cast<uint32_t>(m.tets.size());
  c.of_tet.assign(nt, kNoRegion);
  c.region.clear();
  c.size.clear();
  c.fixed_count.clear();
  c.first_tet.clear();
  std::vector<uint32_t> stack;
  for (uint32_t seed = 0; seed < nt; ++seed) {
    if (c.of_tet[seed] != kNoRegion) continue;
    const uint32_t id = c.count();
    c.region.push_back(reg[seed]);
    c.first_tet.push_back(seed);
    uint32_t size = 0, fixed = 0;
    c.of_tet[seed] = id;
    stack.assign(1, seed);
    while (!stack.empty()) {
      const uint32_t t = stack.back();
      stack.pop_back();
      ++size;
      fixed += topo.fixed[t] != kNoRegion;
      for (int f = 0; f < 4; ++f) {
        const int32_t nb = m.neighbors[t][f];
        if (nb < 0 || c.of_tet[nb] != kNoRegion || reg[nb] != reg[seed]) continue;
        c.of_tet[nb] = id;
        stack.push_back(static_cast<uint32_t>(nb));
      }
    }
    c.size.push_back(size);
    c.fixed_count.push_back(fixed);
  }
  c.start.assign(c.count() + 1, 0);
  for (uint32_t t = 0; t < nt; ++t) ++c.start[c.of_tet[t] + 1];
  for (uint32_t i = 0; i < c.count(); ++i) c.start[i + 1] += c.start[i];
  c.tets.resize(nt);
  std::vector<uint32_t> fill(c.start.begin(), c.start.end() - 1);
  for (uint32_t t = 0; t < nt; ++t) c.tets[fill[c.of_tet[t]]++] = t;
}

}  // namespace volseg::detail
