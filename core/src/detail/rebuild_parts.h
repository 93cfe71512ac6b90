// Part extraction for a tet mesh this library has just edited (stage 4's
// cuts and region moves), where the caller already knows the mesh is
// consistent: detail::cut_region checks the conformity of what it makes.
#pragma once

#include <cstdint>
#include <vector>

#include "volseg/context.h"
#include "volseg/parts.h"
#include "volseg/result.h"
#include "volseg/tet_mesh.h"

namespace volseg::detail {

// extract_parts without its check that neighbours list each other back and
// share the face (random access over the whole mesh, about two thirds of the
// time at 1M tets). Every index is still range-checked, so a bad mesh gives
// an error or wrong parts, never an out-of-range access.
Result<PartSet> rebuild_parts(const TetMesh& tets, const std::vector<uint32_t>& tet_region,
                              const std::vector<uint32_t>& region_label, Context& ctx);

}  // namespace volseg::detail
