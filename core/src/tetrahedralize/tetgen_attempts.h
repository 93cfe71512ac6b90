// Runs TetGen for discretize() as its options ask: measures the surface,
// chooses -q or -Y (or races both, tetgen_plan.h), sizes -a for the target
// count, falls back to the other switches after a hang or an abort, and
// reruns once with a recalibrated bound when the count misses the target by
// more than the tolerance. The stats say what ran, why, and the time thrown away.
#pragma once

#include "detail/tetgen_runner.h"
#include "volseg/context.h"
#include "volseg/discretize.h"
#include "volseg/mesh.h"
#include "volseg/result.h"

namespace volseg::tetra {

// surface: checked by discretize (closed, finite, encloses a volume);
// options: checked too. Fills the TetGen fields of stats.
Result<detail::TetgenOutput> run_tetgen_planned(const TriMesh& surface,
                                                const DiscretizeOptions& options, Context& ctx,
                                                DiscretizeStats& stats);

}  // namespace volseg::tetra
