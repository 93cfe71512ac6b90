// From a partitioned tet mesh to closed single-label part meshes: each part is
// the boundary of the union of its region's tets, and the interfaces between
// neighbouring parts are the surfaces §3.3 of the paper smooths.
//
// A part's faces are the tet faces between its tets and another region or the
// outside. Neighbouring parts reference the same global vertices on their
// interface, so a later stage that moves interface vertices moves both sides.
#pragma once

#include <cstdint>
#include <vector>

#include "volseg/context.h"
#include "volseg/mesh.h"
#include "volseg/result.h"
#include "volseg/tet_mesh.h"

namespace volseg {

inline constexpr uint32_t kNoInputFace = 0xFFFFFFFFu;

// One solid part: the boundary of one region of the partition.
//   mesh            #V local vertices, #F faces counter-clockwise seen from outside the part;
//                   face_labels: outer faces carry their input face's label, interface
//                   faces the part's label (a conforming part is single-label)
//   global_vertex   #V index into PartSet::positions of each local vertex
//   face_neighbor   #F -1 for an outer face, else the index of the part on the other side
//   face_input      #F input triangle an outer face lies on; kNoInputFace on interfaces
//   face_tet        #F the tet of this part that owns the face (local face via kTetFace)
struct Part {
  uint32_t index = 0;   // position in PartSet::parts
  uint32_t region = 0;  // the partition's region id
  uint32_t label = 0;   // region_label[region]
  TriMesh mesh;
  std::vector<uint32_t> global_vertex;
  std::vector<int32_t> face_neighbor;
  std::vector<uint32_t> face_input;
  std::vector<uint32_t> face_tet;
  double volume_mm3 = 0;          // signed volume of mesh (divergence theorem)
  double outer_area_mm2 = 0;      // area of the faces with face_neighbor == -1
  double interface_area_mm2 = 0;  // area of the faces shared with other parts
};

// The common surface of parts a and b (part indices, a < b).
//   triangles  global vertex indices, counter-clockwise seen from outside part a
//              (each appears reversed among part b's faces)
struct Interface {
  uint32_t a = 0, b = 0;
  std::vector<Tri> triangles;
  double area_mm2 = 0;
};

struct PartSet {
  std::vector<Vec3> positions;        // global positions: the tet mesh's vertices
  std::vector<Part> parts;            // ordered by region id
  std::vector<Interface> interfaces;  // ordered by (a, b)
};

// One part per region that has tets, ordered by region id. Linear in the
// number of tets. Fails with kInvalidOption when tet_region does not match the
// mesh or names a region without a label, and with kInternal when the tet mesh
// is inconsistent (neighbours not mutual, an open face without a boundary
// record, indices out of range). Checks ctx for cancellation.
//   tet_region    #T region id of each tet
//   region_label  label of each region id (region ids index this vector)
Result<PartSet> extract_parts(const TetMesh& tets, const std::vector<uint32_t>& tet_region,
                              const std::vector<uint32_t>& region_label, Context& ctx);

// After a stage moved vertices: copies new_global_positions into the set and
// every part's local positions, and recomputes volumes and areas. Fails with
// kInvalidOption (changing nothing) when the size differs from positions.
Status update_positions(PartSet& parts, const std::vector<Vec3>& new_global_positions);

}  // namespace volseg
