// The Draco reader's refusals of attributes it cannot use: a label that is no
// 32-bit integer, a label of two components, a mesh without 3-D positions;
// each says which face or attribute. Built with libdraco's own encoder.
#include <gtest/gtest.h>

#include <draco/compression/encode.h>
#include <draco/mesh/triangle_soup_mesh_builder.h>
#include <draco/metadata/geometry_metadata.h>

#include <array>
#include <string>

#include "volseg/io.h"

namespace volseg {
namespace {

// A tetrahedron's 4 faces, as corner triples.
const std::array<std::array<float, 9>, 4> kTetra = {{{0, 0, 0, 0, 1, 0, 1, 0, 0},
                                                     {0, 0, 0, 1, 0, 0, 0, 0, 1},
                                                     {0, 0, 0, 0, 0, 1, 0, 1, 0},
                                                     {1, 0, 0, 0, 1, 0, 0, 0, 1}}};

struct Attr {
  draco::GeometryAttribute::Type type;
  int components;
  std::vector<float> per_face;  // components values per face
  bool named_label;
};

// Encodes the tetrahedron with these attributes (sequential encoding, so that
// a mesh without positions encodes too).
std::string encode(const std::vector<Attr>& attrs) {
  draco::TriangleSoupMeshBuilder builder;
  builder.Start(static_cast<int>(kTetra.size()));
  std::vector<int> ids;
  for (const Attr& a : attrs) ids.push_back(builder.AddAttribute(a.type, a.components, draco::DT_FLOAT32));
  for (size_t f = 0; f < kTetra.size(); ++f) {
    const draco::FaceIndex fi(static_cast<uint32_t>(f));
    for (size_t i = 0; i < attrs.size(); ++i) {
      if (attrs[i].type == draco::GeometryAttribute::POSITION) {
        builder.SetAttributeValuesForFace(ids[i], fi, &kTetra[f][0], &kTetra[f][3], &kTetra[f][6]);
      } else {
        const float* v = &attrs[i].per_face[f * static_cast<size_t>(attrs[i].components)];
        builder.SetPerFaceAttributeValueForFace(ids[i], fi, v);
      }
    }
  }
  for (size_t i = 0; i < attrs.size(); ++i) {
    if (!attrs[i].named_label) continue;
    auto md = std::make_unique<draco::AttributeMetadata>();
    md->AddEntryString("name", "label");
    builder.AddAttributeMetadata(ids[i], std::move(md));
  }
  std::unique_ptr<draco::Mesh> mesh = builder.Finalize();
  if (!mesh) return {};
  draco::Encoder encoder;
  encoder.SetEncodingMethod(draco::MESH_SEQUENTIAL_ENCODING);
  draco::EncoderBuffer buffer;
  if (!encoder.EncodeMeshToBuffer(*mesh, &buffer).ok()) return {};
  return std::string(buffer.data(), buffer.size());
}

const Attr kPosition{draco::GeometryAttribute::POSITION, 3, {}, false};

void expect_refused(const std::string& bytes, const std::string& what) {
  ASSERT_FALSE(bytes.empty()) << "libdraco did not encode the test mesh";
  auto r = read_mesh_from_memory(bytes, MeshFormat::kDraco);
  ASSERT_FALSE(r.ok());
  EXPECT_EQ(r.error().code, ErrorCode::kParseError) << r.error().message;
  EXPECT_NE(r.error().message.find(what), std::string::npos) << r.error().message;
}

TEST(IoDracoAttributes, IntegerLabelsRead) {
  auto r = read_mesh_from_memory(
      encode({kPosition, {draco::GeometryAttribute::GENERIC, 1, {3, 3, 9, 16777216.0f}, true}}),
      MeshFormat::kDraco);
  ASSERT_TRUE(r.ok()) << r.error().to_string();
  ASSERT_EQ(r->mesh.face_labels.size(), 4u);
  EXPECT_EQ(r->mesh.face_labels[2], 9u);
  EXPECT_EQ(r->mesh.face_labels[3], 16777216u);
  EXPECT_EQ(r->mesh.positions.size(), 4u);  // welded
}

TEST(IoDracoAttributes, ALabelThatIsNoIntegerNamesItsFace) {
  expect_refused(encode({kPosition, {draco::GeometryAttribute::GENERIC, 1, {3, 3, 1.5f, 3}, true}}),
                 "face 2: label 1.5 is not a 32-bit integer");
}

TEST(IoDracoAttributes, ALabelOfTwoComponentsIsRefused) {
  expect_refused(encode({kPosition, {draco::GeometryAttribute::GENERIC, 2, {1, 1, 2, 2, 3, 3, 4, 4}, true}}),
                 "the 'label' attribute has 2 components (expected 1)");
}

TEST(IoDracoAttributes, NoPositionsIsRefused) {
  expect_refused(encode({{draco::GeometryAttribute::GENERIC, 1, {1, 2, 3, 4}, true}}),
                 "the Draco mesh has no 3D POSITION attribute");
}

}  // namespace
}  // namespace volseg
