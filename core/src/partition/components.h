// Face-connected components of equal-region tets (islands and split parts).
#pragma once

#include <cstdint>
#include <vector>

#include "partition/topology.h"

namespace volseg::detail {

// Face-connected components of equal-region tets.
struct Components {
  std::vector<uint32_t> of_tet;                        // #T component id
  std::vector<uint32_t> region, size, fixed_count, first_tet;
  std::vector<uint32_t> start, tets;                   // tets of each component (CSR)

  uint32_t count() const { return static_cast<uint32_t>(region.size()); }
};

void compute_components(const TetMesh& mesh, const TetTopology& topo, const std::vector<uint32_t>& tet_region,
                        Components& c);

}  // namespace volseg::detail
