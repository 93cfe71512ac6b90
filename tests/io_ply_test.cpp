// The PLY header's refusals: each names its line and what is wrong with it,
// and a well-formed header with comments reads.
#include <gtest/gtest.h>

#include <string>

#include "volseg/io.h"

namespace volseg {
namespace {

const std::string kBody = "0 0 0\n1 0 0\n0 1 0\n0 0 1\n3 0 2 1\n3 0 1 3\n3 0 3 2\n3 1 2 3\n";

std::string header(const std::string& middle) {
  return "ply\nformat ascii 1.0\ncomment made by hand\n" + middle + "end_header\n";
}
const std::string kElements =
    "element vertex 4\nproperty float x\nproperty float y\nproperty float z\n"
    "element face 4\nproperty list uchar int vertex_indices\n";

void expect_error(const std::string& text, ErrorCode code, const std::string& what,
                  const std::string& where) {
  auto r = read_mesh_from_memory(text, MeshFormat::kPly);
  ASSERT_FALSE(r.ok()) << text;
  EXPECT_EQ(r.error().code, code) << r.error().message;
  EXPECT_NE(r.error().message.find(what), std::string::npos) << r.error().message;
  EXPECT_NE(r.error().message.find(where), std::string::npos) << where << " in: " << r.error().message;
}

TEST(IoPlyHeader, AWellFormedHeaderReads) {
  auto r = read_mesh_from_memory(header(kElements) + kBody, MeshFormat::kPly);
  ASSERT_TRUE(r.ok()) << r.error().to_string();
  EXPECT_EQ(r->mesh.triangles.size(), 4u);
}

TEST(IoPlyHeader, EachBadLineIsNamed) {
  const ErrorCode p = ErrorCode::kParseError;
  expect_error("ply\nformat ascii\n", p, "malformed 'format' line", "line 2");
  expect_error("ply\nformat ebcdic 1.0\n", p, "unknown encoding 'ebcdic'", "line 2");
  expect_error("ply\nformat ascii 2.0\n", p, "unsupported PLY version '2.0'", "line 2");
  expect_error(header("element vertex many\n"), p, "malformed 'element' line", "line 4");
  expect_error(header("property float x\n"), p, "'property' before any 'element'", "line 4");
  expect_error(header("element vertex 4\nproperty list float int vertex_indices\n"), p,
               "bad list types 'float int'", "line 5");
  expect_error(header("element vertex 4\nproperty quad x\n"), p, "unknown property type 'quad'", "line 5");
  expect_error(header("element vertex 4\nproperty float\n"), p, "malformed 'property' line", "line 5");
  expect_error(header("vertices 4\n"), p, "unexpected header keyword 'vertices'", "line 4");
}

TEST(IoPlyHeader, MissingPiecesAndTooManyDeclarations) {
  const ErrorCode p = ErrorCode::kParseError;
  expect_error("ply\nformat ascii 1.0\nelement vertex 4\n", p, "header has no 'end_header'", "line 3");
  expect_error("ply\nelement vertex 0\nend_header\n", p, "header has no 'format' line", "");
  expect_error("PLY\nformat ascii 1.0\n", p, "not a PLY file", "byte 0");
  std::string many = "element vertex 4\n";
  for (int i = 0; i < 5000; ++i) many += "property float p" + std::to_string(i) + "\n";
  expect_error(header(many), ErrorCode::kTooLarge, "more than 4096 element and property lines", "line 4100");
}

}  // namespace
}  // namespace volseg
