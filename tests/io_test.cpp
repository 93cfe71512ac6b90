#include "volseg/io.h"

// Only for IoDraco.IntegratorRecipeFromDocs: an integrator's own encoder.
#include <draco/compression/encode.h>
#include <draco/mesh/triangle_soup_mesh_builder.h>
#include <draco/metadata/geometry_metadata.h>
#include <gtest/gtest.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdlib>
#include <cstring>
#include <fstream>
#include <map>
#include <memory>
#include <set>
#include <sstream>
#include <unordered_map>

#include "detail/slicer_paint.h"
#include "detail/zip_archive.h"
#include "test_support.h"
#include "volseg/fixtures.h"
#include "volseg/validate.h"

namespace volseg {
namespace {

// ---------------------------------------------------------------- helpers --

void write_bytes(const std::filesystem::path& p, std::string_view bytes) {
  std::ofstream f(p, std::ios::binary);
  f.write(bytes.data(), static_cast<std::streamsize>(bytes.size()));
}

std::string read_bytes(const std::filesystem::path& p) {
  std::ifstream f(p, std::ios::binary);
  return {std::istreambuf_iterator<char>(f), {}};
}

double dist(const Vec3& a, const Vec3& b) {
  return std::sqrt((a[0] - b[0]) * (a[0] - b[0]) + (a[1] - b[1]) * (a[1] - b[1]) +
                   (a[2] - b[2]) * (a[2] - b[2]));
}

// Matches every face of `got` to a distinct face of `want` with the same
// corners (cyclic rotations allowed, orientation kept) within `tol`.
// Returns, per face of `got`, the index of its face in `want` (or -1), and
// the largest corner deviation seen.
struct FaceMatch {
  std::vector<long> want_of;
  double max_error = 0;
  size_t unmatched = 0;
};

FaceMatch match_faces(const TriMesh& want, const TriMesh& got, double tol) {
  auto centroid = [](const TriMesh& m, size_t f) {
    Vec3 c{0, 0, 0};
    for (uint32_t v : m.triangles[f])
      for (int k = 0; k < 3; ++k) c[k] += m.positions[v][k] / 3;
    return c;
  };
  const double cell = std::max(4 * tol, 1e-6 * bounding_box(want.positions).diagonal() + 1e-12);
  auto key = [&](const Vec3& c, int dx, int dy, int dz) {
    int64_t x = static_cast<int64_t>(std::floor(c[0] / cell)) + dx;
    int64_t y = static_cast<int64_t>(std::floor(c[1] / cell)) + dy;
    int64_t z = static_cast<int64_t>(std::floor(c[2] / cell)) + dz;
    return (x * 73856093) ^ (y * 19349663) ^ (z * 83492791);
  };
  std::unordered_map<int64_t, std::vector<size_t>> grid;
  for (size_t f = 0; f < want.triangles.size(); ++f) grid[key(centroid(want, f), 0, 0, 0)].push_back(f);
  std::vector<char> used(want.triangles.size(), 0);
  FaceMatch m;
  m.want_of.assign(got.triangles.size(), -1);
  for (size_t g = 0; g < got.triangles.size(); ++g) {
    const Vec3 c = centroid(got, g);
    bool found = false;
    for (int dx = -1; dx <= 1 && !found; ++dx)
      for (int dy = -1; dy <= 1 && !found; ++dy)
        for (int dz = -1; dz <= 1 && !found; ++dz) {
          auto it = grid.find(key(c, dx, dy, dz));
          if (it == grid.end()) continue;
          for (size_t w : it->second) {
            if (used[w]) continue;
            for (int r = 0; r < 3 && !found; ++r) {
              double e = 0;
              for (int k = 0; k < 3; ++k)
                e = std::max(e, dist(want.positions[want.triangles[w][(k + r) % 3]],
                                     got.positions[got.triangles[g][k]]));
              if (e <= tol) {
                found = true;
                used[w] = 1;
                m.want_of[g] = static_cast<long>(w);
                m.max_error = std::max(m.max_error, e);
              }
            }
            if (found) break;
          }
        }
    if (!found) ++m.unmatched;
  }
  return m;
}

struct Expect {
  double tol = 0;             // largest corner deviation allowed (mm)
  bool labels_exact = true;   // label values survive (else: a bijection)
  bool names = true;          // palette names survive
  bool colors = true;         // palette colours survive
  bool one_label = false;     // the format keeps no labels (STL)
};

// Geometry (every face and vertex within tol), every face's label, and the palette.
void expect_round_trip(const AttributedMesh& want, const AttributedMesh& got, const Expect& x) {
  ASSERT_EQ(got.mesh.triangles.size(), want.mesh.triangles.size());
  ASSERT_EQ(got.mesh.face_labels.size(), got.mesh.triangles.size());
  EXPECT_EQ(got.mesh.positions.size(), want.mesh.positions.size());
  FaceMatch m = match_faces(want.mesh, got.mesh, x.tol);
  ASSERT_EQ(m.unmatched, 0u) << "faces not found within " << x.tol << " mm";
  EXPECT_LE(m.max_error, x.tol);
  // Every vertex is a corner of some face (so each lies within tol of an original one).
  std::vector<char> used(got.mesh.positions.size(), 0);
  for (const auto& t : got.mesh.triangles)
    for (uint32_t v : t) used[v] = 1;
  EXPECT_EQ(std::count(used.begin(), used.end(), 1), static_cast<long>(used.size()));
  // Palette: one entry per used label, sorted.
  const auto labels = used_labels(got.mesh);
  ASSERT_EQ(got.palette.entries.size(), labels.size());
  for (size_t i = 0; i < labels.size(); ++i) EXPECT_EQ(got.palette.entries[i].label, labels[i]);
  if (x.one_label) {
    EXPECT_EQ(labels.size(), 1u);
    return;
  }
  std::map<uint32_t, uint32_t> map_wg, map_gw;
  for (size_t g = 0; g < got.mesh.triangles.size(); ++g) {
    const uint32_t lw = want.mesh.face_labels[static_cast<size_t>(m.want_of[g])];
    const uint32_t lg = got.mesh.face_labels[g];
    if (x.labels_exact) {
      ASSERT_EQ(lg, lw) << "face " << g;
    }
    auto [it, inserted] = map_wg.emplace(lw, lg);
    ASSERT_EQ(it->second, lg) << "label " << lw << " split";
    auto [it2, inserted2] = map_gw.emplace(lg, lw);
    ASSERT_EQ(it2->second, lw) << "labels merged into " << lg;
  }
  for (const auto& [lw, lg] : map_wg) {
    const PaletteEntry* ew = want.palette.find(lw);
    const PaletteEntry* eg = got.palette.find(lg);
    ASSERT_TRUE(ew && eg);
    if (x.names) {
      EXPECT_EQ(eg->name, ew->name);
    }
    if (x.colors) {
      EXPECT_EQ(to_hex(eg->color), to_hex(ew->color)) << ew->name;
    }
  }
}

struct FormatCase {
  const char* name;
  MeshFormat format;
  bool binary;
  bool memory;  // through write_mesh_to_memory / read_mesh_from_memory
  Expect expect;
};

std::vector<FormatCase> format_cases() {
  const double f32 = 2e-5;  // float32 storage of coordinates up to ~100 mm
  return {
      {"obj", MeshFormat::kObj, false, false, {f32, true, true, true}},
      {"obj_memory", MeshFormat::kObj, false, true, {f32, false, true, false}},
      {"ply_binary", MeshFormat::kPly, true, false, {0, true, true, true}},
      {"ply_ascii", MeshFormat::kPly, false, false, {0, true, true, true}},
      {"ply_memory", MeshFormat::kPly, true, true, {0, true, true, true}},
      {"off", MeshFormat::kOff, false, false, {0, true, true, true}},
      {"stl_binary", MeshFormat::kStl, true, false, {f32, true, false, false, true}},
      {"stl_ascii", MeshFormat::kStl, false, false, {0, true, false, false, true}},
      {"3mf", MeshFormat::k3mf, false, false, {f32, true, true, true}},
      {"3mf_memory", MeshFormat::k3mf, false, true, {f32, true, true, true}},
      {"draco", MeshFormat::kDraco, false, false, {1e-3, true, true, true}},
      {"draco_memory", MeshFormat::kDraco, false, true, {1e-3, true, true, true}},
  };
}

Result<AttributedMesh> round_trip(const AttributedMesh& m, const FormatCase& c,
                                  const std::filesystem::path& dir) {
  WriteOptions w;
  w.binary = c.binary;
  if (c.memory) {
    auto bytes = write_mesh_to_memory(m, c.format, w);
    if (!bytes) return bytes.error();
    return read_mesh_from_memory(*bytes, MeshFormat::kUnknown);  // sniffed
  }
  auto path = dir / (std::string("mesh.") + format_name(c.format));
  if (Status s = write_mesh(path, m, MeshFormat::kUnknown, w); !s) return s.error();
  return read_mesh(path);
}

// A small, well-formed file of each format (for the malformed-input tests).
std::string valid_bytes(MeshFormat f, bool binary = true) {
  WriteOptions w;
  w.binary = binary;
  auto bytes = write_mesh_to_memory(fixtures::cube_six_colors(20, 2), f, w);
  EXPECT_TRUE(bytes.ok());
  return bytes.ok() ? *bytes : std::string();
}

const MeshFormat kAllFormats[] = {MeshFormat::kObj, MeshFormat::kPly, MeshFormat::kOff,
                                  MeshFormat::kStl, MeshFormat::k3mf, MeshFormat::kDraco};

// ------------------------------------------------------------ round trips --

class IoRoundTrip : public ::testing::TestWithParam<FormatCase> {};

TEST_P(IoRoundTrip, CubeSixColors) {
  const FormatCase& c = GetParam();
  auto m = fixtures::cube_six_colors(20, 8);
  auto r = round_trip(m, c, test::temp_dir());
  ASSERT_TRUE(r.ok()) << r.error().to_string();
  expect_round_trip(m, *r, c.expect);
}

TEST_P(IoRoundTrip, SphereWithCap) {
  const FormatCase& c = GetParam();
  auto m = fixtures::sphere_with_cap();
  auto r = round_trip(m, c, test::temp_dir());
  ASSERT_TRUE(r.ok()) << r.error().to_string();
  expect_round_trip(m, *r, c.expect);
  // The welded surface is as closed as the original.
  EXPECT_TRUE(test::topology(r->mesh).closed_manifold_oriented());
}

INSTANTIATE_TEST_SUITE_P(Formats, IoRoundTrip, ::testing::ValuesIn(format_cases()),
                         [](const auto& param_info) { return std::string(param_info.param.name); });

// The real meshes are about 1 mm across; tests and benchmarks scale them to
// print size with the helper the core provides.
TEST(MeshGeometry, ScaleToLongestSide) {
  std::vector<Vec3> p{{1, 2, 3}, {1.5, 2, 3}, {1, 2.25, 3.1}};
  scale_to_longest_side(p, 100);
  const BoundingBox b = bounding_box(p);
  EXPECT_DOUBLE_EQ(b.min[0], 0);
  EXPECT_DOUBLE_EQ(b.min[1], 0);
  EXPECT_DOUBLE_EQ(b.min[2], 0);
  EXPECT_DOUBLE_EQ(b.max[0], 100);  // the longest side, 0.5
  EXPECT_DOUBLE_EQ(b.max[1], 50);   // uniform: 0.25 -> 50
  EXPECT_NEAR(b.max[2], 20, 1e-12);
  std::vector<Vec3> flat{{1, 1, 1}, {1, 1, 1}};
  scale_to_longest_side(flat, 100);  // no extent: left alone, no division by zero
  EXPECT_EQ(flat[0], (Vec3{1, 1, 1}));
}

// The one file reader behind read_mesh, the CLI's key/token/upload reads and
// the server's PEM and token files.
TEST(IoFile, ReadFileBytesSaysWhatFailed) {
  const auto dir = test::temp_dir();
  const auto file = dir / "token.txt";
  { std::ofstream(file, std::ios::binary) << std::string("ab\0c", 4); }
  auto ok = read_file_bytes(file);
  ASSERT_TRUE(ok.ok()) << ok.error().to_string();
  EXPECT_EQ(*ok, std::string("ab\0c", 4));
  auto missing = read_file_bytes(dir / "nope.pem");
  ASSERT_FALSE(missing.ok());
  EXPECT_EQ(missing.error().code, ErrorCode::kIoError);
  EXPECT_NE(missing.error().message.find("nope.pem"), std::string::npos);
  auto directory = read_file_bytes(dir);
  ASSERT_FALSE(directory.ok());
  EXPECT_NE(directory.error().message.find("not a regular file"), std::string::npos);
  auto big = read_file_bytes(file, 3);
  ASSERT_FALSE(big.ok());
  EXPECT_EQ(big.error().code, ErrorCode::kTooLarge);
}

TEST(IoObj, NamesWithSpacesSurviveThroughMtl) {
  auto m = fixtures::torus_two_bands(20, 7, 24, 8);
  ASSERT_EQ(m.palette.find(1)->name, "band A");
  auto dir = test::temp_dir();
  ASSERT_TRUE(write_mesh(dir / "t.obj", m).ok());
  EXPECT_TRUE(std::filesystem::exists(dir / "t.mtl"));
  auto r = read_mesh(dir / "t.obj");
  ASSERT_TRUE(r.ok()) << r.error().to_string();
  expect_round_trip(m, *r, {2e-5, true, true, true});
  // From memory (no MTL) usemtl keeps one word: the space became '_'.
  auto text = read_bytes(dir / "t.obj");
  auto mem = read_mesh_from_memory(text, MeshFormat::kObj);
  ASSERT_TRUE(mem.ok()) << mem.error().to_string();
  std::set<std::string> names;
  for (const auto& e : mem->palette.entries) names.insert(e.name);
  EXPECT_TRUE(names.count("band_A")) << "names: " << names.size();
}

TEST(IoObj, UsemtlGroupsPolygonsAndDefaultLabel) {
  auto dir = test::temp_dir();
  write_bytes(dir / "m.mtl",
              "newmtl red\nKd 1 0 0\n\nnewmtl green\nKd 0 1 0\nd 0.5\n");
  // A unit cube as quads: two faces before any usemtl, then red, then green,
  // and one face with a material that no MTL defines.
  write_bytes(dir / "cube.obj",
              "mtllib m.mtl\n"
              "v 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nv 0 0 1\nv 1 0 1\nv 1 1 1\nv 0 1 1\n"
              "f 1 4 3 2\nf 5 6 7 8\n"
              "usemtl red\nf 1 2 6 5\nf 2 3 7 6\n"
              "usemtl green\nf 3 4 8 7\n"
              "usemtl nowhere\nf -8 -4 -1 -5\n");
  auto r = read_mesh(dir / "cube.obj");
  ASSERT_TRUE(r.ok()) << r.error().to_string();
  const auto& mesh = r->mesh;
  ASSERT_EQ(mesh.triangles.size(), 12u);  // 6 quads
  EXPECT_TRUE(test::topology(mesh).closed_manifold_oriented());
  EXPECT_NEAR(signed_volume(mesh), 1.0, 1e-12);
  std::map<std::string, std::pair<size_t, Rgba>> by_name;
  for (size_t f = 0; f < mesh.triangles.size(); ++f) {
    const PaletteEntry* e = r->palette.find(mesh.face_labels[f]);
    ASSERT_NE(e, nullptr);
    by_name[e->name].first++;
    by_name[e->name].second = e->color;
  }
  ASSERT_EQ(by_name.size(), 4u);
  EXPECT_EQ(by_name["default"].first, 4u);
  EXPECT_EQ(by_name["red"].first, 4u);
  EXPECT_EQ(by_name["green"].first, 2u);
  EXPECT_EQ(by_name["nowhere"].first, 2u);
  EXPECT_EQ(to_hex(by_name["red"].second), "#ff0000ff");
  EXPECT_EQ(to_hex(by_name["green"].second), "#00ff0080");
  // Labels in order of first use: the faces without material come first.
  EXPECT_EQ(mesh.face_labels[0], 0u);
  EXPECT_EQ(r->palette.find(0)->name, "default");
}

TEST(IoObj, MissingMtlKeepsUsemtlNames) {
  auto dir = test::temp_dir();
  write_bytes(dir / "t.obj", "mtllib absent.mtl\nv 0 0 0\nv 1 0 0\nv 0 1 0\nv 0 0 1\n"
                             "usemtl a\nf 1 3 2\nf 1 2 4\nusemtl b\nf 1 4 3\nusemtl a\nf 2 3 4\n");
  auto r = read_mesh(dir / "t.obj");
  ASSERT_TRUE(r.ok()) << r.error().to_string();
  ASSERT_EQ(r->palette.entries.size(), 2u);
  EXPECT_EQ(r->palette.find(r->mesh.face_labels[0])->name, "a");
  EXPECT_EQ(r->palette.find(r->mesh.face_labels[2])->name, "b");
  EXPECT_EQ(r->mesh.face_labels[3], r->mesh.face_labels[0]);
  EXPECT_NE(r->mesh.face_labels[2], r->mesh.face_labels[0]);
}

TEST(IoObj, ErrorsNameTheLineAndFace) {
  auto bad_index = read_mesh_from_memory("v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n\nf 1 2 9\n",
                                         MeshFormat::kObj);
  ASSERT_FALSE(bad_index.ok());
  EXPECT_EQ(bad_index.error().code, ErrorCode::kIndexOutOfRange);
  EXPECT_NE(bad_index.error().message.find("face 1"), std::string::npos) << bad_index.error().message;
  EXPECT_NE(bad_index.error().message.find("line 6"), std::string::npos) << bad_index.error().message;
  auto zero = read_mesh_from_memory("v 0 0 0\nv 1 0 0\nv 0 1 0\nf 0 1 2\n", MeshFormat::kObj);
  ASSERT_FALSE(zero.ok());
  EXPECT_EQ(zero.error().code, ErrorCode::kParseError);
  EXPECT_NE(zero.error().message.find("line 4"), std::string::npos) << zero.error().message;
}

// -------------------------------------------------------------------- PLY --

AttributedMesh relabeled(AttributedMesh m, const std::map<uint32_t, uint32_t>& to) {
  for (auto& l : m.mesh.face_labels) l = to.at(l);
  for (auto& e : m.palette.entries) e.label = to.at(e.label);
  return m;
}

TEST(IoPly, LabelValuesAreKept) {
  auto m = relabeled(fixtures::sphere_with_cap(), {{0, 7}, {1, 42}});
  for (bool binary : {true, false}) {
    WriteOptions w;
    w.binary = binary;
    auto bytes = write_mesh_to_memory(m, MeshFormat::kPly, w);
    ASSERT_TRUE(bytes.ok());
    auto r = read_mesh_from_memory(*bytes, MeshFormat::kPly);
    ASSERT_TRUE(r.ok()) << r.error().to_string();
    EXPECT_EQ(used_labels(r->mesh), (std::vector<uint32_t>{7, 42}));
    expect_round_trip(m, *r, {0, true, true, true});
  }
}

// A hand-made tetrahedron with the given face-property header lines and
// per-face values (ascii).
std::string ascii_tet(const std::string& face_props, const std::vector<std::string>& extra) {
  std::string s = "ply\nformat ascii 1.0\ncomment hand made\nelement vertex 4\n"
                  "property float x\nproperty float y\nproperty float z\n"
                  "element face 4\nproperty list uchar int vertex_indices\n" +
                  face_props + "end_header\n0 0 0\n1 0 0\n0 1 0\n0 0 1\n";
  const char* faces[] = {"3 0 2 1", "3 0 1 3", "3 0 3 2", "3 1 2 3"};
  for (int f = 0; f < 4; ++f) s += std::string(faces[f]) + " " + extra[f] + "\n";
  return s;
}

TEST(IoPly, IntegerLabelOfAnyType) {
  for (const char* type : {"uchar", "char", "short", "ushort", "int", "uint", "int32", "uint8"}) {
    auto r = read_mesh_from_memory(ascii_tet(std::string("property ") + type + " label\n",
                                             {"7", "42", "7", "3"}),
                                   MeshFormat::kPly);
    ASSERT_TRUE(r.ok()) << type << ": " << r.error().to_string();
    EXPECT_EQ(r->mesh.face_labels, (std::vector<uint32_t>{7, 42, 7, 3})) << type;
    EXPECT_EQ(r->palette.entries.size(), 3u);
    EXPECT_EQ(r->palette.entries[0].label, 3u);  // ordered by label
  }
  auto neg = read_mesh_from_memory(ascii_tet("property int label\n", {"1", "-1", "1", "1"}),
                                   MeshFormat::kPly);
  ASSERT_FALSE(neg.ok());
  EXPECT_EQ(neg.error().code, ErrorCode::kParseError);
  EXPECT_NE(neg.error().message.find("face 1"), std::string::npos) << neg.error().message;
}

TEST(IoPly, FaceColoursUcharAndFloatWithOrWithoutAlpha) {
  auto u8 = read_mesh_from_memory(
      ascii_tet("property uchar red\nproperty uchar green\nproperty uchar blue\n",
                {"255 0 0", "0 0 255", "255 0 0", "10 20 30"}),
      MeshFormat::kPly);
  ASSERT_TRUE(u8.ok()) << u8.error().to_string();
  EXPECT_EQ(u8->palette.entries.size(), 3u);
  EXPECT_EQ(u8->mesh.face_labels[0], u8->mesh.face_labels[2]);
  EXPECT_EQ(to_hex(u8->palette.find(u8->mesh.face_labels[0])->color), "#ff0000ff");
  EXPECT_EQ(u8->palette.find(u8->mesh.face_labels[3])->name, "#0a141eff");

  auto f32 = read_mesh_from_memory(
      ascii_tet("property float red\nproperty float green\nproperty float blue\nproperty float alpha\n",
                {"1 0 0 1", "0 0 1 0.5", "1 0 0 1", "1 0 0 1"}),
      MeshFormat::kPly);
  ASSERT_TRUE(f32.ok()) << f32.error().to_string();
  EXPECT_EQ(f32->palette.entries.size(), 2u);
  EXPECT_EQ(to_hex(f32->palette.find(f32->mesh.face_labels[1])->color), "#0000ff80");

  auto plain = read_mesh_from_memory(ascii_tet("", {"", "", "", ""}), MeshFormat::kPly);
  ASSERT_TRUE(plain.ok()) << plain.error().to_string();
  EXPECT_EQ(used_labels(plain->mesh), (std::vector<uint32_t>{0}));
  EXPECT_NEAR(signed_volume(plain->mesh), 1.0 / 6, 1e-7);
}

// Binary PLY of the tetrahedron in either byte order, label as `short`.
std::string binary_tet(bool big_endian) {
  std::string s = std::string("ply\nformat ") +
                  (big_endian ? "binary_big_endian" : "binary_little_endian") +
                  " 1.0\nelement vertex 4\nproperty double x\nproperty double y\nproperty double z\n"
                  "element face 4\nproperty list uchar uint vertex_indices\nproperty short label\n"
                  "end_header\n";
  auto put = [&](const void* p, size_t n) {
    std::string b(static_cast<const char*>(p), n);
    if (big_endian) std::reverse(b.begin(), b.end());  // the test host is little endian
    s += b;
  };
  const double v[4][3] = {{0, 0, 0}, {1, 0, 0}, {0, 1, 0}, {0, 0, 1}};
  for (const auto& p : v)
    for (double d : p) put(&d, 8);
  const uint32_t f[4][3] = {{0, 2, 1}, {0, 1, 3}, {0, 3, 2}, {1, 2, 3}};
  const int16_t labels[4] = {5, 300, 5, 1};
  for (int i = 0; i < 4; ++i) {
    s.push_back(3);
    for (uint32_t x : f[i]) put(&x, 4);
    put(&labels[i], 2);
  }
  return s;
}

TEST(IoPly, BinaryBothByteOrders) {
  for (bool be : {false, true}) {
    auto r = read_mesh_from_memory(binary_tet(be), MeshFormat::kPly);
    ASSERT_TRUE(r.ok()) << be << ": " << r.error().to_string();
    EXPECT_EQ(r->mesh.face_labels, (std::vector<uint32_t>{5, 300, 5, 1}));
    EXPECT_NEAR(signed_volume(r->mesh), 1.0 / 6, 1e-15);
    EXPECT_TRUE(test::topology(r->mesh).closed_manifold_oriented());
  }
}

TEST(IoPly, SkipsUnknownElementsAndPropertiesInAnyOrder) {
  // Faces before vertices, a list and a normal on the vertices, an edge element.
  const std::string s =
      "ply\nformat ascii 1.0\nobj_info made by hand\nelement face 4\nproperty uchar flags\n"
      "property list uchar int vertex_indices\nproperty list uchar float junk\nproperty int label\n"
      "element vertex 4\nproperty float nx\nproperty list uchar uchar extra\nproperty double x\n"
      "property double y\nproperty double z\nelement edge 1\nproperty int vertex1\nproperty int vertex2\n"
      "end_header\n"
      "1 3 0 2 1 2 0.5 0.5 4\n0 3 0 1 3 0 4\n0 3 0 3 2 1 9 4\n0 3 1 2 3 0 8\n"
      "0 0 0 0 0\n0 2 7 7 1 0 0\n0 1 9 0 1 0\n0 0 0 0 1\n0 1\n";
  auto r = read_mesh_from_memory(s, MeshFormat::kPly);
  ASSERT_TRUE(r.ok()) << r.error().to_string();
  EXPECT_EQ(r->mesh.face_labels, (std::vector<uint32_t>{4, 4, 4, 8}));
  EXPECT_NEAR(signed_volume(r->mesh), 1.0 / 6, 1e-15);
  EXPECT_TRUE(test::topology(r->mesh).closed_manifold_oriented());
}

TEST(IoPly, PolygonsAreTriangulated) {
  // A unit cube as six quads, one of them written as a non-convex hexagon
  // would be overkill; an L-shaped (non-convex) hexagon lies on its own below.
  std::string s = "ply\nformat ascii 1.0\nelement vertex 8\nproperty double x\nproperty double y\n"
                  "property double z\nelement face 6\nproperty list uchar int vertex_indices\n"
                  "end_header\n0 0 0\n1 0 0\n1 1 0\n0 1 0\n0 0 1\n1 0 1\n1 1 1\n0 1 1\n"
                  "4 0 3 2 1\n4 4 5 6 7\n4 0 1 5 4\n4 1 2 6 5\n4 2 3 7 6\n4 3 0 4 7\n";
  auto r = read_mesh_from_memory(s, MeshFormat::kPly);
  ASSERT_TRUE(r.ok()) << r.error().to_string();
  EXPECT_EQ(r->mesh.triangles.size(), 12u);
  EXPECT_NEAR(signed_volume(r->mesh), 1.0, 1e-12);
  EXPECT_TRUE(test::topology(r->mesh).closed_manifold_oriented());
  // L-shaped hexagon (area 3): a fan from vertex 0 would leave the polygon.
  std::string l = "ply\nformat ascii 1.0\nelement vertex 6\nproperty double x\nproperty double y\n"
                  "property double z\nelement face 1\nproperty list uchar int vertex_indices\n"
                  "end_header\n0 0 0\n2 0 0\n2 1 0\n1 1 0\n1 2 0\n0 2 0\n6 3 4 5 0 1 2\n";
  auto lr = read_mesh_from_memory(l, MeshFormat::kPly);
  ASSERT_TRUE(lr.ok()) << lr.error().to_string();
  ASSERT_EQ(lr->mesh.triangles.size(), 4u);
  EXPECT_NEAR(surface_area(lr->mesh), 3.0, 1e-12);  // no overlapping triangles
  for (size_t f = 0; f < 4; ++f) {
    const auto& t = lr->mesh.triangles[f];
    const auto &a = lr->mesh.positions[t[0]], &b = lr->mesh.positions[t[1]], &c = lr->mesh.positions[t[2]];
    EXPECT_GT((b[0] - a[0]) * (c[1] - a[1]) - (b[1] - a[1]) * (c[0] - a[0]), 0) << "winding kept";
  }
}

// -------------------------------------------------------------------- OFF --

std::string off_tet(const std::vector<std::string>& colors) {
  std::string s = "OFF\n# a comment\n4 4 6\n0 0 0\n1 0 0\n0 1 0\n0 0 1\n";
  const char* faces[] = {"3 0 2 1", "3 0 1 3", "3 0 3 2", "3 1 2 3"};
  for (int f = 0; f < 4; ++f) s += std::string(faces[f]) + " " + colors[f] + "\n";
  return s;
}

TEST(IoOff, FaceColourVariants) {
  auto ints = read_mesh_from_memory(off_tet({"255 0 0", "0 255 0", "255 0 0", "0 255 0"}),
                                    MeshFormat::kOff);
  ASSERT_TRUE(ints.ok()) << ints.error().to_string();
  EXPECT_EQ(ints->palette.entries.size(), 2u);
  EXPECT_EQ(to_hex(ints->palette.find(ints->mesh.face_labels[1])->color), "#00ff00ff");

  auto floats = read_mesh_from_memory(
      off_tet({"1.0 0.0 0.0 1.0", "0 0 1.0 0.5", "1.0 0.0 0.0 1.0", "0.2 0.2 0.2 1.0"}),
      MeshFormat::kOff);
  ASSERT_TRUE(floats.ok()) << floats.error().to_string();
  EXPECT_EQ(floats->palette.entries.size(), 3u);
  EXPECT_EQ(to_hex(floats->palette.find(floats->mesh.face_labels[0])->color), "#ff0000ff");
  EXPECT_EQ(to_hex(floats->palette.find(floats->mesh.face_labels[1])->color), "#0000ff80");

  auto ints_alpha = read_mesh_from_memory(off_tet({"9 9 9 128", "9 9 9 128", "9 9 9 255", "9 9 9 128"}),
                                          MeshFormat::kOff);
  ASSERT_TRUE(ints_alpha.ok()) << ints_alpha.error().to_string();
  EXPECT_EQ(ints_alpha->palette.entries.size(), 2u);

  auto plain = read_mesh_from_memory(off_tet({"", "", "", ""}), MeshFormat::kOff);
  ASSERT_TRUE(plain.ok()) << plain.error().to_string();
  EXPECT_EQ(used_labels(plain->mesh), (std::vector<uint32_t>{0}));
  EXPECT_EQ(plain->palette.entries[0].name, "default");
  EXPECT_NEAR(signed_volume(plain->mesh), 1.0 / 6, 1e-15);
}

TEST(IoOff, RealMeshElephant) {
  auto r = read_mesh(test::real_mesh_path("elephant.off"));
  ASSERT_TRUE(r.ok()) << r.error().to_string();
  EXPECT_EQ(r->mesh.positions.size(), 2775u);
  EXPECT_EQ(r->mesh.triangles.size(), 5558u);
  EXPECT_EQ(used_labels(r->mesh).size(), 1u);
  EXPECT_TRUE(test::topology(r->mesh).closed_manifold_oriented());
  EXPECT_NE(signed_volume(r->mesh), 0.0);
  // And it survives our writers.
  for (MeshFormat f : kAllFormats) {
    auto bytes = write_mesh_to_memory(*r, f);
    ASSERT_TRUE(bytes.ok()) << format_name(f);
    auto back = read_mesh_from_memory(*bytes, f);
    ASSERT_TRUE(back.ok()) << format_name(f) << ": " << back.error().to_string();
    EXPECT_EQ(back->mesh.triangles.size(), 5558u) << format_name(f);
    EXPECT_EQ(back->mesh.positions.size(), 2775u) << format_name(f);
  }
}

// -------------------------------------------------------------------- STL --

TEST(IoStl, BinaryWhoseHeaderBeginsWithSolid) {
  std::string bytes = valid_bytes(MeshFormat::kStl, true);
  std::memcpy(bytes.data(), "solid but actually binary", 25);
  auto r = read_mesh_from_memory(bytes, MeshFormat::kUnknown);
  ASSERT_TRUE(r.ok()) << r.error().to_string();
  EXPECT_EQ(r->mesh.triangles.size(), fixtures::cube_six_colors(20, 2).mesh.triangles.size());
  // Truncated, it is still recognised as binary (NUL bytes), not parsed as ascii.
  auto cut = read_mesh_from_memory(std::string_view(bytes).substr(0, bytes.size() - 7), MeshFormat::kStl);
  ASSERT_FALSE(cut.ok());
  EXPECT_EQ(cut.error().code, ErrorCode::kParseError);
  EXPECT_NE(cut.error().message.find("truncated"), std::string::npos) << cut.error().message;
}

TEST(IoStl, AsciiSolidNameAndWelding) {
  auto m = fixtures::cube_six_colors(20, 2);
  m.palette.entries = {{0, "my part", {1, 2, 3, 255}}};
  std::fill(m.mesh.face_labels.begin(), m.mesh.face_labels.end(), 0u);
  WriteOptions w;
  w.binary = false;
  auto bytes = write_mesh_to_memory(m, MeshFormat::kStl, w);
  ASSERT_TRUE(bytes.ok());
  EXPECT_EQ(bytes->rfind("solid my part", 0), 0u);
  auto r = read_mesh_from_memory(*bytes, MeshFormat::kUnknown);
  ASSERT_TRUE(r.ok()) << r.error().to_string();
  EXPECT_EQ(r->palette.entries[0].name, "my part");
  EXPECT_EQ(r->mesh.positions.size(), m.mesh.positions.size());  // welded back
  EXPECT_TRUE(test::topology(r->mesh).closed_manifold_oriented());
}

// -------------------------------------------------------------------- 3MF --

uint32_t crc32(std::string_view data) {
  uint32_t c = 0xffffffffu;
  for (unsigned char b : data) {
    c ^= b;
    for (int k = 0; k < 8; ++k) c = (c >> 1) ^ (0xedb88320u & (0u - (c & 1u)));
  }
  return ~c;
}

// A zip archive with stored (uncompressed) entries.
std::string zip_store(const std::vector<std::pair<std::string, std::string>>& files) {
  std::string out, central;
  auto u16 = [](std::string& s, uint32_t v) { s.push_back(char(v & 0xff)); s.push_back(char(v >> 8 & 0xff)); };
  auto u32 = [&](std::string& s, uint32_t v) { u16(s, v & 0xffff); u16(s, v >> 16); };
  for (const auto& [name, data] : files) {
    const uint32_t offset = static_cast<uint32_t>(out.size()), crc = crc32(data);
    const uint32_t size = static_cast<uint32_t>(data.size()), nlen = static_cast<uint32_t>(name.size());
    u32(out, 0x04034b50); u16(out, 20); u16(out, 0); u16(out, 0); u16(out, 0); u16(out, 0x21);
    u32(out, crc); u32(out, size); u32(out, size); u16(out, nlen); u16(out, 0);
    out += name;
    out += data;
    u32(central, 0x02014b50); u16(central, 20); u16(central, 20); u16(central, 0); u16(central, 0);
    u16(central, 0); u16(central, 0x21); u32(central, crc); u32(central, size); u32(central, size);
    u16(central, nlen); u16(central, 0); u16(central, 0); u16(central, 0); u16(central, 0);
    u32(central, 0); u32(central, offset);
    central += name;
  }
  const uint32_t cd_offset = static_cast<uint32_t>(out.size()), cd_size = static_cast<uint32_t>(central.size());
  out += central;
  u32(out, 0x06054b50); u16(out, 0); u16(out, 0); u16(out, uint32_t(files.size()));
  u16(out, uint32_t(files.size())); u32(out, cd_size); u32(out, cd_offset); u16(out, 0);
  return out;
}

// A hand-written 3MF: a tetrahedron (object 3) in `unit` with basematerials,
// colorgroup colours and an object default property; `more` adds resources,
// `build` the build items (default: the tetrahedron moved by (10, 20, 30)).
std::string tet_3mf(const std::string& unit, const std::string& more = "",
                    const std::string& build =
                        "<item objectid=\"3\" transform=\"1 0 0 0 1 0 0 0 1 10 20 30\"/>") {
  const std::string types =
      "<?xml version=\"1.0\" encoding=\"UTF-8\"?>\n"
      "<Types xmlns=\"http://schemas.openxmlformats.org/package/2006/content-types\">"
      "<Default Extension=\"rels\" ContentType=\"application/vnd.openxmlformats-package.relationships+xml\"/>"
      "<Default Extension=\"model\" ContentType=\"application/vnd.ms-package.3dmanufacturing-3dmodel+xml\"/>"
      "</Types>";
  const std::string rels =
      "<?xml version=\"1.0\" encoding=\"UTF-8\"?>\n"
      "<Relationships xmlns=\"http://schemas.openxmlformats.org/package/2006/relationships\">"
      "<Relationship Target=\"/3D/3dmodel.model\" Id=\"rel0\" "
      "Type=\"http://schemas.microsoft.com/3dmanufacturing/2013/01/3dmodel\"/></Relationships>";
  const std::string model =
      "<?xml version=\"1.0\" encoding=\"UTF-8\"?>\n"
      "<model unit=\"" + unit + "\" xml:lang=\"en-US\" "
      "xmlns=\"http://schemas.microsoft.com/3dmanufacturing/core/2015/02\" "
      "xmlns:m=\"http://schemas.microsoft.com/3dmanufacturing/material/2015/02\">"
      "<resources>"
      "<basematerials id=\"1\"><base name=\"Red PLA\" displaycolor=\"#FF0000\"/>"
      "<base name=\"Blue PLA\" displaycolor=\"#0000FFFF\"/></basematerials>"
      "<m:colorgroup id=\"2\"><m:color color=\"#00FF00\"/><m:color color=\"#FFFF0080\"/></m:colorgroup>"
      "<object id=\"3\" type=\"model\" name=\"tet\" pid=\"1\" pindex=\"1\"><mesh><vertices>"
      "<vertex x=\"0\" y=\"0\" z=\"0\"/><vertex x=\"1\" y=\"0\" z=\"0\"/>"
      "<vertex x=\"0\" y=\"1\" z=\"0\"/><vertex x=\"0\" y=\"0\" z=\"1\"/></vertices><triangles>"
      "<triangle v1=\"0\" v2=\"2\" v3=\"1\" pid=\"1\" p1=\"0\"/>"
      "<triangle v1=\"0\" v2=\"1\" v3=\"3\" pid=\"2\" p1=\"0\"/>"
      "<triangle v1=\"0\" v2=\"3\" v3=\"2\" pid=\"2\" p1=\"1\"/>"
      "<triangle v1=\"1\" v2=\"2\" v3=\"3\"/>"
      "</triangles></mesh></object>" + more + "</resources><build>" + build + "</build></model>";
  return zip_store({{"[Content_Types].xml", types}, {"_rels/.rels", rels}, {"3D/3dmodel.model", model}});
}

TEST(Io3mf, UnitsTransformMaterialsColoursAndDefaults) {
  const std::pair<const char*, double> units[] = {{"micron", 0.001}, {"millimeter", 1},
                                                  {"centimeter", 10}, {"inch", 25.4},
                                                  {"foot", 304.8},   {"meter", 1000}};
  for (const auto& [unit, mm] : units) {
    auto r = read_mesh_from_memory(tet_3mf(unit), MeshFormat::k3mf);
    ASSERT_TRUE(r.ok()) << unit << ": " << r.error().to_string();
    ASSERT_EQ(r->mesh.positions.size(), 4u);
    const Vec3 base{10 * mm, 20 * mm, 30 * mm};
    const Vec3 want[4] = {base, {base[0] + mm, base[1], base[2]}, {base[0], base[1] + mm, base[2]},
                          {base[0], base[1], base[2] + mm}};
    for (int v = 0; v < 4; ++v)
      EXPECT_LT(dist(r->mesh.positions[v], want[v]), 1e-6 * mm * 40) << unit << " vertex " << v;
    EXPECT_NEAR(signed_volume(r->mesh), mm * mm * mm / 6, 1e-5 * mm * mm * mm) << unit;
    // Red PLA (material 0), two colorgroup colours, and the object default (Blue PLA).
    ASSERT_EQ(r->mesh.face_labels.size(), 4u);
    auto entry = [&](int f) { return r->palette.find(r->mesh.face_labels[f]); };
    EXPECT_EQ(entry(0)->name, "Red PLA");
    EXPECT_EQ(to_hex(entry(0)->color), "#ff0000ff");
    EXPECT_EQ(r->mesh.face_labels[0], 0u);
    EXPECT_EQ(to_hex(entry(1)->color), "#00ff00ff");
    EXPECT_EQ(to_hex(entry(2)->color), "#ffff0080");
    EXPECT_EQ(entry(3)->name, "Blue PLA");
    EXPECT_EQ(r->mesh.face_labels[3], 1u);
    EXPECT_EQ(r->palette.entries.size(), 4u);
  }
}

TEST(Io3mf, ComponentsAndMirroringTransforms) {
  // An assembly of two tetrahedra, the second mirrored in x, lifted by the build item.
  const std::string assembly =
      "<object id=\"4\" type=\"model\" name=\"assembly\"><components>"
      "<component objectid=\"3\" transform=\"1 0 0 0 1 0 0 0 1 5 0 0\"/>"
      "<component objectid=\"3\" transform=\"-1 0 0 0 1 0 0 0 1 -5 0 0\"/>"
      "</components></object>";
  auto bytes = tet_3mf("millimeter", assembly,
                       "<item objectid=\"4\" transform=\"1 0 0 0 1 0 0 0 1 0 0 100\"/>");
  auto r = read_mesh_from_memory(bytes, MeshFormat::k3mf);
  ASSERT_TRUE(r.ok()) << r.error().to_string();
  ASSERT_EQ(r->mesh.triangles.size(), 8u);
  BoundingBox box = bounding_box(r->mesh.positions);
  EXPECT_NEAR(box.min[0], -6, 1e-6);
  EXPECT_NEAR(box.max[0], 6, 1e-6);
  EXPECT_NEAR(box.min[2], 100, 1e-6);
  // Mirroring flips the winding back: both copies stay outward (volume 2 × 1/6).
  EXPECT_NEAR(signed_volume(r->mesh), 1.0 / 3, 1e-6);
  EXPECT_TRUE(test::topology(r->mesh).closed_manifold_oriented());
  EXPECT_EQ(r->mesh.face_labels[0], r->mesh.face_labels[4]);  // same material, same label
}

TEST(Io3mf, SeveralObjects) {
  auto cube = fixtures::cube_six_colors(20, 4);
  auto sphere = fixtures::sphere_with_cap(10, 3, 5);
  for (auto& p : sphere.mesh.positions) p[0] += 50;
  auto cube2 = cube;
  for (auto& p : cube2.mesh.positions) p[1] -= 40;
  auto dir = test::temp_dir();
  ASSERT_TRUE(write_3mf_objects(dir / "parts.3mf",
                                {{"cube", &cube}, {"sphere", &sphere}, {"cube again", &cube2}})
                  .ok());
  auto objects = read_3mf_objects(dir / "parts.3mf");
  ASSERT_TRUE(objects.ok()) << objects.error().to_string();
  ASSERT_EQ(objects->size(), 3u);
  const AttributedMesh* want[3] = {&cube, &sphere, &cube2};
  const char* names[3] = {"cube", "sphere", "cube again"};
  for (int i = 0; i < 3; ++i) {
    const NamedMesh& o = (*objects)[static_cast<size_t>(i)];
    EXPECT_EQ(o.name, names[i]);
    // Names and colours per face; label values are shared across the file.
    expect_round_trip(*want[i], o.mesh, {2e-5, false, true, true});
  }
  // The two cubes share one basematerials group, so the same labels.
  EXPECT_EQ((*objects)[0].mesh.mesh.face_labels, (*objects)[2].mesh.mesh.face_labels);
  EXPECT_EQ(used_labels((*objects)[0].mesh.mesh), (std::vector<uint32_t>{0, 1, 2, 3, 4, 5}));
  auto merged = read_mesh(dir / "parts.3mf");
  ASSERT_TRUE(merged.ok()) << merged.error().to_string();
  EXPECT_EQ(merged->mesh.triangles.size(),
            2 * cube.mesh.triangles.size() + sphere.mesh.triangles.size());
  EXPECT_EQ(used_labels(merged->mesh).size(), 8u);
  EXPECT_TRUE(test::topology(merged->mesh).closed_manifold_oriented());
}

// ---------------------------------------------------------- slicer paint --

using detail::Bary;
using detail::kPaintScale;
using detail::PaintLeaf;

uint32_t whole_state(const std::string& code) {
  std::vector<PaintLeaf> leaves;
  Status s = detail::decode_paint(code, leaves);
  EXPECT_TRUE(s.ok()) << code << ": " << s.error().message;
  EXPECT_EQ(leaves.size(), 1u) << code;
  return leaves.empty() ? ~0u : leaves[0].state;
}

TEST(SlicerPaint, WholeTriangleStates) {
  EXPECT_EQ(whole_state(""), 0u);
  EXPECT_EQ(whole_state("4"), 1u);
  EXPECT_EQ(whole_state("8"), 2u);
  EXPECT_EQ(whole_state("0C"), 3u);
  EXPECT_EQ(whole_state("1C"), 4u);
  EXPECT_EQ(whole_state("DC"), 16u);
  // From 17 on, newer PrusaSlicer: 0b1110 after the 0b11 leaf, then 8 bits.
  EXPECT_EQ(whole_state("03EC"), 20u);
  EXPECT_EQ(whole_state("00EC"), 17u);
  for (uint32_t st = 0; st <= 272; ++st) EXPECT_EQ(whole_state(detail::encode_paint_state(st)), st);
}

double bary_area(const std::array<Bary, 3>& c) {  // in units of the source triangle's area
  const double s = static_cast<double>(kPaintScale);
  const double ux = (c[1][1] - c[0][1]) / s, uy = (c[1][2] - c[0][2]) / s;
  const double vx = (c[2][1] - c[0][1]) / s, vy = (c[2][2] - c[0][2]) / s;
  return ux * vy - uy * vx;  // positive: same winding as the source
}

TEST(SlicerPaint, SplitChildrenDepthFirstLastChildFirst) {
  // '3' = four children; read from the end: child 3, 2, 1 (state 1), then child 0
  // (the corner at vertex 0) in state 2.
  std::vector<PaintLeaf> leaves;
  ASSERT_TRUE(detail::decode_paint("84443", leaves).ok());
  ASSERT_EQ(leaves.size(), 4u);
  const Bary v0{kPaintScale, 0, 0};
  const Bary m01{kPaintScale / 2, kPaintScale / 2, 0}, m20{kPaintScale / 2, 0, kPaintScale / 2};
  const PaintLeaf& corner = leaves.back();  // decoded last
  EXPECT_EQ(corner.state, 2u);
  EXPECT_EQ(corner.corners, (std::array<Bary, 3>{v0, m01, m20}));
  double area = 0;
  for (const auto& l : leaves) {
    EXPECT_NEAR(bary_area(l.corners), 0.25, 1e-12);
    area += bary_area(l.corners);
  }
  EXPECT_NEAR(area, 1.0, 1e-12);
  // '5' = one split side, special side 1: the corners rotate to (1, 2, 0) and
  // side 1-2 of the rotated triangle (source 2-0) is halved.
  ASSERT_TRUE(detail::decode_paint("485", leaves).ok());
  ASSERT_EQ(leaves.size(), 2u);
  EXPECT_EQ(leaves[0].state, 2u);  // child 1, read first
  EXPECT_EQ(leaves[1].state, 1u);
  const Bary v1{0, kPaintScale, 0}, v2{0, 0, kPaintScale};
  EXPECT_EQ(leaves[1].corners, (std::array<Bary, 3>{v1, v2, m20}));
  EXPECT_EQ(leaves[0].corners, (std::array<Bary, 3>{m20, v0, v1}));
  // Nested: child 3 of the root split again into three (special side 0).
  ASSERT_TRUE(detail::decode_paint("44488423", leaves).ok());
  EXPECT_EQ(leaves.size(), 6u);
  area = 0;
  for (const auto& l : leaves) area += bary_area(l.corners);
  EXPECT_NEAR(area, 1.0, 1e-12);
}

TEST(SlicerPaint, MalformedStringsAreParseErrors) {
  std::vector<PaintLeaf> leaves;
  for (const char* bad : {"G", "3", "443", "44", "F", "C"}) {
    Status s = detail::decode_paint(bad, leaves);
    ASSERT_FALSE(s.ok()) << bad;
    EXPECT_EQ(s.error().code, ErrorCode::kParseError) << bad;
  }
  // 31 nested levels of four children: past the depth limit, refused.
  std::string deep;
  for (int i = 0; i < 31; ++i) deep = "444" + deep + "3";
  deep = "4" + deep;
  Status s = detail::decode_paint(deep, leaves);
  ASSERT_FALSE(s.ok());
  EXPECT_NE(s.error().message.find("deeper"), std::string::npos) << s.error().message;
}

// The PrusaSlicer layout: a model part with painted triangles, a model config
// with object and volume extruders, and the project config with colours.
std::string prusa_3mf(const std::string& objects, const std::string& build,
                      const std::string& model_config, const std::string& config) {
  const std::string model =
      "<?xml version=\"1.0\" encoding=\"UTF-8\"?>\n"
      "<model unit=\"millimeter\" xml:lang=\"en-US\" "
      "xmlns=\"http://schemas.microsoft.com/3dmanufacturing/core/2015/02\" "
      "xmlns:slic3rpe=\"http://schemas.slic3r.org/3mf/2017/06\">"
      "<metadata name=\"slic3rpe:Version3mf\">1</metadata><resources>" + objects +
      "</resources><build>" + build + "</build></model>";
  std::vector<std::pair<std::string, std::string>> files = {{"3D/3dmodel.model", model}};
  if (!model_config.empty()) files.push_back({"Metadata/Slic3r_PE_model.config", model_config});
  if (!config.empty()) files.push_back({"Metadata/Slic3r_PE.config", config});
  return zip_store(files);
}

// A mesh as 3MF <object> XML; paint(f) gives triangle f's attribute value.
std::string object_xml(int id, const std::string& name, const TriMesh& m, const char* attr,
                       const std::function<std::string(size_t)>& paint) {
  std::string x = "<object id=\"" + std::to_string(id) + "\" type=\"model\" name=\"" + name + "\"><mesh><vertices>";
  char buf[128];
  for (const auto& p : m.positions) {
    std::snprintf(buf, sizeof buf, "<vertex x=\"%.9g\" y=\"%.9g\" z=\"%.9g\"/>", p[0], p[1], p[2]);
    x += buf;
  }
  x += "</vertices><triangles>";
  for (size_t f = 0; f < m.triangles.size(); ++f) {
    std::snprintf(buf, sizeof buf, "<triangle v1=\"%u\" v2=\"%u\" v3=\"%u\"", m.triangles[f][0],
                  m.triangles[f][1], m.triangles[f][2]);
    x += buf;
    const std::string code = paint(f);
    if (!code.empty()) x += std::string(" ") + attr + "=\"" + code + "\"";
    x += "/>";
  }
  return x + "</triangles></mesh></object>";
}

std::map<uint32_t, double> label_areas(const TriMesh& m) {
  std::map<uint32_t, double> a;
  for (size_t f = 0; f < m.triangles.size(); ++f) a[m.face_labels[f]] += triangle_area(m, f);
  return a;
}

void expect_valid_solid(const AttributedMesh& m) {
  EXPECT_TRUE(test::topology(m.mesh).closed_manifold_oriented());
  Context ctx;
  ValidationResult v = validate(m, {}, ctx);
  EXPECT_TRUE(v.report.ok()) << (v.report.ok() ? "" : v.report.first_error().to_string());
}

TEST(Io3mfSlicer, SubdividedPaintIsSplitConformingly) {
  const auto cube = fixtures::cube_six_colors(20, 2);  // 48 triangles
  const TriMesh& m = cube.mesh;
  // Triangle 0: a corner in extruder 2, the rest 1; triangle 5: nested three-way
  // split; triangle 9: one side halved; the others unpainted (object extruder 1).
  auto paint = [](size_t f) -> std::string {
    if (f == 0) return "84443";
    if (f == 5) return "44488423";
    if (f == 9) return "0C85";
    return "";
  };
  const std::string bytes = prusa_3mf(object_xml(1, "cube", m, "slic3rpe:mmu_segmentation", paint),
                                      "<item objectid=\"1\"/>", "", "");
  auto r = read_mesh_from_memory(bytes, MeshFormat::k3mf);
  ASSERT_TRUE(r.ok()) << r.error().to_string();
  expect_valid_solid(*r);
  // Leaves: 4 + 6 + 2 instead of 3 triangles; each neighbour across a halved
  // edge is split at the new vertex (no T-junction left).
  EXPECT_GT(r->mesh.triangles.size(), m.triangles.size() + 9);
  EXPECT_NEAR(surface_area(r->mesh), surface_area(m), 1e-9);
  EXPECT_NEAR(signed_volume(r->mesh), signed_volume(m), 1e-6);
  auto areas = label_areas(r->mesh);
  ASSERT_EQ(areas.size(), 3u);  // extruders 1, 2, 3
  const double a0 = triangle_area(m, 0), a5 = triangle_area(m, 5), a9 = triangle_area(m, 9);
  // Extruder 2: a quarter of triangle 0, three twelfths... of triangle 5 (the
  // nested split's middle child 1/4·1/2... computed from the leaves below).
  std::vector<PaintLeaf> leaves;
  ASSERT_TRUE(detail::decode_paint(paint(5), leaves).ok());
  double a5_two = 0;
  for (const auto& l : leaves)
    if (l.state == 2) a5_two += bary_area(l.corners);
  EXPECT_NEAR(areas[2], 0.25 * a0 + a5_two * a5 + 0.5 * a9, 1e-9);
  EXPECT_NEAR(areas[3], 0.5 * a9, 1e-9);
  EXPECT_EQ(r->palette.find(1)->name, "label 1");
}

TEST(Io3mfSlicer, ExtrudersNamesColoursObjectsAndTransforms) {
  const auto cube = fixtures::cube_six_colors(10, 1);  // 12 triangles
  // Object 1: object extruder 2, its second volume (triangles 6-11) extruder 4,
  // triangle 0 painted extruder 3. Object 2: no extruder (1), placed twice.
  auto none = [](size_t) { return std::string(); };
  auto first = [](size_t f) { return f == 0 ? std::string("0C") : std::string(); };
  const std::string objects = object_xml(1, "left", cube.mesh, "slic3rpe:mmu_segmentation", first) +
                              object_xml(2, "right", cube.mesh, "slic3rpe:mmu_segmentation", none);
  const std::string build =
      "<item objectid=\"1\"/>"
      "<item objectid=\"2\" transform=\"1 0 0 0 1 0 0 0 1 30 0 0\"/>"
      "<item objectid=\"2\" transform=\"-1 0 0 0 1 0 0 0 1 0 40 0\"/>";
  const std::string model_config =
      "<?xml version=\"1.0\" encoding=\"UTF-8\"?>\n<config>"
      "<object id=\"1\" instances_count=\"1\"><metadata type=\"object\" key=\"extruder\" value=\"2\"/>"
      "<volume firstid=\"0\" lastid=\"5\"><metadata type=\"volume\" key=\"extruder\" value=\"0\"/></volume>"
      "<volume firstid=\"6\" lastid=\"11\"><metadata type=\"volume\" key=\"extruder\" value=\"4\"/></volume>"
      "</object><object id=\"2\" instances_count=\"2\"></object></config>";
  const std::string config =
      "; generated by PrusaSlicer\n"
      "; extruder_colour = \"#FF0000\";\"\";\"#0000FF\";\"\"\n"
      "; filament_colour = \"#111111\";\"#00FF00\";\"#222222\";\"#333333\"\n"
      "; filament_settings_id = \"Prusament PLA\";\"Prusament PETG\";\"Prusament PLA\";\"\"\n";
  auto r = read_mesh_from_memory(prusa_3mf(objects, build, model_config, config), MeshFormat::k3mf);
  ASSERT_TRUE(r.ok()) << r.error().to_string();
  expect_valid_solid(*r);
  ASSERT_EQ(r->mesh.triangles.size(), 36u);
  auto areas = label_areas(r->mesh);
  const double face = 10 * 10 / 2.0;  // one triangle of the 10 mm cube
  EXPECT_NEAR(areas[1], 24 * face, 1e-9);  // the two instances of "right"
  EXPECT_NEAR(areas[2], 5 * face, 1e-9);   // first volume minus the painted triangle
  EXPECT_NEAR(areas[3], 1 * face, 1e-9);
  EXPECT_NEAR(areas[4], 6 * face, 1e-9);
  ASSERT_EQ(r->palette.entries.size(), 4u);
  EXPECT_EQ(r->palette.find(1)->name, "Prusament PLA (extruder 1)");
  EXPECT_EQ(to_hex(r->palette.find(1)->color), "#ff0000ff");  // extruder colour
  EXPECT_EQ(r->palette.find(2)->name, "Prusament PETG");
  EXPECT_EQ(to_hex(r->palette.find(2)->color), "#00ff00ff");  // empty: filament colour
  EXPECT_EQ(to_hex(r->palette.find(3)->color), "#0000ffff");
  EXPECT_EQ(r->palette.find(4)->name, "label 4");
  // Transforms: one copy moved by x + 30, one mirrored and moved by y + 40.
  const BoundingBox box = bounding_box(r->mesh.positions);
  EXPECT_NEAR(box.max[0], 35, 1e-6);
  EXPECT_NEAR(box.max[1], 45, 1e-6);
  EXPECT_NEAR(box.min[0], -5, 1e-6);
  const auto path = test::temp_dir() / "prusa.3mf";
  write_bytes(path, prusa_3mf(objects, build, model_config, config));
  auto each = read_3mf_objects(path);
  ASSERT_TRUE(each.ok()) << each.error().to_string();
  ASSERT_EQ(each->size(), 3u);
  EXPECT_EQ((*each)[0].name, "left");
  EXPECT_EQ((*each)[2].name, "right");
  EXPECT_EQ(used_labels((*each)[0].mesh.mesh), (std::vector<uint32_t>{2, 3, 4}));
  EXPECT_EQ(used_labels((*each)[1].mesh.mesh), (std::vector<uint32_t>{1}));
}

TEST(Io3mfSlicer, BambuComponentsInAnotherModelPart) {
  // Bambu Studio / OrcaSlicer: the build names an assembly whose component lives
  // in 3D/Objects/object_1.model (production extension p:path); paint is
  // `paint_color`; colours are JSON in project_settings.config; extruders in
  // model_settings.config.
  const auto cube = fixtures::cube_six_colors(10, 1);
  auto paint = [](size_t f) { return f < 2 ? std::string("8") : std::string(); };
  const std::string part =
      "<?xml version=\"1.0\" encoding=\"UTF-8\"?>\n<model unit=\"millimeter\" "
      "xmlns=\"http://schemas.microsoft.com/3dmanufacturing/core/2015/02\"><resources>" +
      object_xml(1, "", cube.mesh, "paint_color", paint) + "</resources><build/></model>";
  const std::string main =
      "<?xml version=\"1.0\" encoding=\"UTF-8\"?>\n<model unit=\"millimeter\" "
      "xmlns=\"http://schemas.microsoft.com/3dmanufacturing/core/2015/02\" "
      "xmlns:p=\"http://schemas.microsoft.com/3dmanufacturing/production/2015/06\"><resources>"
      "<object id=\"2\" type=\"model\" name=\"widget\"><components>"
      "<component p:path=\"/3D/Objects/object_1.model\" objectid=\"1\" "
      "transform=\"1 0 0 0 1 0 0 0 1 0 0 5\"/></components></object></resources>"
      "<build><item objectid=\"2\" transform=\"1 0 0 0 1 0 0 0 1 100 100 0\"/></build></model>";
  const std::string settings =
      "<?xml version=\"1.0\" encoding=\"UTF-8\"?>\n<config><object id=\"2\">"
      "<metadata key=\"name\" value=\"widget\"/><metadata key=\"extruder\" value=\"3\"/>"
      "<part id=\"1\" subtype=\"normal_part\"><metadata key=\"name\" value=\"cube\"/></part>"
      "</object></config>";
  const std::string project =
      R"({"filament_colour": ["#FFFFFF", "#C80000", "#0000C8"], "filament_settings_id": ["PLA Basic", "PLA Matte", "PETG HF"]})";
  auto r = read_mesh_from_memory(zip_store({{"3D/3dmodel.model", main},
                                            {"3D/Objects/object_1.model", part},
                                            {"Metadata/model_settings.config", settings},
                                            {"Metadata/project_settings.config", project}}),
                                 MeshFormat::k3mf);
  ASSERT_TRUE(r.ok()) << r.error().to_string();
  expect_valid_solid(*r);
  EXPECT_EQ(used_labels(r->mesh), (std::vector<uint32_t>{2, 3}));
  auto areas = label_areas(r->mesh);
  EXPECT_NEAR(areas[2], 2 * 50.0, 1e-9);
  EXPECT_NEAR(areas[3], 10 * 50.0, 1e-9);
  EXPECT_EQ(r->palette.find(2)->name, "PLA Matte");
  EXPECT_EQ(to_hex(r->palette.find(2)->color), "#c80000ff");
  EXPECT_EQ(r->palette.find(3)->name, "PETG HF");
  const BoundingBox box = bounding_box(r->mesh.positions);
  EXPECT_NEAR(box.min[0], 95, 1e-6);
  EXPECT_NEAR(box.min[2], 0, 1e-6);  // -5 + 5
}

TEST(Io3mfSlicer, ErrorsNameTheTriangleAndTheFile) {
  const auto cube = fixtures::cube_six_colors(10, 1);
  auto bad = [](size_t f) { return f == 7 ? std::string("4G") : std::string("4"); };
  auto r = read_mesh_from_memory(
      prusa_3mf(object_xml(1, "cube", cube.mesh, "slic3rpe:mmu_segmentation", bad), "<item objectid=\"1\"/>", "", ""),
      MeshFormat::k3mf);
  ASSERT_FALSE(r.ok());
  EXPECT_EQ(r.error().code, ErrorCode::kParseError);
  EXPECT_NE(r.error().message.find("triangle 7"), std::string::npos) << r.error().message;
  // A build item naming an object that does not exist.
  r = read_mesh_from_memory(prusa_3mf(object_xml(1, "cube", cube.mesh, "paint_color", bad),
                                      "<item objectid=\"9\"/>", "", ""),
                            MeshFormat::k3mf);
  ASSERT_FALSE(r.ok());
  EXPECT_NE(r.error().message.find("no object 9"), std::string::npos) << r.error().message;
}

// A zip bomb: a small 3MF whose model unpacks to far more than the limit is
// refused from the central directory, before anything is inflated.
TEST(Io3mfZip, UnpackedSizeIsCheckedBeforeParsing) {
  const auto cube = fixtures::cube_six_colors(10, 1);
  std::string model = "<?xml version=\"1.0\"?>\n<model unit=\"millimeter\"><resources>" +
                      object_xml(1, "cube", cube.mesh, "paint_color", [](size_t) { return std::string("4"); }) +
                      "</resources><build><item objectid=\"1\"/></build></model>";
  model += std::string(size_t{24} << 20, ' ');  // 24 MiB of padding deflates to about 24 KiB
  auto zip = detail::write_zip({{"3D/3dmodel.model", model}});
  ASSERT_TRUE(zip.ok());
  EXPECT_LT(zip->size(), size_t{1} << 20);
  ReadOptions small;
  small.max_unpacked_bytes = 8 << 20;
  auto r = read_mesh_from_memory(*zip, MeshFormat::k3mf, small);
  ASSERT_FALSE(r.ok());
  EXPECT_EQ(r.error().code, ErrorCode::kTooLarge);
  EXPECT_NE(r.error().message.find("unpacks to more than"), std::string::npos) << r.error().message;
  // Within the limit the same file reads.
  r = read_mesh_from_memory(*zip, MeshFormat::k3mf);
  ASSERT_TRUE(r.ok()) << r.error().to_string();
  EXPECT_EQ(r->mesh.triangles.size(), 12u);

  // A central directory claiming 3 GiB for a 1 KiB entry: refused at once with
  // the default limit (2 GiB).
  std::string stored = zip_store({{"3D/3dmodel.model", std::string(1024, ' ')}});
  const size_t cd = stored.find("PK\x01\x02");
  ASSERT_NE(cd, std::string::npos);
  const uint32_t huge = 3u << 30;
  std::memcpy(&stored[cd + 24], &huge, 4);  // uncompressed size (little endian host)
  r = read_mesh_from_memory(stored, MeshFormat::k3mf);
  ASSERT_FALSE(r.ok());
  EXPECT_EQ(r.error().code, ErrorCode::kTooLarge) << r.error().to_string();

  // An entry that lies the other way (declares less than it inflates to) is
  // never inflated past what it declares.
  std::string deflated = *zip;
  const size_t cd2 = deflated.find("PK\x01\x02");
  ASSERT_NE(cd2, std::string::npos);
  const uint32_t small_size = 4096;
  std::memcpy(&deflated[cd2 + 24], &small_size, 4);
  r = read_mesh_from_memory(deflated, MeshFormat::k3mf);
  ASSERT_FALSE(r.ok());
  EXPECT_TRUE(r.error().code == ErrorCode::kTooLarge || r.error().code == ErrorCode::kParseError)
      << r.error().to_string();
}

// ------------------------------------------- painted 3MF, sliced by PrusaSlicer --

// Per layer (its top z), the tools that extrude in it, from PrusaSlicer's G-code
// (absolute E, ";Z:" at each layer change, "Tn" tool changes).
std::map<double, std::set<int>> tools_per_layer(const std::string& gcode, int& tool_changes) {
  std::map<double, std::set<int>> out;
  double z = 0, e = 0;
  int tool = 0;
  tool_changes = 0;
  bool printing = false;
  std::istringstream in(gcode);
  for (std::string line; std::getline(in, line);) {
    if (line.rfind(";Z:", 0) == 0) {
      z = std::stod(line.substr(3));
      printing = true;
    } else if (line.size() >= 2 && line[0] == 'T' && std::isdigit(static_cast<unsigned char>(line[1]))) {
      const int t = std::stoi(line.substr(1));
      if (printing && t != tool) ++tool_changes;
      tool = t;
    } else if (line.rfind("G92", 0) == 0 && line.find(" E") != std::string::npos) {
      e = std::stod(line.substr(line.find(" E") + 2));
    } else if (printing && (line.rfind("G1 ", 0) == 0)) {
      const size_t ep = line.find(" E");
      const bool moves = line.find(" X") != std::string::npos || line.find(" Y") != std::string::npos;
      if (ep == std::string::npos) continue;
      const double ne = std::stod(line.substr(ep + 2));
      if (moves && ne > e + 1e-9) out[z].insert(tool);
      e = ne;
    }
  }
  return out;
}

// Labels of the triangles crossing the plane at height h.
std::set<uint32_t> labels_at(const TriMesh& m, double h) {
  std::set<uint32_t> out;
  for (size_t f = 0; f < m.triangles.size(); ++f) {
    double lo = 1e300, hi = -1e300;
    for (uint32_t v : m.triangles[f]) {
      lo = std::min(lo, m.positions[v][2]);
      hi = std::max(hi, m.positions[v][2]);
    }
    if (lo <= h && h <= hi) out.insert(m.face_labels[f]);
  }
  return out;
}

std::string run(const std::string& command) { return test::run_command(command); }

// A sphere r = 10 mm centred at z = 5 painted in three bands by face centroid:
// `bottom` below z = -4, `middle` up to 4, `top` above, with these label values.
AttributedMesh three_bands(uint32_t bottom, uint32_t middle, uint32_t top) {
  auto model = fixtures::sphere_with_cap(10, 3, 5);
  for (size_t f = 0; f < model.mesh.triangles.size(); ++f) {
    double z = 0;
    for (uint32_t v : model.mesh.triangles[f]) z += model.mesh.positions[v][2] / 3;
    model.mesh.face_labels[f] = z < -4 ? bottom : z < 4 ? middle : top;
  }
  model.palette.entries = {{middle, "middle", {40, 200, 40, 255}}, {bottom, "bottom", {200, 40, 40, 255}},
                           {top, "top", {40, 40, 200, 255}}};
  return model;
}

// `volseg convert` to 3MF writes labels as PrusaSlicer paint; Debian's
// prusa-slicer, set up for three extruders, slices the output, and every layer
// is printed with the extruders of the labels its cross-section meets.
TEST(IoPrusaSlicer, ConvertedPaintSlicesWithOneExtruderPerLabel) {
  // Three bands (label values 3 < 7 < 9: extruders 1, 2, 3 = T0, T1, T2).
  const auto model = three_bands(7, 3, 9);
  const auto dir = test::temp_dir();
  ASSERT_TRUE(write_mesh(dir / "bands.ply", model).ok());
  ASSERT_EQ(run(std::string(VOLSEG_CLI_PATH) + " convert " + (dir / "bands.ply").string() + " -o " +
                (dir / "bands.3mf").string()),
            "");
  write_bytes(dir / "three.ini",
              "printer_technology = FFF\nbed_shape = 0x0,200x0,200x200,0x200\n"
              "nozzle_diameter = 0.6,0.6,0.6\nlayer_height = 0.5\nfirst_layer_height = 0.5\n"
              "perimeters = 1\ntop_solid_layers = 0\nbottom_solid_layers = 0\nfill_density = 0%\n"
              "skirts = 0\nwipe_tower = 0\n");
  const std::string log = run("prusa-slicer --export-gcode --load " + (dir / "three.ini").string() + " -o " +
                              (dir / "bands.gcode").string() + " " + (dir / "bands.3mf").string());
  ASSERT_TRUE(std::filesystem::exists(dir / "bands.gcode")) << log;
  int changes = 0;
  const auto layers = tools_per_layer(read_bytes(dir / "bands.gcode"), changes);
  // PrusaSlicer puts the model on the bed: G-code z = model z - zmin.
  const double zmin = bounding_box(model.mesh.positions).min[2];
  const std::map<uint32_t, int> tool_of = {{3, 0}, {7, 1}, {9, 2}};
  size_t compared = 0;
  std::map<int, int> layers_of_tool;
  for (const auto& [top, tools] : layers) {
    for (int t : tools) ++layers_of_tool[t];
    // Compare where the labels do not change within a layer and a half (the
    // slicer projects paint a little into the neighbouring layers).
    const auto here = labels_at(model.mesh, zmin + top - 0.25);
    if (labels_at(model.mesh, zmin + top - 1.0) != here || labels_at(model.mesh, zmin + top + 0.5) != here)
      continue;
    std::set<int> want;
    for (uint32_t l : here) want.insert(tool_of.at(l));
    EXPECT_EQ(tools, want) << "layer at z " << top;
    ++compared;
  }
  EXPECT_GE(layers.size(), 38u);  // 20 mm at 0.5 mm
  EXPECT_GE(compared, 25u);
  for (int t = 0; t < 3; ++t) EXPECT_GE(layers_of_tool[t], 5) << "T" << t;
  // Bottom to top: T1, T0, T2. A tool changes only where two bands share a
  // layer (the slicer orders each layer's tools to save changes).
  std::map<int, double> first, last;
  size_t mixed = 0;
  for (const auto& [top, tools] : layers) {
    mixed += tools.size() > 1;
    for (int t : tools) {
      if (!first.count(t)) first[t] = top;
      last[t] = top;
    }
  }
  EXPECT_LT(first[1], first[0]);
  EXPECT_LT(first[0], first[2]);
  EXPECT_LT(last[1], last[0]);
  EXPECT_LT(last[0], last[2]);
  EXPECT_GE(changes, 2);
  EXPECT_LE(static_cast<size_t>(changes), mixed + 2);
}

// A 3MF that PrusaSlicer itself saved: our painted output loaded and exported
// again by `prusa-slicer --export-3mf` (which moves the model onto the bed and
// writes the paint with its own TriangleSelector) reads back with the same
// faces per label and the same area per label.
TEST(IoPrusaSlicer, PaintSavedByPrusaSlicerReadsBack) {
  const auto model = three_bands(2, 1, 3);
  const auto dir = test::temp_dir();
  ASSERT_TRUE(write_mesh(dir / "bands.3mf", model).ok());
  const std::string log = run("prusa-slicer --export-3mf -o " + (dir / "resaved.3mf").string() + " " +
                              (dir / "bands.3mf").string());
  ASSERT_TRUE(std::filesystem::exists(dir / "resaved.3mf")) << log;
  auto back = read_mesh(dir / "resaved.3mf");
  ASSERT_TRUE(back.ok()) << back.error().to_string();
  ASSERT_EQ(back->mesh.triangles.size(), model.mesh.triangles.size());
  auto per_label = [](const TriMesh& m) {
    std::map<uint32_t, std::pair<size_t, double>> out;
    for (size_t f = 0; f < m.triangles.size(); ++f) {
      const auto& t = m.triangles[f];
      const Vec3 &a = m.positions[t[0]], &b = m.positions[t[1]], &c = m.positions[t[2]];
      const Vec3 u{b[0] - a[0], b[1] - a[1], b[2] - a[2]}, v{c[0] - a[0], c[1] - a[1], c[2] - a[2]};
      const double x = u[1] * v[2] - u[2] * v[1], y = u[2] * v[0] - u[0] * v[2], z = u[0] * v[1] - u[1] * v[0];
      auto& [n, area] = out[m.face_labels[f]];
      ++n;
      area += std::sqrt(x * x + y * y + z * z) / 2;
    }
    return out;
  };
  const auto want = per_label(model.mesh), got = per_label(back->mesh);
  ASSERT_EQ(got.size(), 3u);
  for (const auto& [label, na] : want) {
    ASSERT_TRUE(got.count(label)) << "label " << label;
    EXPECT_EQ(got.at(label).first, na.first) << "label " << label;
    EXPECT_NEAR(got.at(label).second, na.second, 1e-3 * na.second) << "label " << label;
  }
}

// ------------------------------------------------------------------ Draco --

TEST(IoDraco, ErrorBelowOneMicronOn300mmModel) {
  auto m = fixtures::sphere_with_cap(150, 5, 60);  // 300 mm across, 20,480 faces
  ASSERT_NEAR(bounding_box(m.mesh.positions).max[0] - bounding_box(m.mesh.positions).min[0], 300, 1);
  auto bytes = write_mesh_to_memory(m, MeshFormat::kDraco);
  ASSERT_TRUE(bytes.ok()) << bytes.error().to_string();
  auto r = read_mesh_from_memory(*bytes, MeshFormat::kDraco);
  ASSERT_TRUE(r.ok()) << r.error().to_string();
  FaceMatch fm = match_faces(m.mesh, r->mesh, 1e-3);
  EXPECT_EQ(fm.unmatched, 0u);
  EXPECT_LT(fm.max_error, 1e-3);
  EXPECT_LE(fm.max_error, WriteOptions{}.draco_max_error_mm);  // the automatic choice's target
  RecordProperty("draco_max_error_um", std::to_string(fm.max_error * 1000));
  RecordProperty("draco_bytes", std::to_string(bytes->size()));
  std::printf("[ draco ] 300 mm sphere: max error %.3f um, %zu bytes\n", fm.max_error * 1000,
              bytes->size());
  expect_round_trip(m, *r, {1e-3, true, true, true});
  // Coarse explicit quantization really is coarser: the bound above is not vacuous.
  WriteOptions coarse;
  coarse.draco_position_bits = 8;
  auto cb = write_mesh_to_memory(m, MeshFormat::kDraco, coarse);
  ASSERT_TRUE(cb.ok());
  auto cr = read_mesh_from_memory(*cb, MeshFormat::kDraco);
  ASSERT_TRUE(cr.ok());
  EXPECT_GT(match_faces(m.mesh, cr->mesh, 2.0).max_error, 0.05);
  EXPECT_LT(cb->size(), bytes->size());
}

TEST(IoDraco, LabelAttributeAndPaletteMetadata) {
  auto m = relabeled(fixtures::sphere_with_cap(), {{0, 7}, {1, 42}});
  auto bytes = write_mesh_to_memory(m, MeshFormat::kDraco);
  ASSERT_TRUE(bytes.ok());
  EXPECT_NE(bytes->find("volseg_palette"), std::string::npos);
  auto r = read_mesh_from_memory(*bytes, MeshFormat::kDraco);
  ASSERT_TRUE(r.ok()) << r.error().to_string();
  EXPECT_EQ(used_labels(r->mesh), (std::vector<uint32_t>{7, 42}));
  expect_round_trip(m, *r, {1e-3, true, true, true});
  WriteOptions bad;
  bad.draco_position_bits = 31;
  auto e = write_mesh_to_memory(m, MeshFormat::kDraco, bad);
  ASSERT_FALSE(e.ok());
  EXPECT_EQ(e.error().code, ErrorCode::kInvalidOption);
}

// The recipe of docs/formats.md ("Producing a Draco file from your own code"),
// verbatim: one corner triple of float xyz (mm) per face, one label per face.
std::string encode_labelled_mesh(const std::vector<std::array<float, 9>>& faces,
                                 const std::vector<uint32_t>& labels,
                                 const std::string& palette_json) {
  draco::TriangleSoupMeshBuilder builder;
  builder.Start(static_cast<int>(faces.size()));
  const int pos = builder.AddAttribute(draco::GeometryAttribute::POSITION, 3, draco::DT_FLOAT32);
  const int lab = builder.AddAttribute(draco::GeometryAttribute::GENERIC, 1, draco::DT_INT32);
  for (size_t f = 0; f < faces.size(); ++f) {
    const draco::FaceIndex fi(static_cast<uint32_t>(f));
    builder.SetAttributeValuesForFace(pos, fi, &faces[f][0], &faces[f][3], &faces[f][6]);
    const int32_t label = static_cast<int32_t>(labels[f]);
    builder.SetPerFaceAttributeValueForFace(lab, fi, &label);
  }
  // Geometry metadata first: AddMetadata replaces the metadata AddAttributeMetadata creates.
  auto geometry = std::make_unique<draco::GeometryMetadata>();
  geometry->AddEntryString("volseg_palette", palette_json);
  geometry->AddEntryString("units", "mm");
  builder.AddMetadata(std::move(geometry));
  auto label_md = std::make_unique<draco::AttributeMetadata>();
  label_md->AddEntryString("name", "label");
  builder.AddAttributeMetadata(lab, std::move(label_md));
  std::unique_ptr<draco::Mesh> mesh = builder.Finalize();
  if (!mesh) return {};

  draco::Encoder encoder;
  encoder.SetAttributeQuantization(draco::GeometryAttribute::POSITION, 20);  // 300 mm: < 0.25 µm
  encoder.SetSpeedOptions(5, 5);
  draco::EncoderBuffer buffer;
  if (!encoder.EncodeMeshToBuffer(*mesh, &buffer).ok()) return {};
  return std::string(buffer.data(), buffer.size());
}

TEST(IoDraco, IntegratorRecipeFromDocs) {
  auto m = relabeled(fixtures::sphere_with_cap(), {{0, 3}, {1, 9}});
  std::vector<std::array<float, 9>> faces;
  for (const auto& t : m.mesh.triangles) {
    std::array<float, 9> c;
    for (int k = 0; k < 3; ++k)
      for (int d = 0; d < 3; ++d) c[3 * k + d] = static_cast<float>(m.mesh.positions[t[k]][d]);
    faces.push_back(c);
  }
  m.palette.entries = {{3, "PLA white", {250, 250, 250, 255}}, {9, "PLA red", {200, 0, 0, 255}}};
  const std::string bytes = encode_labelled_mesh(
      faces, m.mesh.face_labels,
      R"([{"label":3,"name":"PLA white","color":"#fafafaff"},)"
      R"({"label":9,"name":"PLA red","color":"#c80000ff"}])");
  ASSERT_FALSE(bytes.empty());
  auto r = read_mesh_from_memory(bytes, MeshFormat::kUnknown);
  ASSERT_TRUE(r.ok()) << r.error().to_string();
  expect_round_trip(m, *r, {1e-3, true, true, true});
  EXPECT_TRUE(test::topology(r->mesh).closed_manifold_oriented());  // welded again
}

// ------------------------------------------------- detection and dispatch --

TEST(IoDetect, NamesExtensionsAndMagic) {
  EXPECT_EQ(parse_format("STL"), MeshFormat::kStl);
  EXPECT_EQ(parse_format("draco"), MeshFormat::kDraco);
  EXPECT_EQ(parse_format("xyz"), MeshFormat::kUnknown);
  EXPECT_EQ(format_from_path("a/b/Part.3MF"), MeshFormat::k3mf);
  EXPECT_EQ(format_from_path("noext"), MeshFormat::kUnknown);
  for (MeshFormat f : kAllFormats) {
    EXPECT_EQ(parse_format(format_name(f)), f);
    for (bool binary : {true, false}) {
      std::string b = valid_bytes(f, binary);
      EXPECT_EQ(sniff_format(b, b.size()), f) << format_name(f) << " binary=" << binary;
    }
  }
  EXPECT_EQ(sniff_format("COFF\n"), MeshFormat::kOff);
  EXPECT_EQ(sniff_format("# comment\nv 1 2 3\n"), MeshFormat::kObj);
  EXPECT_EQ(sniff_format("hello world"), MeshFormat::kUnknown);
  EXPECT_EQ(sniff_format(""), MeshFormat::kUnknown);
}

TEST(IoErrors, FilesystemAndFormat) {
  auto dir = test::temp_dir();
  auto missing = read_mesh(dir / "absent.ply");
  ASSERT_FALSE(missing.ok());
  EXPECT_EQ(missing.error().code, ErrorCode::kIoError);
  EXPECT_NE(missing.error().message.find("absent.ply"), std::string::npos);
  auto directory = read_mesh(dir);
  ASSERT_FALSE(directory.ok());
  EXPECT_EQ(directory.error().code, ErrorCode::kIoError);
  write_bytes(dir / "x.xyz", "hello world\n");
  auto unknown = read_mesh(dir / "x.xyz");
  ASSERT_FALSE(unknown.ok());
  EXPECT_EQ(unknown.error().code, ErrorCode::kUnknownFormat);
  // Unknown extension, known magic: sniffed.
  write_bytes(dir / "x.bin", valid_bytes(MeshFormat::kPly));
  EXPECT_TRUE(read_mesh(dir / "x.bin").ok());
  // Size limit checked before reading.
  ReadOptions tiny;
  tiny.max_bytes = 100;
  auto big = read_mesh(dir / "x.bin", tiny);
  ASSERT_FALSE(big.ok());
  EXPECT_EQ(big.error().code, ErrorCode::kTooLarge);
  // Writing: unknown extension, unwritable place, inconsistent mesh.
  auto m = fixtures::cube_six_colors(20, 2);
  EXPECT_EQ(write_mesh(dir / "out.xyz", m).error().code, ErrorCode::kUnknownFormat);
  EXPECT_EQ(write_mesh(dir / "no" / "such" / "dir.ply", m).error().code, ErrorCode::kIoError);
  auto broken = m;
  broken.mesh.triangles[3][1] = 9999;
  auto s = write_mesh(dir / "broken.ply", broken);
  EXPECT_EQ(s.error().code, ErrorCode::kIndexOutOfRange);
  EXPECT_NE(s.error().message.find("face 3"), std::string::npos);
  broken = m;
  broken.mesh.face_labels.pop_back();
  EXPECT_EQ(write_mesh(dir / "broken.ply", broken).error().code, ErrorCode::kInvalidOption);
}

TEST(IoErrors, EmptyGarbageAndWrongMagic) {
  const std::string garbage = [] {
    std::string g(4096, '\0');
    uint32_t x = 12345;
    for (char& c : g) c = static_cast<char>((x = x * 1103515245u + 12345u) >> 24);
    return g;
  }();
  for (MeshFormat f : kAllFormats) {
    auto empty = read_mesh_from_memory("", f);
    ASSERT_FALSE(empty.ok()) << format_name(f);
    EXPECT_EQ(empty.error().code, ErrorCode::kParseError) << format_name(f) << ": " << empty.error().message;
    auto junk = read_mesh_from_memory(garbage, f);
    ASSERT_FALSE(junk.ok()) << format_name(f);
    EXPECT_EQ(junk.error().code, ErrorCode::kParseError) << format_name(f) << ": " << junk.error().message;
    // Another format's bytes under this format's name.
    MeshFormat other = f == MeshFormat::kPly ? MeshFormat::kOff : MeshFormat::kPly;
    auto wrong = read_mesh_from_memory(valid_bytes(other), f);
    ASSERT_FALSE(wrong.ok()) << format_name(f);
    EXPECT_EQ(wrong.error().code, ErrorCode::kParseError) << format_name(f) << ": " << wrong.error().message;
  }
  auto dir = test::temp_dir();
  write_bytes(dir / "empty.off", "");
  EXPECT_EQ(read_mesh(dir / "empty.off").error().code, ErrorCode::kParseError);
  write_bytes(dir / "empty", "");
  EXPECT_EQ(read_mesh(dir / "empty").error().code, ErrorCode::kUnknownFormat);
  // Well-formed but without triangles.
  auto none = read_mesh_from_memory("OFF\n3 0 0\n0 0 0\n1 0 0\n0 1 0\n", MeshFormat::kOff);
  ASSERT_FALSE(none.ok());
  EXPECT_EQ(none.error().code, ErrorCode::kNoFaces);
}

TEST(IoErrors, AbsurdCountsDoNotAllocate) {
  ReadOptions unlimited;
  unlimited.max_faces = UINT64_MAX;
  unlimited.max_vertices = UINT64_MAX;
  const std::string ply = "ply\nformat binary_little_endian 1.0\nelement vertex 3\nproperty float x\n"
                          "property float y\nproperty float z\nelement face 1000000000000\n"
                          "property list uchar int vertex_indices\nend_header\n" +
                          std::string(36 + 13, '\0');
  auto by_limit = read_mesh_from_memory(ply, MeshFormat::kPly);
  ASSERT_FALSE(by_limit.ok());
  EXPECT_EQ(by_limit.error().code, ErrorCode::kTooLarge);
  EXPECT_NE(by_limit.error().message.find("1000000000000"), std::string::npos);
  auto by_size = read_mesh_from_memory(ply, MeshFormat::kPly, unlimited);
  ASSERT_FALSE(by_size.ok());
  EXPECT_EQ(by_size.error().code, ErrorCode::kParseError) << by_size.error().message;

  const std::string off = "OFF\n3 1000000000000 0\n0 0 0\n1 0 0\n0 1 0\n3 0 1 2\n";
  EXPECT_EQ(read_mesh_from_memory(off, MeshFormat::kOff).error().code, ErrorCode::kTooLarge);
  EXPECT_EQ(read_mesh_from_memory(off, MeshFormat::kOff, unlimited).error().code, ErrorCode::kParseError);
  const std::string off_v = "OFF\n1000000000000 1 0\n0 0 0\n";
  EXPECT_EQ(read_mesh_from_memory(off_v, MeshFormat::kOff, unlimited).error().code, ErrorCode::kParseError);

  std::string stl = valid_bytes(MeshFormat::kStl, true);
  const uint32_t huge = 4000000000u;
  std::memcpy(stl.data() + 80, &huge, 4);
  // Binary STL: the 84 + 50·n size rule rejects the count before any limit.
  EXPECT_EQ(read_mesh_from_memory(stl, MeshFormat::kStl).error().code, ErrorCode::kParseError);
  EXPECT_EQ(read_mesh_from_memory(stl, MeshFormat::kStl, unlimited).error().code, ErrorCode::kParseError);

  ReadOptions few;
  few.max_faces = 10;
  for (MeshFormat f : kAllFormats) {
    auto r = read_mesh_from_memory(valid_bytes(f), f, few);
    ASSERT_FALSE(r.ok()) << format_name(f);
    EXPECT_EQ(r.error().code, ErrorCode::kTooLarge) << format_name(f) << ": " << r.error().message;
  }
}

TEST(IoErrors, IndexOutOfRangeNamesTheFace) {
  auto ply = read_mesh_from_memory(ascii_tet("", {"", "", "", ""}).replace(
                                       ascii_tet("", {"", "", "", ""}).find("3 0 1 3"), 7, "3 0 1 9"),
                                   MeshFormat::kPly);
  ASSERT_FALSE(ply.ok());
  EXPECT_EQ(ply.error().code, ErrorCode::kIndexOutOfRange);
  EXPECT_NE(ply.error().message.find("face 1"), std::string::npos) << ply.error().message;
  std::string off = off_tet({"", "", "", ""});
  off.replace(off.find("3 0 3 2"), 7, "3 0 3 4");
  auto o = read_mesh_from_memory(off, MeshFormat::kOff);
  ASSERT_FALSE(o.ok());
  EXPECT_EQ(o.error().code, ErrorCode::kIndexOutOfRange);
  EXPECT_NE(o.error().message.find("face 2"), std::string::npos) << o.error().message;
  EXPECT_NE(o.error().message.find("line 10"), std::string::npos) << o.error().message;
}

TEST(IoErrors, TruncatedBinaryFiles) {
  for (MeshFormat f : {MeshFormat::kStl, MeshFormat::kPly}) {
    const std::string b = valid_bytes(f, true);
    auto r = read_mesh_from_memory(std::string_view(b).substr(0, b.size() - 10), f);
    ASSERT_FALSE(r.ok()) << format_name(f);
    EXPECT_EQ(r.error().code, ErrorCode::kParseError) << format_name(f);
    EXPECT_TRUE(r.error().message.find("byte") != std::string::npos ||
                r.error().message.find("truncated") != std::string::npos)
        << r.error().message;
  }
}

// Deterministic fuzzing: every reader, on truncations and byte flips of a
// valid file, returns (a mesh or an input error) and never crashes.
// VOLSEG_FUZZ_ITERATIONS raises the number of flip trials (default 300).
TEST(IoFuzz, TruncateAndFlipEveryReader) {
  const char* env = std::getenv("VOLSEG_FUZZ_ITERATIONS");
  const int trials = env ? std::max(1, std::atoi(env)) : 300;
  for (MeshFormat f : kAllFormats) {
    for (bool binary : {true, false}) {
      if (!binary && f != MeshFormat::kStl && f != MeshFormat::kPly) continue;
      const std::string valid = valid_bytes(f, binary);
      ASSERT_FALSE(valid.empty());
      size_t ok = 0, errors = 0;
      auto check = [&](std::string_view bytes) {
        auto r = read_mesh_from_memory(bytes, f);
        if (r.ok()) {
          ++ok;
          for (const auto& t : r->mesh.triangles)
            for (uint32_t v : t) ASSERT_LT(v, r->mesh.positions.size());
          ASSERT_EQ(r->mesh.face_labels.size(), r->mesh.triangles.size());
        } else {
          ++errors;
          EXPECT_TRUE(is_input_error(r.error().code)) << format_name(f) << ": " << r.error().to_string();
        }
      };
      const size_t step = std::max<size_t>(1, valid.size() / 400);
      for (size_t n = 0; n < valid.size(); n += step) check(std::string_view(valid).substr(0, n));
      uint32_t x = 2024u + static_cast<uint32_t>(f);
      auto rnd = [&] { return (x = x * 1664525u + 1013904223u) >> 8; };
      for (int trial = 0; trial < trials; ++trial) {
        std::string b = valid;
        const int flips = 1 + static_cast<int>(rnd() % 8);
        for (int k = 0; k < flips; ++k) b[rnd() % b.size()] ^= static_cast<char>(1 + rnd() % 255);
        check(b);
      }
      EXPECT_GT(errors, 0u) << format_name(f);
      std::printf("[ fuzz ] %s%s: %zu ok, %zu errors\n", format_name(f),
                  binary ? "" : " ascii", ok, errors);
    }
  }
}


// Third-party route from docs/formats.md: Debian's draco_encoder keeps an
// OBJ's materials as a per-face GENERIC attribute, which volseg reads as
// labels; from a PLY it drops the face `label` property, and the single label
// left is refused as "nothing to segment".
TEST(IoDraco, DracoEncoderRoutes) {
  const auto dir = test::temp_dir();
  const auto model = fixtures::sphere_with_cap(20, 3, 8);
  ASSERT_TRUE(write_mesh(dir / "m.obj", model).ok());
  {  // draco_encoder reads float32 or int32 positions only (our writer uses double)
    std::string ply = "ply\nformat ascii 1.0\nelement vertex " + std::to_string(model.mesh.num_vertices()) +
                      "\nproperty float x\nproperty float y\nproperty float z\nelement face " +
                      std::to_string(model.mesh.num_faces()) +
                      "\nproperty list uchar int vertex_indices\nproperty int label\nend_header\n";
    char buf[128];
    for (const auto& p : model.mesh.positions) {
      std::snprintf(buf, sizeof buf, "%.9g %.9g %.9g\n", p[0], p[1], p[2]);
      ply += buf;
    }
    for (size_t f = 0; f < model.mesh.num_faces(); ++f) {
      const Tri& t = model.mesh.triangles[f];
      std::snprintf(buf, sizeof buf, "3 %u %u %u %u\n", t[0], t[1], t[2], model.mesh.face_labels[f]);
      ply += buf;
    }
    write_bytes(dir / "m.ply", ply);
    auto direct = read_mesh(dir / "m.ply");  // volseg itself reads the labels
    ASSERT_TRUE(direct.ok());
    EXPECT_EQ(used_labels(direct->mesh).size(), 2u);
  }
  for (const char* in : {"m.obj", "m.ply"}) {
    const std::string out = std::string(in) + ".drc";
    const std::string log = run("draco_encoder -qp 0 -i " + (dir / in).string() + " -o " + (dir / out).string());
    ASSERT_TRUE(std::filesystem::exists(dir / out)) << log;
  }
  auto obj = read_mesh(dir / "m.obj.drc");
  ASSERT_TRUE(obj.ok()) << obj.error().to_string();
  // Same faces, same partition into labels (names become "label N"), exact positions.
  expect_round_trip(model, *obj, {2e-6, false, false, false});
  auto ply = read_mesh(dir / "m.ply.drc");
  ASSERT_TRUE(ply.ok()) << ply.error().to_string();
  EXPECT_EQ(used_labels(ply->mesh).size(), 1u);
  Context ctx;
  ValidationResult v = validate(*ply, {}, ctx);
  ASSERT_FALSE(v.report.ok());
  EXPECT_EQ(v.report.first_error().code, ErrorCode::kSingleLabel);
}
}  // namespace
}  // namespace volseg

// ===================================================================
// Issue 23 (fuzz23): PLY, OFF, STL and Draco refuse out-of-range numbers
// with the exact value, and read in memory bounded by a small multiple of the
// input plus the mesh. Peak heap is measured by core's counting operator new
// (detail/heap_budget.h; only while a HeapPeak is alive).
// ===================================================================

#include "detail/heap_budget.h"

namespace volseg::issue23 {

// Peak heap bytes allocated (net) between construction and peak().
class HeapPeak {
 public:
  HeapPeak() { detail::heap_count::start(); }
  ~HeapPeak() { detail::heap_count::stop(); }
  int64_t peak() const { return detail::heap_count::peak(); }
};

}  // namespace volseg::issue23

namespace volseg::issue23 {
namespace {

// The mesh's own bytes: what the reader returns.
int64_t mesh_bytes(const AttributedMesh& m) {
  return static_cast<int64_t>(m.mesh.positions.capacity() * sizeof(Vec3) +
                              m.mesh.triangles.capacity() * sizeof(Tri) +
                              m.mesh.face_labels.capacity() * sizeof(uint32_t));
}

// Reads `bytes`, which must succeed, and checks the peak heap: at most 4× the
// input plus the mesh plus 1 MiB of fixed costs.
void expect_bounded(const std::string& bytes, MeshFormat f, const char* what) {
  ReadOptions o;
  o.max_faces = o.max_vertices = UINT64_MAX;
  int64_t peak = 0, mesh = 0;
  {
    HeapPeak heap;
    auto r = read_mesh_from_memory(bytes, f, o);
    ASSERT_TRUE(r.ok()) << what << ": " << r.error().to_string();
    mesh = mesh_bytes(*r);
    peak = heap.peak();
  }
  const auto input = static_cast<int64_t>(bytes.size());
  EXPECT_LE(peak, 4 * input + mesh + (1 << 20))
      << what << ": input " << input << " B, mesh " << mesh << " B, peak " << peak << " B";
  std::printf("[ memory ] %s: input %lld B, mesh %lld B, peak heap %lld B\n", what,
              static_cast<long long>(input), static_cast<long long>(mesh), static_cast<long long>(peak));
}

// The refusal of `bytes`: its code, and each of `words` in its message.
void expect_refused(const std::string& bytes, MeshFormat f, ErrorCode code,
                    const std::vector<std::string>& words, const ReadOptions& o = {}) {
  auto r = read_mesh_from_memory(bytes, f, o);
  ASSERT_FALSE(r.ok()) << bytes.substr(0, 200);
  EXPECT_EQ(r.error().code, code) << r.error().to_string();
  for (const auto& w : words)
    EXPECT_NE(r.error().message.find(w), std::string::npos) << "'" << w << "' not in: " << r.error().message;
}

std::string ply_tet(const std::string& vertex_type, const std::string& face_props,
                    const std::vector<std::string>& vertices, const std::vector<std::string>& faces) {
  std::string s = "ply\nformat ascii 1.0\nelement vertex " + std::to_string(vertices.size()) + "\n";
  for (const char* c : {"x", "y", "z"}) s += "property " + vertex_type + " " + c + "\n";
  s += "element face " + std::to_string(faces.size()) + "\nproperty list uchar int vertex_indices\n" +
       face_props + "end_header\n";
  for (const auto& v : vertices) s += v + "\n";
  for (const auto& f : faces) s += f + "\n";
  return s;
}

const std::vector<std::string> kTetVertices = {"0 0 0", "1 0 0", "0 1 0", "0 0 1"};

TEST(Issue23Ply, HugeCountsInATinyFileAreRefusedBeforeAllocating) {
  ReadOptions unlimited;
  unlimited.max_faces = unlimited.max_vertices = UINT64_MAX;
  const std::string head = "ply\nformat binary_little_endian 1.0\nelement vertex 2147483648\n"
                           "property float x\nproperty float y\nproperty float z\n"
                           "element face 1\nproperty list uchar int vertex_indices\nend_header\n";
  HeapPeak heap;
  expect_refused(head + std::string(64, '\0'), MeshFormat::kPly, ErrorCode::kTooLarge, {"2147483648"});
  expect_refused(head + std::string(64, '\0'), MeshFormat::kPly, ErrorCode::kParseError,
                 {"2147483648", "64 bytes"}, unlimited);
  // "end_header" as the file's last bytes, without a newline: nothing follows.
  std::string no_newline = head;
  no_newline.pop_back();
  expect_refused(no_newline, MeshFormat::kPly, ErrorCode::kParseError, {"2147483648", "0 bytes"},
                 unlimited);
  EXPECT_LT(heap.peak(), 1 << 20);
  // A header of 100000 declarations.
  std::string many = "ply\nformat ascii 1.0\n";
  for (int i = 0; i < 100000; ++i) many += "element e 0\n";
  expect_refused(many + "end_header\n", MeshFormat::kPly, ErrorCode::kTooLarge, {"line 4099", "4096"});
}

TEST(Issue23Ply, OutOfRangeValuesNameTheValue) {
  const std::vector<std::string> faces = {"3 0 2 1", "3 0 1 3", "3 0 3 2", "3 1 2 3"};
  auto with_face = [&](int f, const std::string& text) {
    auto v = faces;
    v[f] = text;
    return v;
  };
  // An index past int's range; an index in range but past the vertices.
  expect_refused(ply_tet("float", "", kTetVertices, with_face(1, "3 0 1 4294967300")), MeshFormat::kPly,
                 ErrorCode::kParseError, {"'4294967300'", "out of range for int"});
  expect_refused(ply_tet("float", "", kTetVertices, with_face(1, "3 0 1 99999999999999999999")),
                 MeshFormat::kPly, ErrorCode::kParseError, {"'99999999999999999999'", "out of range"});
  expect_refused(ply_tet("float", "", kTetVertices, with_face(1, "3 0 1 2147483647")), MeshFormat::kPly,
                 ErrorCode::kIndexOutOfRange, {"face 1", "vertex 2147483647"});
  // A list count past uchar, a label past uint, a negative uint.
  expect_refused(ply_tet("float", "", kTetVertices, with_face(2, "259 0 1 2")), MeshFormat::kPly,
                 ErrorCode::kParseError, {"'259'", "uchar"});
  expect_refused(ply_tet("float", "property uint label\n", kTetVertices,
                         {"3 0 2 1 1", "3 0 1 3 4294967296", "3 0 3 2 1", "3 1 2 3 1"}),
                 MeshFormat::kPly, ErrorCode::kParseError, {"'4294967296'", "uint"});
  // Colours: an int channel past 255, a float channel past 1.
  expect_refused(ply_tet("float", "property int red\nproperty int green\nproperty int blue\n", kTetVertices,
                         {"3 0 2 1 1 2 3", "3 0 1 3 1 300 3", "3 0 3 2 1 2 3", "3 1 2 3 1 2 3"}),
                 MeshFormat::kPly, ErrorCode::kParseError, {"face 1", "green 300", "0..255"});
  expect_refused(ply_tet("float", "property float red\nproperty float green\nproperty float blue\n",
                         kTetVertices, {"3 0 2 1 1 0 0", "3 0 1 3 1 0 0", "3 0 3 2 1.5 0 0", "3 1 2 3 1 0 0"}),
                 MeshFormat::kPly, ErrorCode::kParseError, {"face 2", "red 1.5", "0..1"});
  // Coordinates past float's or double's range.
  expect_refused(ply_tet("float", "", {"0 0 0", "1 0 0", "0 1e39 0", "0 0 1"}, faces), MeshFormat::kPly,
                 ErrorCode::kParseError, {"vertex 2", "'1e39'", "out of range for float"});
  expect_refused(ply_tet("double", "", {"0 0 0", "1 0 0", "0 1 0", "0 0 1e999"}, faces), MeshFormat::kPly,
                 ErrorCode::kParseError, {"vertex 3", "'1e999'", "out of range for double"});
  // The same values in range are read.
  auto ok = read_mesh_from_memory(ply_tet("double", "property uint label\n", {"0 0 0", "1 0 0", "0 1e300 0", "0 0 1"},
                                          {"3 0 2 1 4294967295", "3 0 1 3 0", "3 0 3 2 0", "3 1 2 3 0"}),
                                  MeshFormat::kPly);
  ASSERT_TRUE(ok.ok()) << ok.error().to_string();
  EXPECT_EQ(ok->mesh.face_labels[0], 4294967295u);
}

// Binary PLY: n vertices of uchar coordinates, one polygon of all of them
// (uint count, uchar indices), so each input byte is one triangle.
std::string ply_one_polygon(uint32_t n) {
  std::string s = "ply\nformat binary_little_endian 1.0\nelement vertex " + std::to_string(n) +
                  "\nproperty uchar x\nproperty uchar y\nproperty uchar z\nelement face 1\n"
                  "property list uint uchar vertex_indices\nend_header\n";
  for (uint32_t i = 0; i < n; ++i) {
    s.push_back(static_cast<char>(i % 200));
    s.push_back(static_cast<char>((i * 7) % 200));
    s.push_back(0);
  }
  s.append(reinterpret_cast<const char*>(&n), 4);
  for (uint32_t i = 0; i < n; ++i) s.push_back(static_cast<char>(i % 256));
  return s;
}

TEST(Issue23Ply, MemoryIsBoundedByTheInputAndTheMesh) {
  expect_bounded(ply_one_polygon(256), MeshFormat::kPly, "ply: a 256-gon");
  expect_bounded(ply_one_polygon(200000), MeshFormat::kPly, "ply: one 200000-gon");
  // Many triangles, binary and ascii.
  AttributedMesh grid = fixtures::sphere_with_cap();
  for (bool binary : {true, false}) {
    WriteOptions w;
    w.binary = binary;
    auto bytes = write_mesh_to_memory(grid, MeshFormat::kPly, w);
    ASSERT_TRUE(bytes.ok());
    expect_bounded(*bytes, MeshFormat::kPly, binary ? "ply: sphere, binary" : "ply: sphere, ascii");
  }
}

TEST(Issue23Off, HugeCountsAndOverflowingNumbersAreRefused) {
  ReadOptions unlimited;
  unlimited.max_faces = unlimited.max_vertices = UINT64_MAX;
  HeapPeak heap;
  expect_refused("OFF\n2147483648 1 0\n0 0 0\n", MeshFormat::kOff, ErrorCode::kParseError,
                 {"2147483648", "bytes"}, unlimited);
  expect_refused("OFF\n99999999999999999999 1 0\n", MeshFormat::kOff, ErrorCode::kParseError,
                 {"'99999999999999999999'", "out of range"});
  // A face's vertex count at 2^64 - 1 (n + 1 wrapped to 0 before).
  expect_refused("OFF\n3 1 0\n0 0 0\n1 0 0\n0 1 0\n18446744073709551615 0 1 2\n", MeshFormat::kOff,
                 ErrorCode::kParseError, {"face 0", "18446744073709551615"});
  expect_refused("OFF\n3 1 0\n0 0 0\n1 0 0\n0 1 0\n3 0 1 4294967300\n", MeshFormat::kOff,
                 ErrorCode::kIndexOutOfRange, {"face 0", "vertex 4294967300"});
  expect_refused("OFF\n3 1 0\n0 0 0\n1 0 0\n0 1 0\n3 0 1 99999999999999999999\n", MeshFormat::kOff,
                 ErrorCode::kParseError, {"face 0", "'99999999999999999999'", "out of range"});
  expect_refused("OFF\n3 1 0\n0 0 0\n1e999 0 0\n0 1 0\n3 0 1 2\n", MeshFormat::kOff, ErrorCode::kParseError,
                 {"vertex 1", "'1e999'", "out of range"});
  expect_refused("OFF\n3 1 0\n0 0 0\n1 0 0\n0 1 0\n3 0 1 2 255 256 0\n", MeshFormat::kOff,
                 ErrorCode::kParseError, {"face 0", "256", "0..255"});
  expect_refused("OFF\n3 1 0\n0 0 0\n1 0 0\n0 1 0\n3 0 1 2 0.5 -0.25 0\n", MeshFormat::kOff,
                 ErrorCode::kParseError, {"face 0", "-0.25", "0..1"});
  expect_refused("OFF\n3 1 0\n0 0 0\n1 0 0\n0 1 0\n3 0 1 2 4294967296\n", MeshFormat::kOff,
                 ErrorCode::kParseError, {"face 0", "'4294967296'", "out of range"});
  EXPECT_LT(heap.peak(), 1 << 20);
}

TEST(Issue23Off, MemoryIsBoundedByTheInputAndTheMesh) {
  // One polygon of 300000 corners on one line.
  const uint32_t n = 300000;
  std::string s = "OFF\n" + std::to_string(n) + " 1 0\n";
  for (uint32_t i = 0; i < n; ++i) s += std::to_string(i % 97) + " " + std::to_string(i % 89) + " 0\n";
  s += std::to_string(n);
  for (uint32_t i = 0; i < n; ++i) s += " " + std::to_string(i);
  s += "\n";
  expect_bounded(s, MeshFormat::kOff, "off: one 300000-gon");
  auto sphere = write_mesh_to_memory(fixtures::sphere_with_cap(), MeshFormat::kOff);
  ASSERT_TRUE(sphere.ok());
  expect_bounded(*sphere, MeshFormat::kOff, "off: sphere");
}

TEST(Issue23Stl, OutOfRangeNumbersAndCountsAreRefused) {
  expect_refused("solid x\nfacet normal 0 0 1\nouter loop\nvertex 0 0 0\nvertex 1e999 0 0\nvertex 0 1 0\n"
                 "endloop\nendfacet\nendsolid x\n",
                 MeshFormat::kStl, ErrorCode::kParseError, {"line 5", "'1e999'", "out of range"});
  std::string bin(84, '\0');
  const uint32_t n = 2147483648u;
  std::memcpy(bin.data() + 80, &n, 4);
  HeapPeak heap;
  expect_refused(bin, MeshFormat::kStl, ErrorCode::kParseError, {"2147483648", "84 + 50"});
  EXPECT_LT(heap.peak(), 1 << 20);
}

TEST(Issue23Stl, MemoryIsBoundedByTheInputAndTheMesh) {
  for (bool binary : {true, false}) {
    WriteOptions w;
    w.binary = binary;
    auto bytes = write_mesh_to_memory(fixtures::sphere_with_cap(), MeshFormat::kStl, w);
    ASSERT_TRUE(bytes.ok());
    expect_bounded(*bytes, MeshFormat::kStl, binary ? "stl: sphere, binary" : "stl: sphere, ascii");
  }
}

// A Draco header (2.2, triangular mesh, sequential or edgebreaker) followed by
// counts that the few bytes after it cannot hold.
std::string draco_claiming(uint8_t method, const std::vector<uint64_t>& counts, uint8_t after) {
  std::string s = std::string("DRACO") + char(2) + char(2) + char(1) + char(method) + std::string(2, '\0');
  if (method == 1) s.push_back('\0');  // edgebreaker: standard traversal
  for (uint64_t n : counts) {
    do {
      s.push_back(static_cast<char>((n & 0x7f) | (n > 0x7f ? 0x80 : 0)));
      n >>= 7;
    } while (n);
  }
  s.push_back(static_cast<char>(after));
  return s + std::string(32, '\0');
}

TEST(Issue23Draco, HugeCountsInATinyFileAreRefusedBeforeAllocating) {
  HeapPeak heap;
  for (const std::string& bytes :
       {draco_claiming(0, {2147483648u, 3}, 0), draco_claiming(0, {1, 2147483648u}, 1),
        draco_claiming(0, {700000000, 3}, 1), draco_claiming(1, {1u << 30, 1u << 30, 5}, 0)}) {
    auto r = read_mesh_from_memory(bytes, MeshFormat::kDraco);
    ASSERT_FALSE(r.ok());
    // Above the limits (20 million): refused from the header; else libdraco's own check.
    EXPECT_TRUE(r.error().code == ErrorCode::kParseError || r.error().code == ErrorCode::kTooLarge)
        << r.error().to_string();
  }
  EXPECT_LT(heap.peak(), 1 << 20);
}

// Found fuzzing after the budget came in: a header declaring a million faces
// within the limits made the budget (400 B a face) let a few hundred bytes take
// 600 MB. No Draco encoding holds more than about 27 faces a byte.
TEST(Issue23Draco, CountsOutOfProportionToTheInputAreRefusedFromTheHeader) {
  HeapPeak heap;
  const std::string bytes = draco_claiming(0, {1000000, 3}, 0);
  expect_refused(bytes, MeshFormat::kDraco, ErrorCode::kTooLarge,
                 {"byte 11", "declares 1000000 faces in " + std::to_string(bytes.size()) + " bytes",
                  "128 a byte"});
  const std::string points = draco_claiming(0, {3, 1000000}, 0);
  expect_refused(points, MeshFormat::kDraco, ErrorCode::kTooLarge, {"declares 1000000 points in"});
  EXPECT_LT(heap.peak(), 1 << 20);
  // Files at the proportion of real ones still read.
  const auto cube = fixtures::cube_six_colors(20, 2);
  auto real = write_mesh_to_memory(cube, MeshFormat::kDraco);
  ASSERT_TRUE(real.ok());
  EXPECT_LT(cube.mesh.num_faces(), 128 * real->size());
  EXPECT_TRUE(read_mesh_from_memory(*real, MeshFormat::kDraco).ok());
}

TEST(Issue23Draco, HeaderCountsAboveTheLimitsAreRefusedWithCountAndPlace) {
  const auto cube = fixtures::cube_six_colors(20, 2);
  auto bytes = write_mesh_to_memory(cube, MeshFormat::kDraco);
  ASSERT_TRUE(bytes.ok());
  const size_t faces = cube.mesh.num_faces();
  ReadOptions o;
  o.max_faces = faces - 1;
  expect_refused(*bytes, MeshFormat::kDraco, ErrorCode::kTooLarge,
                 {"byte ", "declares " + std::to_string(faces) + " faces", "limit " + std::to_string(faces - 1)}, o);
  o.max_faces = faces;
  EXPECT_TRUE(read_mesh_from_memory(*bytes, MeshFormat::kDraco, o).ok());
  o = {};
  o.max_vertices = 3;
  expect_refused(*bytes, MeshFormat::kDraco, ErrorCode::kTooLarge, {"byte ", "points, more than the limit 3"}, o);
  expect_refused(draco_claiming(0, {30000000, 3}, 0), MeshFormat::kDraco, ErrorCode::kTooLarge,
                 {"byte 11", "declares 30000000 faces", "limit 20000000"});
}

// A fuzzer's find (fuzz/crashes/read_draco/): 1,069 bytes whose header declares
// 768 faces and 386 points, but whose texture-coordinate predictor declares
// 2^31 orientations: libdraco 1.5.5 allocated 214 MB and decoded for 4 s before
// failing. Now its first allocation beyond the budget is refused.
// Reads the reproducer fuzz/crashes/read_draco/<name>, which must be `size`
// bytes and be refused as TOO_LARGE with `words` in the message; returns the
// peak heap of the read.
int64_t refused_draco_reproducer_peak(const std::string& name, size_t size, const std::vector<std::string>& words) {
  const std::string bytes =
      read_bytes(std::filesystem::path(VOLSEG_SOURCE_DIR) / "fuzz/crashes/read_draco" / name);
  EXPECT_EQ(bytes.size(), size);
  HeapPeak heap;
  expect_refused(bytes, MeshFormat::kDraco, ErrorCode::kTooLarge, words);
  return heap.peak();
}

TEST(Issue23Draco, AnInnerCountOutOfProportionIsRefusedWithinTheBudget) {
  const int64_t peak = refused_draco_reproducer_peak(
      "slow_1069_bytes_4s_214MB.drc", 1069,
      {"draco: decoding wanted more than", "768 faces and 386 points", "1069 bytes of input",
       "an allocation of 213909504 bytes was refused"});
  EXPECT_LT(peak, 16 << 20) << "peak heap " << peak << " B";
  std::printf("[ memory ] draco: slow unit: input 1069 B, peak heap %lld B\n", static_cast<long long>(peak));
}

// From the read_draco fuzzer's corpus (2026-12-24): 10,058 bytes whose header
// counts (1,287,424 faces and points) stay within 128 a byte, yet libdraco took
// 678 MB (67 KB an input byte) before failing. Real files take at most about
// 4 KB a byte, so the budget is now capped at 16 KiB an input byte.
TEST(Issue23Draco, MemoryPerInputByteIsCappedWhateverTheCounts) {
  const int64_t peak = refused_draco_reproducer_peak(
      "slow_10058_bytes_678MB.drc", 10058,
      {"draco: decoding wanted more than", "1287424 faces", "10058 bytes of input"});
  EXPECT_LE(peak, (8 << 20) + (16 << 10) * int64_t{10058} + (1 << 20))
      << "peak heap " << peak << " B";
  std::printf("[ memory ] draco: 10058-byte unit: peak heap %lld B\n", static_cast<long long>(peak));
}

// The densest Draco encoding known, a regular grid at -cl 10 -qp 11 (28 faces
// a byte at 700 x 700, 14 at this 300 x 300), with constant normals and texture
// coordinates (memory at almost no bytes): it must decode under the per-byte
// cap, which is 4x what it takes at 700 x 700.
TEST(Issue23Draco, TheDensestEncodingDecodesUnderTheCap) {
  const auto dir = test::temp_dir();
  const int n = 300;
  std::string obj;
  for (int i = 0; i < n; ++i)
    for (int j = 0; j < n; ++j) obj += "v " + std::to_string(i) + " " + std::to_string(j) + " 0\n";
  obj += "vt 0 0\nvn 0 0 1\n";
  for (int i = 0; i + 1 < n; ++i)
    for (int j = 0; j + 1 < n; ++j) {
      const int a = i * n + j + 1, b = a + n, c = b + 1, d = a + 1;
      for (const auto& t : {std::array<int, 3>{a, b, c}, std::array<int, 3>{a, c, d}}) {
        obj += "f";
        for (int k : t) obj += " " + std::to_string(k) + "/1/1";
        obj += "\n";
      }
    }
  write_bytes(dir / "grid.obj", obj);
  const auto out = dir / "grid.drc";
  const std::string cmd = "draco_encoder -i " + (dir / "grid.obj").string() + " -o " + out.string() +
                          " -cl 10 -qp 11 >/dev/null 2>&1";
  ASSERT_EQ(std::system(cmd.c_str()), 0) << cmd;
  const std::string bytes = read_bytes(out);
  int64_t peak = 0;
  {
    HeapPeak heap;
    auto r = read_mesh_from_memory(bytes, MeshFormat::kDraco);
    ASSERT_TRUE(r.ok()) << r.error().to_string();
    EXPECT_EQ(r->mesh.num_faces(), 2u * (n - 1) * (n - 1));
    peak = heap.peak();
  }
  EXPECT_GT(static_cast<double>(2 * (n - 1) * (n - 1)) / static_cast<double>(bytes.size()), 10.0)
      << "not the dense case: " << bytes.size() << " bytes";
  std::printf("[ memory ] draco: dense grid: input %zu B, peak heap %lld B (%.0f B a byte)\n", bytes.size(),
              static_cast<long long>(peak), static_cast<double>(peak) / static_cast<double>(bytes.size()));
}

// Files from draco_encoder (sequential and edgebreaker, quantized or not, with
// texture coordinates and normals) decode within the budget.
TEST(Issue23Draco, DracoEncoderFilesDecodeWithinTheBudget) {
  const auto dir = test::temp_dir();
  std::string obj;
  const int n = 60;
  for (int i = 0; i < n; ++i)
    for (int j = 0; j < n; ++j) {
      const double u = 2 * M_PI * i / n, v = 2 * M_PI * j / n;
      obj += "v " + std::to_string((30 + 10 * std::cos(v)) * std::cos(u)) + " " +
             std::to_string((30 + 10 * std::cos(v)) * std::sin(u)) + " " + std::to_string(10 * std::sin(v)) +
             "\nvt " + std::to_string(1.0 * i / n) + " " + std::to_string(1.0 * j / n) + "\nvn " +
             std::to_string(std::cos(v) * std::cos(u)) + " " + std::to_string(std::cos(v) * std::sin(u)) +
             " " + std::to_string(std::sin(v)) + "\n";
    }
  for (int i = 0; i < n; ++i)
    for (int j = 0; j < n; ++j) {
      const int a = i * n + j + 1, b = (i + 1) % n * n + j + 1, c = (i + 1) % n * n + (j + 1) % n + 1,
                d = i * n + (j + 1) % n + 1;
      for (const auto& t : {std::array<int, 3>{a, b, c}, std::array<int, 3>{a, c, d}}) {
        obj += "f";
        for (int k : t) obj += " " + std::to_string(k) + "/" + std::to_string(k) + "/" + std::to_string(k);
        obj += "\n";
      }
    }
  write_bytes(dir / "torus.obj", obj);
  for (const char* args : {"-cl 0", "-cl 0 -qp 0", "-cl 7", "-cl 7 -qp 0 -qt 0 -qn 0", "-cl 10"}) {
    const auto out = dir / "torus.drc";
    const std::string cmd = "draco_encoder -i " + (dir / "torus.obj").string() + " -o " + out.string() +
                            " " + args + " >/dev/null 2>&1";
    ASSERT_EQ(std::system(cmd.c_str()), 0) << cmd;
    auto r = read_mesh(out);
    ASSERT_TRUE(r.ok()) << args << ": " << r.error().to_string();
    EXPECT_EQ(r->mesh.num_faces(), 2u * n * n) << args;
    EXPECT_EQ(r->mesh.num_vertices(), static_cast<size_t>(n * n)) << args;
  }
}

// One triangle whose GENERIC attribute (the label) is the float `label`.
std::string draco_float_label(float label) {
  draco::TriangleSoupMeshBuilder b;
  b.Start(1);
  const int pos = b.AddAttribute(draco::GeometryAttribute::POSITION, 3, draco::DT_FLOAT32);
  const int lab = b.AddAttribute(draco::GeometryAttribute::GENERIC, 1, draco::DT_FLOAT32);
  const float p[3][3] = {{0, 0, 0}, {1, 0, 0}, {0, 1, 0}};
  b.SetAttributeValuesForFace(pos, draco::FaceIndex(0), p[0], p[1], p[2]);
  b.SetPerFaceAttributeValueForFace(lab, draco::FaceIndex(0), &label);
  std::unique_ptr<draco::Mesh> dm = b.Finalize();
  draco::Encoder encoder;
  draco::EncoderBuffer buffer;
  EXPECT_TRUE(encoder.EncodeMeshToBuffer(*dm, &buffer).ok());
  return std::string(buffer.data(), buffer.size());
}

TEST(Issue23Draco, LabelsOutsideInt32AreRefusedWithTheValue) {
  auto three = read_mesh_from_memory(draco_float_label(3), MeshFormat::kDraco);
  ASSERT_TRUE(three.ok()) << three.error().to_string();
  EXPECT_EQ(three->mesh.face_labels, std::vector<uint32_t>{3});
  expect_refused(draco_float_label(3.5f), MeshFormat::kDraco, ErrorCode::kParseError, {"face 0", "label 3.5"});
  expect_refused(draco_float_label(5e9f), MeshFormat::kDraco, ErrorCode::kParseError,
                 {"face 0", "label 5e+09"});
}

TEST(Issue23Draco, MemoryIsBoundedByTheInputAndTheMesh) {
  auto bytes = write_mesh_to_memory(fixtures::sphere_with_cap(), MeshFormat::kDraco);
  ASSERT_TRUE(bytes.ok());
  // Draco compresses about 10x, so its decoder's own copy of the mesh is most of the peak.
  ReadOptions o;
  int64_t peak = 0, mesh = 0;
  {
    HeapPeak heap;
    auto r = read_mesh_from_memory(*bytes, MeshFormat::kDraco, o);
    ASSERT_TRUE(r.ok()) << r.error().to_string();
    mesh = mesh_bytes(*r);
    peak = heap.peak();
  }
  EXPECT_LE(peak, 4 * static_cast<int64_t>(bytes->size()) + 3 * mesh + (1 << 20))
      << "input " << bytes->size() << " B, mesh " << mesh << " B, peak " << peak << " B";
  std::printf("[ memory ] draco: sphere: input %zu B, mesh %lld B, peak heap %lld B\n", bytes->size(),
              static_cast<long long>(mesh), static_cast<long long>(peak));
}

}  // namespace
}  // namespace volseg::issue23
