// Stage 4's bi-split planes (§3.4, Fig. 15): the paper's plane through the
// part's interface vertices, normal o_i × r_i, and the trials that split.cpp
// ranks without cutting (rotations about o_i, offsets, and local planes
// through a tet-scale lock's blocking faces).
#pragma once

#include <vector>

#include "extract/internal.h"

namespace volseg::extract {

// The paper's plane: anchor at the centroid of the interface vertices,
// normal n0 = o_i × r_i; m0 completes o_i and n0 to a frame.
struct PaperPlane {
  Vec3 anchor{0, 0, 0}, n0{0, 0, 1}, m0{1, 0, 0}, r{0, 0, 0};
};

// The part's interface vertices: with the parts in place, else all, else every vertex.
std::vector<Vec3> interface_points(const PartSet& set, const Part& p, const std::vector<char>& in_r);
PaperPlane paper_plane(const std::vector<Vec3>& pts, const Vec3& o);
double mean_edge_length(const TriMesh& m);
// Trials: the paper's plane, the normal rotated about o_i, then offsets.
std::vector<Plane> trial_planes(const PartSet& set, const Part& p, const PaperPlane& pp,
                                const ExtractOptions& opt);
// Planes through a tet-scale lock's blocking faces (split_planes.cpp).
void add_local_planes(const PartSet& set, const Part& p, const std::vector<char>& in_r, const Vec3& o,
                      const PaperPlane& pp, double mean_edge, const ExtractOptions& opt,
                      std::vector<Plane>& planes);

}  // namespace volseg::extract
