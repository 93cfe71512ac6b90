// Internal: 3MF as PrusaSlicer, Bambu Studio and OrcaSlicer write it, read from
// the model XML directly (lib3mf 1.8.1 drops attributes it does not know):
// per-triangle paint, object and volume extruders, filament colours, and
// components in other model parts (`p:path`). Labels are extruders.
#pragma once

#include <string>
#include <vector>

#include "detail/io_formats.h"
#include "detail/zip_archive.h"

namespace volseg::detail {

// Inflates every entry (bounded by its declared size) and tells whether the
// file is a slicer project: a model part with `slic3rpe:mmu_segmentation` or
// `paint_color`, or a slicer's model config (Metadata/Slic3r_PE_model.config,
// Metadata/model_settings.config).
Result<bool> is_slicer_3mf(const ZipReader& zip);

Result<std::vector<NamedMesh>> read_slicer_3mf(const ZipReader& zip, const ReadInput& in,
                                               const ReadOptions& options);

}  // namespace volseg::detail
