// Issue 21: parts written as float32 (STL) are clean after the collapse step.
// Exact cuts within nanometres of grid vertices leave clusters of vertices
// closer than float32's step: one point in the file, so their faces are
// degenerate there. The collapse must take them, though the cuts left tets
// flatter than its floor around them.
#include <gtest/gtest.h>

#include <cstdio>
#include <filesystem>
#include <string>

#include "detail/rebuild_parts.h"
#include "stage4_cases.h"
#include "test_support.h"
#include "tet_edit/collapse.h"
#include "tet_edit/slanted_cuts.h"
#include "volseg/delivery.h"
#include "volseg/io.h"

namespace volseg {
namespace {

using namespace test;  // NOLINT: the shared cases

TEST(TetEditCollapseFloat32, PartsWrittenAsStlAreClean) {
  // Planes 100-400 nm off grid vertices (float32's step there is 120-240
  // nm): 35 pairs of part vertices fall together in float32. With the
  // collapse's old flatness rule (no tet the cuts left below its floor made
  // any flatter) 24 stayed, 29 degenerate faces in the files.
  Case c = box_with_slanted_cuts(1e-7);
  finish(c);
  ASSERT_GT(float32_merges(c.parts), 0u);  // the reproducer: the cuts' files would be degenerate
  const double volume0 = c.parts.parts[0].volume_mm3 + c.parts.parts[1].volume_mm3;

  Context ctx;
  tet_edit::CollapseOptions co;  // the pipeline's defaults (ExtractOptions)
  co.min_edge_mm = 2e-3;
  co.min_edge_rel = 0.025;
  co.min_angle_deg = 1;
  auto r = tet_edit::collapse_short_edges(c.tets, c.region, co, ctx);
  ASSERT_TRUE(r.ok()) << r.error().to_string();
  auto parts = detail::rebuild_parts(c.tets, c.region, c.region_label, ctx);
  ASSERT_TRUE(parts.ok()) << parts.error().to_string();
  c.parts = std::move(*parts);
  expect_valid(c);  // every tet positive, parts valid and conforming
  EXPECT_NEAR(c.parts.parts[0].volume_mm3 + c.parts.parts[1].volume_mm3, volume0, 1e-9 * volume0);
  EXPECT_EQ(float32_merges(c.parts), 0u);

  // Written as STL and read back: closed, manifold, no degenerate face;
  // PrusaSlicer repairs nothing. (Edges below 1 µm are left where every
  // collapse would turn a tet over: the grid's coplanar vertices.)
  const auto dir = temp_dir();
  std::vector<std::filesystem::path> files;
  for (const Part& p : c.parts.parts) {
    AttributedMesh a;
    a.mesh = p.mesh;
    complete_palette(a.mesh, a.palette);
    files.push_back(dir / ("part-" + std::to_string(p.index) + ".stl"));
    ASSERT_TRUE(write_mesh(files.back(), a).ok());
  }
  const DeliveryCheck chk = check_delivered_files(files, c.parts.parts, volume0);
  EXPECT_TRUE(chk.ok()) << chk.message;
  size_t short_edges = 0;
  for (const DeliveredPart& p : chk.parts) short_edges += p.short_edges;
  for (const std::string& f : prusa_flagged(files)) ADD_FAILURE() << f << " is flagged by PrusaSlicer";
  std::printf("[ measure ] %zu collapses; left: %zu edges below 2 µm, %zu part edges below 1 µm, "
              "%zu small-angle faces\n",
              r->collapsed, r->refused, short_edges, r->small_angle_left);
}

}  // namespace
}  // namespace volseg
