// delivery.h: the part files read back as written, and the pipeline's files
// checked by PrusaSlicer's own mesh check.
#include "volseg/delivery.h"

#include <gtest/gtest.h>

#include <cstdio>
#include <fstream>
#include <set>
#include <sstream>

#include "test_support.h"
#include "volseg/export.h"
#include "volseg/fixtures.h"
#include "volseg/io.h"
#include "volseg/pipeline.h"

namespace volseg {
namespace {

// A closed outward box [0, 10]^3 as a one-part set's part.
Part box_part() {
  Part p;
  TriMesh& m = p.mesh;
  for (int i = 0; i < 8; ++i)
    m.positions.push_back({10.0 * (i & 1), 10.0 * ((i >> 1) & 1), 10.0 * ((i >> 2) & 1)});
  const int quads[6][4] = {{0, 2, 3, 1}, {4, 5, 7, 6}, {0, 1, 5, 4},
                           {2, 6, 7, 3}, {0, 4, 6, 2}, {1, 3, 7, 5}};
  for (const auto& q : quads) {
    m.triangles.push_back({uint32_t(q[0]), uint32_t(q[1]), uint32_t(q[2])});
    m.triangles.push_back({uint32_t(q[0]), uint32_t(q[2]), uint32_t(q[3])});
  }
  m.face_labels.assign(m.triangles.size(), 0);
  return p;
}

// The box with edge (0, 1) split at a point `offset` mm from vertex 1 (at
// x = 10): the two faces on that edge become four. Valid in double; with
// offset below float32's step there the new vertex falls onto vertex 1.
Part box_with_split_edge(double offset) {
  Part p = box_part();
  TriMesh& m = p.mesh;
  const uint32_t s = static_cast<uint32_t>(m.positions.size());
  m.positions.push_back({10 - offset, 0, 0});
  std::vector<Tri> out;
  for (const Tri& t : m.triangles) {
    int k = -1;
    for (int i = 0; i < 3; ++i)
      if ((t[i] == 0 && t[(i + 1) % 3] == 1) || (t[i] == 1 && t[(i + 1) % 3] == 0)) k = i;
    if (k < 0) {
      out.push_back(t);
      continue;
    }
    const uint32_t a = t[k], b = t[(k + 1) % 3], c = t[(k + 2) % 3];
    out.push_back({a, s, c});
    out.push_back({s, b, c});
  }
  m.triangles = out;
  m.face_labels.assign(m.triangles.size(), 0);
  return p;
}

AttributedMesh attributed(const Part& p) {
  AttributedMesh a;
  a.mesh = p.mesh;
  complete_palette(a.mesh, a.palette);
  return a;
}

TEST(Delivery, CleanPartPassesInEveryFormat) {
  const Part part = box_part();
  const auto dir = test::temp_dir();
  for (MeshFormat f : {MeshFormat::kStl, MeshFormat::k3mf, MeshFormat::kDraco, MeshFormat::kObj,
                       MeshFormat::kPly}) {
    const auto path = dir / (std::string("box.") + format_name(f));
    ASSERT_TRUE(write_mesh(path, attributed(part), f).ok()) << format_name(f);
    DeliveryCheck c = check_delivered_files({path}, {part}, 1000.0);
    EXPECT_TRUE(c.ok()) << format_name(f) << ": " << c.message;
    EXPECT_NEAR(c.volume_sum_mm3, 1000.0, 1e-6);
    ASSERT_EQ(c.parts.size(), 1u);
    EXPECT_EQ(c.parts[0].faces, 12u);
  }
}

TEST(Delivery, VerticesFallingTogetherInFloat32FailNamingTheFile) {
  const Part sliver = box_with_split_edge(1e-7);  // below float32's step at 10 mm (9.5e-7)
  const auto dir = test::temp_dir();
  for (MeshFormat f : {MeshFormat::kStl, MeshFormat::kDraco}) {
    const auto path = dir / (std::string("part-00-body.") + format_name(f));
    WriteOptions wo;
    wo.draco_position_bits = -1;  // float32, as the service sends
    ASSERT_TRUE(write_mesh(path, attributed(sliver), f, wo).ok());
    DeliveryCheck c = check_delivered_files({path}, {sliver}, 1000.0);
    EXPECT_FALSE(c.ok()) << format_name(f);
    EXPECT_EQ(c.failed_parts, 1u);
    EXPECT_NE(c.message.find(path.filename().string()), std::string::npos) << c.message;
  }
  // The same split far enough from the corner is a clean part.
  const Part fine = box_with_split_edge(0.5);
  const auto path = dir / "fine.stl";
  ASSERT_TRUE(write_mesh(path, attributed(fine)).ok());
  DeliveryCheck c = check_delivered_files({path}, {fine}, 1000.0);
  EXPECT_TRUE(c.ok()) << c.message;
}

TEST(Delivery, OpenSurfaceAndMissingVolumeAreDefects) {
  const Part part = box_part();
  AttributedMesh open = attributed(part);
  open.mesh.triangles.pop_back();
  open.mesh.face_labels.pop_back();
  DeliveredPart d = check_delivered_mesh(open, part, "open.stl");
  EXPECT_FALSE(d.ok());
  EXPECT_NE(d.message.find("open.stl"), std::string::npos);

  Part lost = part;  // same face count as delivered: the defect is the open surface itself
  lost.mesh = open.mesh;
  d = check_delivered_mesh(open, lost, "open.stl");
  EXPECT_EQ(d.boundary_edges, 3u);
  EXPECT_NE(d.message.find("boundary edges"), std::string::npos) << d.message;

  const auto path = test::temp_dir() / "box.stl";
  ASSERT_TRUE(write_mesh(path, attributed(part)).ok());
  DeliveryCheck c = check_delivered_files({path}, {part}, 2000.0);
  EXPECT_FALSE(c.ok());
  EXPECT_NE(c.message.find("volumes add up"), std::string::npos) << c.message;
}

// A needle the input has itself (an input triangle kept whole) is told apart
// from one the pipeline made (a split of an input triangle, or an interface).
TEST(Delivery, NeedlesOfTheInputItselfAreCountedApart) {
  Part part = box_with_split_edge(0.05);  // two faces with a corner of ~0.2°
  TriMesh input = part.mesh;
  part.face_input.resize(part.mesh.triangles.size());
  for (size_t f = 0; f < part.face_input.size(); ++f) part.face_input[f] = static_cast<uint32_t>(f);
  DeliveryOptions o;
  o.input = &input;
  DeliveredPart d = check_delivered_mesh(attributed(part), part, "p.stl", o);
  EXPECT_EQ(d.small_angle_faces, 2u);
  EXPECT_EQ(d.input_small_angle_faces, 2u);  // both are input triangles kept whole

  // The input had the edge whole: the needles are the pipeline's own.
  const Part whole = box_part();
  Part split = part;
  for (size_t f = 0; f < split.face_input.size(); ++f) split.face_input[f] = 0;
  o.input = &whole.mesh;
  d = check_delivered_mesh(attributed(split), split, "p.stl", o);
  EXPECT_EQ(d.small_angle_faces, 2u);
  EXPECT_EQ(d.input_small_angle_faces, 0u);

  // Interface faces are never the input's; without the input nothing is counted.
  Part inner = part;
  inner.face_input.assign(inner.face_input.size(), kNoInputFace);
  o.input = &input;
  EXPECT_EQ(check_delivered_mesh(attributed(inner), inner, "p.stl", o).input_small_angle_faces, 0u);
  EXPECT_EQ(check_delivered_mesh(attributed(part), part, "p.stl").input_small_angle_faces, 0u);
}

TEST(Delivery, UnreadableFileIsADefect) {
  const auto path = test::temp_dir() / "part-00-x.stl";
  std::ofstream(path) << "not an stl";
  DeliveryCheck c = check_delivered_files({path}, {box_part()}, 1000.0);
  EXPECT_FALSE(c.ok());
  EXPECT_NE(c.message.find("cannot be read back"), std::string::npos) << c.message;
}

// The files PrusaSlicer's own load-and-check repairs or finds non-manifold:
// "manifold = no" or a repair counted (degenerate facets, open or fixed edges,
// reversed facets). Adds a "[?]" entry when it cannot be run or skips a file.
struct FixtureCase {
  const char* name;
  AttributedMesh (*make)();
  bool snap_carving;  // carving's cuts with the minimum feature size (ExtractOptions)
  bool expect_clean;  // measured clean with these options (docs/method.md)
  bool collapse = false;        // with the collapse step (the default, 2 µm; else --min-edge 0)
  bool no_short_edges = false;  // no part edge below 1 µm (issue 21), measured with the collapse step
  // > 0: the tet count asked for instead of the default. The collapse step's
  // leftovers swing with the mesh (on the sample 25 to 3,134 short edges left
  // between TetGen bounds of 4.5 and 5.4 mm^3), so its case names the mesh it
  // was measured on: 55,000 asks TetGen for -a4.548, 61,681 tets.
  uint64_t target_tets = 0;
};

class DeliveredFixture : public ::testing::TestWithParam<FixtureCase> {};

// Every file PrusaSlicer would repair fails the delivered-file check too; the
// service's lossless Draco parts pass or fail with the STL files, and when
// they pass they hold exactly the part's faces.
TEST_P(DeliveredFixture, CheckAgreesWithPrusaSlicerAndTheServicesDraco) {
  SegmentOptions options;  // the defaults, as a user runs it
  if (!GetParam().collapse) options.extract.collapse_min_edge_mm = 0;  // the exact cuts' files
  if (GetParam().target_tets > 0) options.discretize.target_tets = GetParam().target_tets;
  if (GetParam().snap_carving) {
    options.extract.carve_min_feature_rel = 0.01;
    options.extract.carve_min_feature_mm = 1e-3;
    options.extract.carve_sin_tilt = 0.03;
  }
  Context ctx;
  auto seg = segment(GetParam().make(), options, ctx);
  ASSERT_TRUE(seg.ok()) << seg.error().message;
  ASSERT_TRUE(seg->check.ok()) << seg->check.message;
  EXPECT_TRUE(seg->extraction.verified) << seg->extraction.message;

  const auto dir = test::temp_dir();
  auto exported = export_segmentation(seg.value(), options, ExportOptions{}, dir);
  ASSERT_TRUE(exported.ok()) << exported.error().message;
  const DeliveryCheck& stl = exported->delivery;
  ASSERT_EQ(stl.parts.size(), seg->parts.parts.size());
  if (GetParam().expect_clean) {
    EXPECT_TRUE(stl.ok()) << stl.message;
  }
  if (GetParam().no_short_edges) {
    EXPECT_GT(seg->extraction.collapsed_edges, 0u);  // the cuts left some, the collapse took them
    for (const DeliveredPart& p : stl.parts) EXPECT_EQ(p.short_edges, 0u) << p.file;
  }
  std::set<std::string> ours;
  for (const DeliveredPart& p : stl.parts)
    if (!p.ok()) ours.insert(p.file);
  for (const std::string& f : test::prusa_flagged(exported->part_files))
    EXPECT_TRUE(ours.count(f)) << f << " is flagged by PrusaSlicer, not by the check";

  // The service's path: lossless Draco in memory.
  WriteOptions wo;
  wo.draco_position_bits = -1;
  std::vector<std::string> bytes, names;
  for (size_t i = 0; i < seg->parts.parts.size(); ++i) {
    auto b = write_mesh_to_memory(part_mesh(seg.value(), i), MeshFormat::kDraco, wo);
    ASSERT_TRUE(b.ok());
    bytes.push_back(std::move(b.value()));
    names.push_back(part_file_name(seg.value(), i, MeshFormat::kDraco));
  }
  std::vector<std::string_view> views(bytes.begin(), bytes.end());
  DeliveryCheck drc = check_delivered_bytes(views, names, MeshFormat::kDraco, seg.value());  // as job_runner
  ASSERT_EQ(drc.parts.size(), stl.parts.size());
  for (size_t i = 0; i < drc.parts.size(); ++i) {
    EXPECT_EQ(drc.parts[i].ok(), stl.parts[i].ok()) << names[i] << ": " << drc.parts[i].message;
    if (drc.parts[i].ok()) {
      EXPECT_EQ(drc.parts[i].faces, seg->parts.parts[i].mesh.num_faces());
    }
  }
}

// The collar meshed with a Steiner point within float32's step of an input
// edge (test::collar_steiner_on_edge): the body's STL had a face of zero
// area. The collapse step takes such a point onto a neighbour on the surface.
TEST(Delivery, CollarPartsAreCleanAsWritten) {
  SegmentOptions options;
  options.discretize = test::collar_steiner_on_edge();
  Context ctx;
  auto seg = segment(fixtures::dumbbell_with_collar(), options, ctx);
  ASSERT_TRUE(seg.ok()) << seg.error().message;
  EXPECT_TRUE(seg->extraction.verified) << seg->extraction.message;
  auto exported = export_segmentation(seg.value(), options, ExportOptions{}, test::temp_dir());
  ASSERT_TRUE(exported.ok()) << exported.error().message;
  EXPECT_TRUE(exported->delivery.ok()) << exported->delivery.message;
  for (const DeliveredPart& p : exported->delivery.parts) EXPECT_EQ(p.zero_area_faces, 0u) << p.file;
}

AttributedMesh sample() {
  return read_mesh(std::string(VOLSEG_SOURCE_DIR) + "/samples/sphere_cap.obj").value();
}
AttributedMesh cube() { return fixtures::cube_six_colors(); }

INSTANTIATE_TEST_SUITE_P(Fixtures, DeliveredFixture,
                         ::testing::Values(FixtureCase{"sphere_cap_sample", sample, false, true},
                                           FixtureCase{"sphere_cap_sample_collapsed", sample, false, true, true, true, 55'000},
                                           FixtureCase{"three_bands", test::three_band_sphere, false, false},
                                           FixtureCase{"three_bands_collapsed", test::three_band_sphere, false, true, true},
                                           FixtureCase{"cube", cube, false, false},
                                           FixtureCase{"cube_collapsed", cube, false, true, true},
                                           FixtureCase{"cube_snapped_carving", cube, true, true}),
                         [](const auto& param_info) { return std::string(param_info.param.name); });

}  // namespace
}  // namespace volseg
