// The OBJ reader against hostile input: face indices refused exactly as
// written (no 32-bit wrap-around, no saturation), long lines and huge polygons
// refused before anything is parsed, and the memory of a refusal bounded by
// the input, measured in a child `volseg inspect`; vertex coordinates that are
// no numbers refused, the others read bit for bit as tinyobjloader reads them.
#include <gtest/gtest.h>
#include <sys/resource.h>
#include <sys/wait.h>
#include <fcntl.h>
#include <unistd.h>

#include <cstdio>
#include <cstring>
#include <fstream>
#include <iterator>
#include <sstream>
#include <string>
#include <vector>

#include <tiny_obj_loader.h>

#include "test_support.h"
#include "volseg/io.h"

namespace volseg {
namespace {

const std::string kTetra = "v 0 0 0\nv 1 0 0\nv 0 1 0\nv 0 0 1\n";

Result<AttributedMesh> read(const std::string& text, ReadOptions o = {}) {
  return read_mesh_from_memory(text, MeshFormat::kObj, o);
}

void expect_error(const Result<AttributedMesh>& r, ErrorCode code, const std::string& part1,
                  const std::string& part2 = "") {
  ASSERT_FALSE(r.ok());
  EXPECT_EQ(r.error().code, code) << r.error().message;
  EXPECT_NE(r.error().message.find(part1), std::string::npos) << r.error().message;
  if (!part2.empty()) {
    EXPECT_NE(r.error().message.find(part2), std::string::npos) << r.error().message;
  }
}

TEST(IoObj, IndexPastTwoToTheThirtyTwoIsRefusedAsWritten) {
  // atoi wrapped 4294967300 to 4: the face silently became f 2 3 4.
  expect_error(read(kTetra + "f 1 2 3\nf 2 3 4294967300\n"), ErrorCode::kIndexOutOfRange,
               "vertex 4294967300 (1-based)", "line 6");
}

TEST(IoObj, IndexPastSixtyFourBitsIsNotSaturated) {
  // strtol saturated this to the last vertex before.
  expect_error(read(kTetra + "f 2 3 99999999999999999999\n"), ErrorCode::kIndexOutOfRange,
               "vertex 99999999999999999999", "line 5");
  expect_error(read(kTetra + "f 1 2 1000000000000/7/9\n"), ErrorCode::kIndexOutOfRange,
               "vertex 1000000000000 (1-based) but there are 4 vertices");
}

TEST(IoObj, RelativeIndexBeforeTheFirstVertexIsRefused) {
  // Relative indices count the vertices above the face, not the whole file.
  expect_error(read("v 0 0 0\nv 1 0 0\nf -1 -2 -3\nv 0 1 0\n"), ErrorCode::kIndexOutOfRange,
               "vertex -3 (relative) but 2 vertices precede it", "line 3");
  expect_error(read(kTetra + "f -1 -2 -18446744073709551617\n"), ErrorCode::kIndexOutOfRange,
               "vertex -18446744073709551617");
}

TEST(IoObj, MalformedIndexNamesTheWord) {
  expect_error(read(kTetra + "f 1 2 3x\n"), ErrorCode::kParseError, "'3x' is not a vertex index", "line 5");
  expect_error(read(kTetra + "f 1 2 0\n"), ErrorCode::kParseError, "vertex index 0", "line 5");
}

TEST(IoObj, EveryIndexFormStillReads) {
  // Absolute, relative, v/vt, v//vn, v/vt/vn, '+': one closed tetrahedron.
  auto r = read(kTetra + "vt 0 0\nvn 0 0 1\nf 1 3 2\nf 1/1 2/1 4/1\nf -4//1 -1//1 -2//1\nf +2/1/1 3/1/1 4/1/1\n");
  ASSERT_TRUE(r.ok()) << r.error().message;
  ASSERT_EQ(r->mesh.num_faces(), 4u);
  EXPECT_EQ(r->mesh.triangles[2], (Tri{0, 3, 2}));
  EXPECT_TRUE(test::topology(r->mesh).closed_manifold_oriented());
}

TEST(IoObj, LongLineIsTooLargeBeforeParsing) {
  std::string face = "f";
  while (face.size() <= 70'000) face += " 1";
  expect_error(read(kTetra + face + "\n"), ErrorCode::kTooLarge, "line 5 has", "more than the 65536");
  // A comment is a line too.
  expect_error(read("# " + std::string(70'000, 'x') + "\n" + kTetra), ErrorCode::kTooLarge, "line 1 has");
}

TEST(IoObj, HugePolygonIsTooLarge) {
  std::string face = "f";
  for (int i = 0; i < 256; ++i) face += " " + std::to_string(i % 4 + 1);
  expect_error(read(kTetra + face + "\n"), ErrorCode::kTooLarge, "a face with 256 vertices", "line 5");
  expect_error(read(kTetra + "f 1 2\n"), ErrorCode::kParseError, "a face with 2 vertices", "line 5");
}

TEST(IoObj, CountsAreCheckedBeforeParsing) {
  ReadOptions o;
  o.max_faces = 3;
  // A quad is two triangles: 2 + 2 > 3.
  expect_error(read(kTetra + "f 1 2 3 4\nf 1 2 3 4\n", o), ErrorCode::kTooLarge, "4 triangles");
  o = {};
  o.max_vertices = 3;
  expect_error(read(kTetra + "f 1 2 3\n", o), ErrorCode::kTooLarge, "4 vertices");
}

// Peak RSS (KiB) and exit code of `volseg inspect path`, stderr into err.
struct ChildRun {
  int code = -1;
  long max_rss_kib = 0;
  std::string err;
};
ChildRun inspect(const std::filesystem::path& path) {
  const auto err_path = path.string() + ".err";
  const pid_t pid = fork();
  if (pid == 0) {
    const int fd = open(err_path.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0644);
    dup2(fd, 2);
    const int null = open("/dev/null", O_WRONLY);
    dup2(null, 1);
    execl(VOLSEG_CLI_PATH, VOLSEG_CLI_PATH, "inspect", path.c_str(), static_cast<char*>(nullptr));
    _exit(127);
  }
  ChildRun r;
  int status = 0;
  rusage ru{};
  wait4(pid, &status, 0, &ru);
  r.code = WIFEXITED(status) ? WEXITSTATUS(status) : -1;
  r.max_rss_kib = ru.ru_maxrss;
  std::ifstream f(err_path);
  r.err.assign(std::istreambuf_iterator<char>(f), {});
  return r;
}

TEST(IoObj, HundredMegabyteOneLineFaceCostsAboutTheInput) {
  // Before: 2.1 GB RSS and seconds of parsing before exit 2.
  const auto path = test::temp_dir() / "one_line.obj";
  constexpr size_t kBytes = 100u << 20;
  {
    std::ofstream f(path, std::ios::binary);
    f << kTetra << "f";
    const std::string block = std::string(" 1 2 3 4").append(" 2 3 4 1");
    std::string chunk;
    while (chunk.size() < (1u << 20)) chunk += block;
    for (size_t written = 0; written < kBytes; written += chunk.size()) f << chunk;
    f << "\n";
  }
  const ChildRun r = inspect(path);
  EXPECT_EQ(r.code, 2) << r.err;
  EXPECT_NE(r.err.find("TOO_LARGE"), std::string::npos) << r.err;
  EXPECT_NE(r.err.find("line 5 has"), std::string::npos) << r.err;
  // The file's bytes once, plus the program: well under 2x the input.
  EXPECT_LT(r.max_rss_kib, 2 * static_cast<long>(kBytes >> 10)) << r.max_rss_kib << " KiB";
  std::filesystem::remove(path);
}

// VmRSS or VmHWM of this process in KiB.
long status_kib(const char* field) {
  std::ifstream f("/proc/self/status");
  std::string line;
  while (std::getline(f, line))
    if (line.rfind(field, 0) == 0) return std::stol(line.substr(std::strlen(field) + 1));
  return -1;
}

// The growth of the peak RSS over the RSS before `fn`, in KiB; -1 when the
// peak cannot be reset (/proc/self/clear_refs).
template <class Fn>
long peak_rss_growth_kib(Fn fn) {
  {
    std::ofstream reset("/proc/self/clear_refs");
    reset << "5";  // peak RSS := RSS now
    if (!reset.flush()) return -1;
  }
  const long before = status_kib("VmRSS:");
  fn();
  return status_kib("VmHWM:") - before;
}

TEST(IoObj, ValidInputCostsTheMeshPlusLittle) {
  // 2 million triangles over four vertices (16 MB of text). The reader's peak
  // beyond the text it reads: the mesh (12 + 4 bytes a triangle) and a
  // material per triangle; the bound is 4x the text plus the mesh.
  constexpr size_t kFaces = 2'000'000;
  std::string text = kTetra;
  for (size_t i = 0; i < kFaces / 4; ++i) text += "f 1 3 2\nf 1 2 4\nf 1 4 3\nf 2 3 4\n";
  Result<AttributedMesh> r = AttributedMesh{};
  const long growth = peak_rss_growth_kib([&] { r = read(text); });
  if (growth < 0) GTEST_SKIP() << "cannot reset the peak RSS (/proc/self/clear_refs)";
  ASSERT_TRUE(r.ok()) << r.error().message;
  ASSERT_EQ(r->mesh.num_faces(), kFaces);
  const long mesh_kib = static_cast<long>(kFaces * 16 / 1024);
  const long text_kib = static_cast<long>(text.size() / 1024);
  EXPECT_LT(growth, 4 * text_kib + mesh_kib) << "peak RSS growth " << growth << " KiB";
}

TEST(IoObj, ManyMaterialNamesCostTheInputPlusLittle) {
  // Found profiling the read_obj fuzzer: each `usemtl` name no MTL defines
  // cost a tinyobj::material_t (1.8 KB), so a 29 MB file of distinct names
  // took 5.8 GB. 500,000 names (about 7 MB of text), then a tetrahedron:
  // 1.4 GB before, 62 MB with the names in maps and sets, 7.8 MB now (one
  // sorted view into the text per name). Issue 23's bound: 4x the input.
  std::string text = kTetra;
  for (int i = 0; i < 500'000; ++i) text += "usemtl m" + std::to_string(i) + "\n";
  text += "f 1 3 2\nf 1 2 4\nf 1 4 3\nf 2 3 4\n";
  Result<AttributedMesh> r = AttributedMesh{};
  const long growth = peak_rss_growth_kib([&] { r = read(text); });
  if (growth < 0) GTEST_SKIP() << "cannot reset the peak RSS (/proc/self/clear_refs)";
  ASSERT_TRUE(r.ok()) << r.error().message;
  ASSERT_EQ(r->mesh.num_faces(), 4u);
  ASSERT_EQ(r->palette.entries.size(), 1u);
  EXPECT_EQ(r->palette.entries[0].name, "m499999");  // the last usemtl before the faces
  const long text_kib = static_cast<long>(text.size() / 1024);
  EXPECT_LT(growth, 4 * text_kib) << "peak RSS growth " << growth << " KiB";
  std::printf("[ memory ] %ld KiB of text, peak RSS growth %ld KiB\n", text_kib, growth);
}

TEST(IoObj, ManyUsedMaterialNamesCostTheInputPlusTheMeshAndPalette) {
  // Each of 200,000 distinct names used by one face: every name becomes a
  // label with a palette entry (part of what the reader returns).
  std::string text = kTetra;
  for (int i = 0; i < 200'000; ++i) text += "usemtl m" + std::to_string(i) + "\nf 1 3 2\n";
  Result<AttributedMesh> r = AttributedMesh{};
  const long growth = peak_rss_growth_kib([&] { r = read(text); });
  if (growth < 0) GTEST_SKIP() << "cannot reset the peak RSS (/proc/self/clear_refs)";
  ASSERT_TRUE(r.ok()) << r.error().message;
  ASSERT_EQ(r->palette.entries.size(), 200'000u);
  const auto& m = r->mesh;
  size_t output = m.positions.capacity() * sizeof(Vec3) + m.triangles.capacity() * sizeof(Tri) +
                  m.face_labels.capacity() * sizeof(uint32_t);
  for (const auto& e : r->palette.entries) output += sizeof e + e.name.capacity() + 1;
  const long text_kib = static_cast<long>(text.size() / 1024), output_kib = static_cast<long>(output / 1024);
  // 4x the text plus what is returned, plus 2 MiB of allocator slack.
  EXPECT_LT(growth, 4 * text_kib + output_kib + 2048) << "peak RSS growth " << growth << " KiB";
  std::printf("[ memory ] %ld KiB of text, output %ld KiB, peak RSS growth %ld KiB\n", text_kib,
              output_kib, growth);
}

TEST(IoObj, ShortVertexLinesCostTheMeshPlusLittle) {
  // 2 million `v` lines of 8 bytes (16 MB of text): the positions are 24 bytes
  // a vertex. tinyobjloader's own arrays (LoadObj) cost 4.26x the text beyond
  // the mesh; read through its callback API they cost nothing beyond it.
  constexpr size_t kVertices = 2'000'000;
  std::string text;
  text.reserve(kVertices * 8 + 64);
  for (size_t i = 0; i < kVertices; ++i) text += "v 1 2 3\n";
  text += "f 1 2 3\n";
  Result<AttributedMesh> r = AttributedMesh{};
  const long growth = peak_rss_growth_kib([&] { r = read(text); });
  if (growth < 0) GTEST_SKIP() << "cannot reset the peak RSS (/proc/self/clear_refs)";
  ASSERT_TRUE(r.ok()) << r.error().message;
  ASSERT_EQ(r->mesh.num_vertices(), kVertices);
  const long mesh_kib = static_cast<long>(kVertices * sizeof(Vec3) / 1024);
  const long text_kib = static_cast<long>(text.size() / 1024);
  EXPECT_LT(growth, 4 * text_kib + mesh_kib) << "peak RSS growth " << growth << " KiB";
  std::printf("[ memory ] %ld KiB of text, mesh %ld KiB, peak RSS growth %ld KiB\n", text_kib, mesh_kib,
              growth);
}

TEST(IoObj, VertexCoordinateThatIsNoNumberIsRefusedWithTheWord) {
  // tinyobjloader reads such a word as 0 (and 1e999 as inf): a silent misread.
  expect_error(read("v 0 0 0\nv 1 zero 0\n"), ErrorCode::kParseError, "line 2", "'zero' is not a number");
  expect_error(read("v 0 0 0\nv 1 2.5x 0\n"), ErrorCode::kParseError, "line 2", "'2.5x'");
  expect_error(read("v nan 0 0\n"), ErrorCode::kParseError, "line 1", "'nan'");
  expect_error(read("v 1 2\n"), ErrorCode::kParseError, "line 1", "2 coordinates");
  expect_error(read("v 1 2 3e\n"), ErrorCode::kParseError, "'3e'");
  expect_error(read("v 0 0 0\nv 1 1e999 0\n"), ErrorCode::kParseError, "line 2", "'1e999' is past the range of double");
  expect_error(read("v -" + std::string(400, '9') + " 0 0\n"), ErrorCode::kParseError, "past the range of double");
}

TEST(IoObj, EveryNumberFormStillReads) {
  // Signs, leading and trailing dots, exponents; a fourth word (w) and vertex
  // colours are allowed and ignored.
  auto r = read("v +1 -.5 2.\nv 1e2 -2.5E-1 .25 1.0\nv 0 0 1 0.1 0.2 0.3\nf 1 2 3\n");
  ASSERT_TRUE(r.ok()) << r.error().message;
  ASSERT_EQ(r->mesh.num_vertices(), 3u);
  EXPECT_EQ(r->mesh.positions[0], (Vec3{1, -0.5, 2}));
  EXPECT_EQ(r->mesh.positions[1], (Vec3{100, -0.25, 0.25}));
  EXPECT_EQ(r->mesh.positions[2], (Vec3{0, 0, 1}));
}

TEST(IoObj, CoordinatesAreTinyobjloadersLoadObjBitForBit) {
  // The bundled sample's TetGen mesh changes with the last bit of a
  // coordinate, so the reader must keep tinyobjloader's own parse (which is
  // not correctly rounded), whatever path it takes through tinyobjloader.
  const std::string path = std::string(VOLSEG_SOURCE_DIR) + "/samples/sphere_cap.obj";
  std::ifstream f(path, std::ios::binary);
  ASSERT_TRUE(f) << path;
  const std::string text((std::istreambuf_iterator<char>(f)), std::istreambuf_iterator<char>());
  tinyobj::attrib_t attrib;
  std::vector<tinyobj::shape_t> shapes;
  std::vector<tinyobj::material_t> materials;
  std::string warn, err;
  std::istringstream obj(text);
  ASSERT_TRUE(tinyobj::LoadObj(&attrib, &shapes, &materials, &warn, &err, &obj, nullptr, false));
  auto r = read(text);
  ASSERT_TRUE(r.ok()) << r.error().message;
  ASSERT_EQ(r->mesh.num_vertices() * 3, attrib.vertices.size());
  size_t differ = 0;
  for (size_t i = 0; i < r->mesh.num_vertices(); ++i)
    for (int k = 0; k < 3; ++k)
      differ += std::memcmp(&r->mesh.positions[i][k], &attrib.vertices[3 * i + k], sizeof(double)) != 0;
  EXPECT_EQ(differ, 0u) << "of " << attrib.vertices.size() << " coordinates";
}

}  // namespace
}  // namespace volseg
