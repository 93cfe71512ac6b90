// The PLY reader's refusals: each header refusal names its line and what is
// wrong with it, each body refusal the item; a well-formed file reads.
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

const std::string kVertices = "0 0 0\n1 0 0\n0 1 0\n0 0 1\n";

TEST(IoPlyBody, EachBadItemIsNamed) {
  const std::string labelled =
      header(kElements.substr(0, kElements.size() - 1) + "\nproperty int label\n");
  expect_error(header(kElements) + kVertices + "3 0 2 1\n3 0 1 7\n3 0 3 2\n3 1 2 3\n", ErrorCode::kIndexOutOfRange,
               "face 1 refers to vertex 7 but there are 4 vertices", "face 1");
  // (trailing blanks: the size check before the body counts at least 8 bytes per face)
  expect_error(header(kElements) + kVertices + "3 0 2 1\n2 0 1\n3 0 3 2\n3 1 2 3\n    \n", ErrorCode::kParseError,
               "face 1 has 2 vertices (needs at least 3)", "face 1");
  expect_error(header(kElements) + kVertices + "3 0 2 1\n200 0 1 3\n3 0 3 2\n3 1 2 3\n", ErrorCode::kParseError,
               "list of 200 entries does not fit in the data left", "face 1");
  expect_error(labelled + kVertices + "3 0 2 1 0\n3 0 1 3 -4\n3 0 3 2 0\n3 1 2 3 0\n", ErrorCode::kParseError,
               "face 1: label -4 is not in 0..4294967295", "face 1");
  expect_error(header(kElements) + "0 0 0\n1 zero 0\n0 1 0\n0 0 1\n" + kBody.substr(kVertices.size()),
               ErrorCode::kParseError, "vertex 1: ", "zero");
  ReadOptions few;
  few.max_faces = 10;
  auto r = read_mesh_from_memory(header(kElements) + kVertices + "3 0 2 1\n12 0 1 2 3 0 1 2 3 0 1 2 3\n3 0 3 2\n3 1 2 3\n",
                                 MeshFormat::kPly, few);
  ASSERT_FALSE(r.ok());
  EXPECT_EQ(r.error().code, ErrorCode::kTooLarge);
  EXPECT_NE(r.error().message.find("face 1: 12 corners make more than 10 triangles"), std::string::npos)
      << r.error().message;
}

}  // namespace
}  // namespace volseg
