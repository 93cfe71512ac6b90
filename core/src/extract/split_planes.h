// Stage 4's bi-split planes (§3.4, Fig. 15): the paper's plane through the
// part's interface vertices, normal o_i × r_i, and the trials that split.cpp
// estimates without cutting (rotations about o_i, offsets, the plane across
// the part tilted toward o_i, and local planes through a tet-scale lock's
// blocking faces), and their ranking.
#pragma once

#include <vector>

#include "extract/internal.h"

namespace volseg::extract {

// The paper's plane: anchor at the centroid of the interface vertices,
// normal n0 = o_i × r_i; m0 completes o_i (unit, o) and n0 to a frame.
struct PaperPlane {
  Vec3 anchor{0, 0, 0}, n0{0, 0, 1}, m0{1, 0, 0}, r{0, 0, 0}, o{0, 1, 0};
};

// The part's interface vertices: with the parts in place, else all, else every vertex.
std::vector<Vec3> interface_points(const PartSet& set, const Part& p, const std::vector<char>& in_r);
PaperPlane paper_plane(const std::vector<Vec3>& pts, const Vec3& o);
double mean_edge_length(const TriMesh& m);
// Trials: the paper's plane, the normal rotated about o_i, offsets, then
// the plane across the part (normal m0) tilted by ±22.5° toward o_i.
std::vector<Plane> trial_planes(const PartSet& set, const Part& p, const PaperPlane& pp,
                                const ExtractOptions& opt);
// Planes through a small lock's blocking faces (split_planes.cpp), when at
// most straighten_max_blocking of the shared area blocks o; whether it does.
bool add_local_planes(const PartSet& set, const Part& p, const std::vector<char>& in_r, const Vec3& o,
                      const PaperPlane& pp, double mean_edge, const ExtractOptions& opt,
                      std::vector<Plane>& planes);

// A trial plane's estimate as the ranking reads it (split.cpp).
struct PlaneScore {
  bool exact = false;   // worked out without a cut (no tet of the part lies in the plane)
  bool usable = false;  // at least two pieces after merging the small ones
  size_t passing = 0;   // pieces whose best local clearance reaches min_clearance
  double largest = 1;   // the largest piece's share of the part's volume
  double worst = -3;    // the worst of the pieces' best local clearances
};
// The order in which split.cpp cuts the trials on its scratch copy; with
// `chips_last` (a small lock: little of the shared area blocks o_i), among
// planes with as many passing pieces those that leave more than 80 % of
// the part in one piece last (method-extraction.md, "Chips last").
std::vector<size_t> rank_planes(const std::vector<PlaneScore>& scores, bool chips_last);

}  // namespace volseg::extract
