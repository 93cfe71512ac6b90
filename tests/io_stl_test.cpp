// The ASCII STL reader's refusals: each names the line and what it found
// instead of what STL needs there (at the end of the file: the line after the
// last newline), and a well-formed file (two solids, a quad facet, '+' signs)
// reads.
#include <gtest/gtest.h>

#include <string>

#include "volseg/io.h"

namespace volseg {
namespace {

Result<AttributedMesh> read(const std::string& text) {
  return read_mesh_from_memory(text, MeshFormat::kStl);
}

std::string facet(const std::string& vertices = "vertex 0 0 0\nvertex 1 0 0\nvertex 0 1 0\n") {
  return "facet normal 0 0 1\nouter loop\n" + vertices + "endloop\nendfacet\n";
}

void expect_error(const std::string& text, const std::string& what, const std::string& where) {
  auto r = read(text);
  ASSERT_FALSE(r.ok()) << text;
  EXPECT_EQ(r.error().code, ErrorCode::kParseError) << r.error().message;
  EXPECT_NE(r.error().message.find(what), std::string::npos) << r.error().message;
  EXPECT_NE(r.error().message.find(where), std::string::npos) << where << " in: " << r.error().message;
}

TEST(IoStlAscii, WellFormedSolidsPolygonsAndSigns) {
  const std::string quad = facet("vertex 0 0 0\nvertex +1 0 0\nvertex 1 1 0\nvertex 0 1 0\n");
  auto r = read("solid a\n" + facet() + "endsolid a\nsolid b\n" + quad + "endsolid b\n");
  ASSERT_TRUE(r.ok()) << r.error().to_string();
  EXPECT_EQ(r->mesh.triangles.size(), 3u);  // the quad in two
  EXPECT_EQ(r->palette.entries.at(0).name, "a");
}

TEST(IoStlAscii, AWrongWordNamesTheLineAndWhatWasFound) {
  expect_error("solid x\nfacet normal 0 0 1\nouter lop\n", "expected 'loop', found 'lop'", "line 3");
  expect_error("solid x\n" + facet() + "facets\n", "facet 1: expected 'facet' or 'endsolid', found 'facets'",
               "line 9");
  expect_error("solid x\nfacet normal 0 0 1\nouter loop\nvertex 0 0 0\nvert 1 0 0\n",
               "expected 'vertex' or 'endloop', found 'vert'", "line 5");
  expect_error("solid x\n" + facet() + "endsolid x\ngarbage\n",
               "expected 'solid' or the end of the file, found 'garbage'", "line 10");
}

TEST(IoStlAscii, NumbersThatAreNotNumbers) {
  expect_error("solid x\n" + facet("vertex 0 0 0\nvertex 1 0x1 0\nvertex 0 1 0\n") + "endsolid\n",
               "'0x1' is not a number", "line 5");
  expect_error("solid x\n" + facet("vertex 0 0 0\nvertex 1 0 0\nvertex 0 1e999 0\n") + "endsolid\n",
               "'1e999' is out of range", "line 6");
}

TEST(IoStlAscii, ShortFacetsAndTruncatedFiles) {
  expect_error("solid x\n" + facet("vertex 0 0 0\nvertex 1 0 0\n") + "endsolid\n",
               "facet 0 has 2 vertices (needs 3)", "line 6");
  expect_error("solid x\nfacet normal 0 0 1\nouter loop\nvertex 0 0 0\n", "unexpected end of file in a facet",
               "line 5");
  expect_error("solid x\n" + facet(), "unexpected end of file after facet 1 (no 'endsolid')", "line 9");
  expect_error("solid x\nfacet normal 0 0", "unexpected end of file in a number", "line 2");
}

}  // namespace
}  // namespace volseg
