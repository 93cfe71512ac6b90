// A tet's contacts with the inside of the painted patches: the surface's
// regions per vertex and edge, and the classification of one tet into free,
// fixed to one region, or in conflict between two (topology.h's Conflict).
// Shared by the full topology build and the conflict rounds, which classify
// only the tets a round of bisections changed.
#pragma once

#include <array>
#include <cstdint>
#include <vector>

#include "partition/topology.h"

namespace volseg::detail {

// The regions of the surface's vertices and edges (kLoop where patches meet).
struct SurfaceContacts {
  std::vector<uint32_t> face_region;    // per mesh.boundary entry
  std::vector<uint32_t> vertex_region;  // #V kNoRegion off the surface, a region, or kLoop
  std::vector<uint64_t> edge_keys;      // sorted keys (min << 32 | max) of the boundary faces' edges
  std::vector<uint32_t> edge_regions;   // per key: the region of its faces, or kLoop

  // The region of surface edge (a, c): kNoRegion if it is no surface edge.
  uint32_t edge_region(uint32_t a, uint32_t c) const;
};

// The vertex and edge regions of mesh.boundary, whose faces' regions are
// face_region (one per boundary face, each < the number of regions; the
// caller has checked the faces' indices).
SurfaceContacts surface_contacts(const TetMesh& mesh, std::vector<uint32_t> face_region);

// What a tet's contacts ask of it.
enum class Contact { kFree, kFixed, kConflict, kTwoAtOnePoint };

// Classifies tet t whose local faces lie on the boundary faces bface[0..3]
// (-1: not a boundary face). kFixed sets region; kConflict sets conflict
// (with the edge to bisect); kTwoAtOnePoint: two regions' contacts share
// every corner, so no bisection separates them (stage 1 broke an invariant).
Contact classify_contacts(const TetMesh& mesh, const SurfaceContacts& surface, uint32_t t,
                          const std::array<int32_t, 4>& bface, uint32_t& region, Conflict& conflict);

}  // namespace volseg::detail
