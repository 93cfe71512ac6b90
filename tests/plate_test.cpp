// Print-ready plates (plate.h): orientation, arrangement, and PrusaSlicer
// slicing the plate.3mf that export writes.
#include "volseg/plate.h"

#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <fstream>
#include <nlohmann/json.hpp>
#include <regex>
#include <sstream>

#include "test_support.h"
#include "volseg/export.h"
#include "volseg/fixtures.h"
#include "volseg/io.h"
#include "volseg/pipeline.h"

namespace volseg {
namespace {

// A box sx × sy × sz from the six-colour cube, turned by `turn` (row-major)
// and moved; faces of cube side `interface_side` (0..5: -x +x -y +y -z +z)
// are interface faces (neighbour part 1), the rest outer.
Part box_part(double sx, double sy, double sz, int interface_side,
              const std::array<double, 9>& turn = {1, 0, 0, 0, 1, 0, 0, 0, 1}, Vec3 at = {0, 0, 0}) {
  AttributedMesh cube = fixtures::cube_six_colors(1, 2);
  Part p;
  p.mesh = cube.mesh;
  for (Vec3& x : p.mesh.positions) {
    const Vec3 s{x[0] * sx, x[1] * sy, x[2] * sz};
    for (int i = 0; i < 3; ++i) x[i] = turn[3 * i] * s[0] + turn[3 * i + 1] * s[1] + turn[3 * i + 2] * s[2] + at[i];
  }
  for (uint32_t l : cube.mesh.face_labels) p.face_neighbor.push_back(static_cast<int>(l) == interface_side ? 1 : -1);
  p.global_vertex.resize(p.mesh.positions.size());
  return p;
}

PartSet set_of(std::vector<Part> parts) {
  PartSet s;
  for (size_t i = 0; i < parts.size(); ++i) parts[i].index = static_cast<uint32_t>(i);
  s.parts = std::move(parts);
  return s;
}

PlateLayout plan(const PartSet& s, const PlateOptions& o = {}) {
  Context ctx;
  auto r = plan_plates(s, o, ctx);
  EXPECT_TRUE(r.ok()) << r.error().to_string();
  return r.ok() ? std::move(r.value()) : PlateLayout{};
}

void expect_proper_rotation(const std::array<double, 9>& r) {
  for (int i = 0; i < 3; ++i)
    for (int j = 0; j < 3; ++j) {
      double d = 0;
      for (int k = 0; k < 3; ++k) d += r[3 * i + k] * r[3 * j + k];
      EXPECT_NEAR(d, i == j ? 1 : 0, 1e-9);
    }
  const double det = r[0] * (r[4] * r[8] - r[5] * r[7]) - r[1] * (r[3] * r[8] - r[5] * r[6]) +
                     r[2] * (r[3] * r[7] - r[4] * r[6]);
  EXPECT_NEAR(det, 1, 1e-9);
}

// The placed meshes: on the bed (z min 0), inside it, and their footprints'
// boxes at least the gap apart on each plate.
void expect_layout_holds(const PartSet& s, const PlateLayout& l, const PlateOptions& o) {
  ASSERT_EQ(l.parts.size(), s.parts.size());
  std::vector<BoundingBox> boxes;
  for (size_t i = 0; i < s.parts.size(); ++i) {
    expect_proper_rotation(l.parts[i].rotation);
    const BoundingBox b = bounding_box(place_mesh(l.parts[i], s.parts[i].mesh).positions);
    EXPECT_NEAR(b.min[2], 0, 1e-9) << "part " << i;
    EXPECT_GE(b.min[0], -1e-9) << "part " << i;
    EXPECT_GE(b.min[1], -1e-9) << "part " << i;
    EXPECT_LE(b.max[0], o.bed_x_mm + 1e-9) << "part " << i;
    EXPECT_LE(b.max[1], o.bed_y_mm + 1e-9) << "part " << i;
    EXPECT_LT(l.parts[i].plate, l.plates);
    boxes.push_back(b);
  }
  for (size_t i = 0; i < boxes.size(); ++i)
    for (size_t j = i + 1; j < boxes.size(); ++j) {
      if (l.parts[i].plate != l.parts[j].plate) continue;
      const double gx = std::max(boxes[j].min[0] - boxes[i].max[0], boxes[i].min[0] - boxes[j].max[0]);
      const double gy = std::max(boxes[j].min[1] - boxes[i].max[1], boxes[i].min[1] - boxes[j].max[1]);
      EXPECT_GE(std::max(gx, gy), o.gap_mm - 1e-6) << "parts " << i << " and " << j;
    }
}

TEST(Plate, LargestPlanarInterfaceGoesDown) {
  // A 30 × 20 × 10 box whose +x side (20 × 10) is its interface.
  const PartSet s = set_of({box_part(30, 20, 10, 1)});
  const PlateLayout l = plan(s);
  ASSERT_EQ(l.parts.size(), 1u);
  const PartPlacement& p = l.parts[0];
  EXPECT_EQ(p.criterion, "planar_interface");
  EXPECT_NEAR(p.criterion_value, 200, 1e-6);
  EXPECT_NEAR(p.down[0], 1, 1e-9);
  // Every corner of the interface side lies on the bed.
  const TriMesh placed = place_mesh(p, s.parts[0].mesh);
  for (size_t f = 0; f < placed.triangles.size(); ++f)
    if (s.parts[0].face_neighbor[f] >= 0) {
      for (uint32_t v : placed.triangles[f]) EXPECT_NEAR(placed.positions[v][2], 0, 1e-9);
    }
  EXPECT_NEAR(p.height_mm, 30, 1e-9);
  expect_layout_holds(s, l, {});
}

TEST(Plate, WithoutPlanarInterfaceTheLeastOverhangWins) {
  // No interface; the box tilted by 30° about x and 20° about y: any of its
  // sides down has no overhang at all, the original orientation has some.
  const double a = 30 * M_PI / 180, b = 20 * M_PI / 180;
  const std::array<double, 9> rx{1, 0, 0, 0, std::cos(a), -std::sin(a), 0, std::sin(a), std::cos(a)};
  const std::array<double, 9> ry{std::cos(b), 0, std::sin(b), 0, 1, 0, -std::sin(b), 0, std::cos(b)};
  std::array<double, 9> r{};
  for (int i = 0; i < 3; ++i)
    for (int j = 0; j < 3; ++j)
      for (int k = 0; k < 3; ++k) r[3 * i + j] += ry[3 * i + k] * rx[3 * k + j];
  const PartSet s = set_of({box_part(30, 20, 10, -1, r, {7, -3, 12})});
  const PlateLayout l = plan(s);
  const PartPlacement& p = l.parts[0];
  EXPECT_EQ(p.criterion, "least_overhang");
  EXPECT_NEAR(p.overhang_area_mm2, 0, 1e-9);
  EXPECT_GT(p.original_overhang_area_mm2, 100);
  // It rests on its largest side (the tie goes to the larger contact): 10 mm high.
  EXPECT_NEAR(p.height_mm, 10, 1e-6);
  expect_layout_holds(s, l, {});
}

TEST(Plate, PlanarInterfaceThePartDoesNotRestOnIsNotChosen) {
  // The interface is the box's -z side, but a second box sticks out below it
  // (an L-shaped part): the interface's plane cuts the part, so it is no
  // resting face. Modelled as one mesh of two boxes side by side.
  Part p = box_part(30, 20, 10, 4);
  const Part foot = box_part(10, 20, 30, -1, {1, 0, 0, 0, 1, 0, 0, 0, 1}, {20, 0, -10});
  const uint32_t base = static_cast<uint32_t>(p.mesh.positions.size());
  for (const Vec3& x : foot.mesh.positions) p.mesh.positions.push_back(x);
  for (Tri t : foot.mesh.triangles) {
    for (uint32_t& v : t) v += base;
    p.mesh.triangles.push_back(t);
    p.face_neighbor.push_back(-1);
  }
  const PlateLayout l = plan(set_of({p}));
  EXPECT_EQ(l.parts[0].criterion, "least_overhang");
}

TEST(Plate, ArrangedWithoutOverlapOnSeveralPlates) {
  std::vector<Part> parts;
  for (int i = 0; i < 31; ++i) parts.push_back(box_part(45, 30, 10 + i % 3, 4, {1, 0, 0, 0, 1, 0, 0, 0, 1}, {i * 5.0, 0, 0}));
  const PartSet s = set_of(parts);
  PlateOptions o;
  const PlateLayout l = plan(s, o);
  EXPECT_EQ(l.plates, 2u);  // 5 × 6 footprints of 45 × 30 mm, 5 mm apart, fill 245 × 205 of 250 × 210
  expect_layout_holds(s, l, o);
  o.bed_x_mm = o.bed_y_mm = 600;
  const PlateLayout big = plan(s, o);
  EXPECT_EQ(big.plates, 1u);
  expect_layout_holds(s, big, o);
}

TEST(Plate, PartTooLargeForTheBedIsATypedError) {
  const PartSet s = set_of({box_part(20, 20, 10, 4), box_part(300, 30, 30, 4)});
  Context ctx;
  auto r = plan_plates(s, {}, ctx);
  ASSERT_FALSE(r.ok());
  EXPECT_EQ(r.error().code, ErrorCode::kInvalidOption);
  EXPECT_NE(r.error().message.find("part 1"), std::string::npos) << r.error().message;
  EXPECT_NE(r.error().message.find("250.0 x 210.0"), std::string::npos) << r.error().message;
  // A long part fits turned.
  PlateOptions narrow;
  narrow.bed_x_mm = 100, narrow.bed_y_mm = 220;
  const PartSet longer = set_of({box_part(200, 30, 10, 4)});
  const PlateLayout l = plan(longer, narrow);
  expect_layout_holds(longer, l, narrow);
  PlateOptions bad;
  bad.bed_x_mm = -1;
  EXPECT_FALSE(plan_plates(longer, bad, ctx).ok());
}

using test::run_command;

// `volseg segment --plate` on a small sphere with a cap: plate.3mf reads back
// with every part on the bed and apart, report.json gives each placement, and
// Debian's PrusaSlicer slices the plate as it is (--dont-arrange) with
// supports on, every extrusion on the bed.
TEST(Plate, PrusaSlicerSlicesThePlate) {
  const auto dir = test::temp_dir();
  ASSERT_TRUE(write_mesh(dir / "cap.ply", fixtures::sphere_with_cap(10, 3, 4)).ok());
  const std::string seg_log = run_command(std::string(VOLSEG_CLI_PATH) + " segment -q --target-tets 8000 --plate --bed-size 120,100 " +
                                  (dir / "cap.ply").string() + " -o " + (dir / "out").string());
  ASSERT_EQ(seg_log.rfind("exit", 0), std::string::npos) << seg_log;
  auto objects = read_3mf_objects(dir / "out" / "plate.3mf");
  ASSERT_TRUE(objects.ok()) << objects.error().to_string();
  ASSERT_EQ(objects->size(), 2u);
  std::vector<BoundingBox> boxes;
  for (const NamedMesh& m : objects.value()) {
    boxes.push_back(bounding_box(m.mesh.mesh.positions));
    EXPECT_NEAR(boxes.back().min[2], 0, 1e-5) << m.name;
    EXPECT_GE(boxes.back().min[0], 0) << m.name;
    EXPECT_LE(boxes.back().max[0], 120) << m.name;
    EXPECT_LE(boxes.back().max[1], 100) << m.name;
    EXPECT_TRUE(test::topology(m.mesh.mesh).closed_manifold_oriented()) << m.name;
  }
  EXPECT_TRUE(boxes[0].max[0] + 5 - 1e-4 <= boxes[1].min[0] || boxes[1].max[0] + 5 - 1e-4 <= boxes[0].min[0] ||
              boxes[0].max[1] + 5 - 1e-4 <= boxes[1].min[1] || boxes[1].max[1] + 5 - 1e-4 <= boxes[0].min[1]);
  std::ifstream rf(dir / "out" / "report.json");
  const auto j = nlohmann::json::parse(rf);
  EXPECT_EQ(j["plate"]["plates"], 1);
  EXPECT_EQ(j["plate"]["files"][0], "plate.3mf");
  for (const auto& p : j["parts"]) {
    ASSERT_TRUE(p["plate"].is_object());
    EXPECT_EQ(p["plate"]["rotation"].size(), 3u);
    EXPECT_TRUE(p["plate"]["criterion"] == "planar_interface" || p["plate"]["criterion"] == "least_overhang");
  }
  std::ofstream ini(dir / "fast.ini");
  ini << "bed_shape = 0x0,120x0,120x100,0x100\nlayer_height = 0.4\nfirst_layer_height = 0.4\n"
         "nozzle_diameter = 0.6\nperimeters = 1\ntop_solid_layers = 1\nbottom_solid_layers = 1\n"
         "fill_density = 0%\nskirts = 0\nsupport_material = 1\nsupport_material_auto = 1\n";
  ini.close();
  const std::string log = run_command("prusa-slicer --export-gcode --dont-arrange --load " + (dir / "fast.ini").string() +
                              " -o " + (dir / "plate.gcode").string() + " " + (dir / "out" / "plate.3mf").string());
  ASSERT_TRUE(std::filesystem::exists(dir / "plate.gcode")) << log;
  std::ifstream g(dir / "plate.gcode");
  std::string line;
  const std::regex xy(R"(^G1 X([-\d.]+) Y([-\d.]+) E)");
  size_t extrusions = 0;
  bool time = false;
  while (std::getline(g, line)) {
    std::smatch m;
    if (std::regex_search(line, m, xy)) {
      ++extrusions;
      const double x = std::stod(m[1]), y = std::stod(m[2]);
      EXPECT_TRUE(x >= 0 && x <= 120 && y >= 0 && y <= 100) << line;
    }
    time = time || line.rfind("; estimated printing time (normal mode)", 0) == 0;
  }
  EXPECT_GT(extrusions, 100u);
  EXPECT_TRUE(time);
}

}  // namespace
}  // namespace volseg
