// PNG plots of a segmentation with gnuplot (Debian's gnuplot-nox): the DE
// fitness history (paper Fig. 18) and the wall-thickness samples (Fig. 20);
// and a shaded render of the exploded assembly (no gnuplot needed).
#pragma once

#include <filesystem>
#include <vector>

#include "volseg/mesh.h"
#include "volseg/pipeline.h"
#include "volseg/result.h"

namespace volseg::cli {

// Writes OUTDIR/fitness.png and OUTDIR/thickness.png (and the .dat/.gp files
// they are made from). Fails with kIoError when gnuplot is missing or fails.
Result<std::vector<std::filesystem::path>> write_plots(const Segmentation& seg,
                                                       double min_thickness_mm,
                                                       const std::filesystem::path& outdir);

// Renders the parts (e.g. exploded_part_meshes) from a fixed oblique view
// (azimuth -50°, elevation 25°): z-buffered, each face in its label's palette
// colour, Lambert-shaded. Writes an RGB PNG of width × height pixels.
Status write_exploded_png(const std::vector<AttributedMesh>& parts,
                          const std::filesystem::path& path, int width = 1000, int height = 750);

}  // namespace volseg::cli
