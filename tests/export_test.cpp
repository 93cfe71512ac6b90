// report.json as export writes it (core/src/export.cpp): the figures a user
// reads from it, checked on a hand-made Segmentation.
#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include "volseg/export.h"
#include "volseg/pipeline.h"

namespace volseg {
namespace {

// Stage 1's wall time splits into the TetGen run kept, the runs thrown away
// (a -q attempt that timed out before -Y) and the rest; the thrown-away time
// was booked as "label" (the torus's 69.9 s "label" against 2.8 s of TetGen).
TEST(ReportJson, StageOneTimeSeparatesTheDiscardedTetGenRuns) {
  Segmentation seg;
  seg.timings.push_back({"tetrahedralize", 75.0, 1.0, 72.0});
  seg.discretize.tetgen_seconds = 3.0;
  seg.discretize.discarded_seconds = 69.5;
  SegmentOptions options;
  options.verify = false;
  const auto j = nlohmann::json::parse(report_json(seg, options, "in.obj", {}, 0.5));
  const auto& t = j["timings_s"];
  EXPECT_DOUBLE_EQ(t["tetrahedralize"].get<double>(), 3.0);
  EXPECT_DOUBLE_EQ(t["tetrahedralize_discarded"].get<double>(), 69.5);
  EXPECT_NEAR(t["label"].get<double>(), 2.5, 1e-9);
}

}  // namespace
}  // namespace volseg
