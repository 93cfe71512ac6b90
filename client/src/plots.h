// PNG plots of a segmentation with gnuplot (Debian's gnuplot-nox): the DE
// fitness history (paper Fig. 18) and the wall-thickness samples (Fig. 20).
#pragma once

#include <filesystem>
#include <vector>

#include "volseg/pipeline.h"
#include "volseg/result.h"

namespace volseg::cli {

// Writes OUTDIR/fitness.png and OUTDIR/thickness.png (and the .dat/.gp files
// they are made from). Fails with kIoError when gnuplot is missing or fails.
Result<std::vector<std::filesystem::path>> write_plots(const Segmentation& seg,
                                                       double min_thickness_mm,
                                                       const std::filesystem::path& outdir);

}  // namespace volseg::cli
