// Stage 4's internal declarations (paper §3.4, docs/method-extraction.md):
// what the files of core/src/extract/ share. One algorithm per file:
// plan_search.cpp (refine_extraction: the greedy run, then a bounded search
// over the split planes when it fails), extract_loop.cpp (one run), options.cpp, direction_search.cpp,
// shared_faces.cpp (a part's faces against the parts in place),
// collision.cpp (the sweep test) and check_extractable.cpp, split.cpp (the
// bi-split's plane), peel.cpp, straighten.cpp, carve.cpp (directions and
// decisions) with carve_cone.cpp (the cone under a lock), trim.cpp (a part cut
// to the hull of its painting) with trim_hull.cpp (that hull), surround_graph.cpp,
// exploded_view.cpp. The tet cutting itself is tet_edit's.
#pragma once

#include <array>
#include <cstdint>
#include <functional>
#include <map>
#include <memory>
#include <string>
#include <utility>
#include <vector>

#include "volseg/context.h"
#include "volseg/extract.h"
#include "volseg/parts.h"
#include "volseg/result.h"
#include "volseg/tet_mesh.h"
#include "volseg/verify.h"
#include "detail/vec3_ops.h"
#include "extract/carve_cone.h"
#include "extract/collision.h"
#include "tet_edit/vertex_stars.h"

namespace volseg::extract {

constexpr double kPi = 3.14159265358979323846;

// A direction for messages, e.g. "(0, 0, 1)".
std::string fmt(const Vec3& v);

// Deterministic, nearly uniform directions (Fibonacci lattice).
std::vector<Vec3> fibonacci_sphere(int n);

// ---- shared_faces.cpp: a part's faces against the parts in place

// A part's faces shared with parts still in place: unit outward normals
// (duplicates removed: only the minimum over them matters) and per
// neighbour the area-weighted normal sum.
struct SharedFaces {
  std::vector<Vec3> normals;
  // Per normal, the corners of the faces with it: a face that a direction
  // slides on exactly (extract/exact_tests.h exactly_parallel) does not
  // bound the clearance (CAD parts slide along their flat faces).
  std::vector<std::vector<std::array<Vec3, 3>>> normal_faces;
  std::vector<std::pair<uint32_t, Vec3>> per_neighbor;  // (part, Σ area·n_out)
  Vec3 total{0, 0, 0};                                   // Σ area·n_out over them
  Vec3 all_interfaces{0, 0, 0};                          // the same over every interface face
  size_t faces = 0;
  uint32_t first_face = 0;  // for messages
};
SharedFaces shared_faces(const PartSet& set, uint32_t part, const std::vector<char>& in_r);

// min over shared faces of -d·n_out: how squarely the part leaves them.
// -d·n for face f of tet t, n its unit normal out of t; `if_flat` for a
// zero-area face (the callers differ on whether such a face blocks).
double tet_face_clearance(const TetMesh& tets, uint32_t t, int f, const Vec3& d, double if_flat);

// min over the shared faces of -d·n_out, leaving out the faces d slides on
// exactly (1 when no face is left); *slides, when given, is set if one was.
double clearance(const SharedFaces& sf, const Vec3& d, bool* slides = nullptr);
// Whether moving along d slides exactly on the face abc whose -d·n_out is c:
// |c| within rounding of 0 (kSlideTol) and d exactly in the face's plane.
inline constexpr double kSlideTol = 1e-12;
bool slides_on(const Vec3& a, const Vec3& b, const Vec3& c_, const Vec3& d, double c);

// The mean of the part's vertices.
Vec3 part_centroid(const PartSet& set, const Part& p);

// The faces of `part` shared with the parts in_r_part marks, as (tet of the
// part, local face), sorted.
std::vector<std::pair<uint32_t, int>> shared_tet_faces(const TetMesh& tets, const PartSet& set,
                                                       uint32_t part,
                                                       const std::vector<char>& in_r_part);

// 2·area·n_out of a part's faces shared with the parts in_r marks, with their
// lengths, sum and total length (twice the shared area).
struct SharedNormals {
  std::vector<Vec3> n2;
  std::vector<double> len;
  Vec3 total{0, 0, 0};
  double area = 0;
  // Twice the shared area whose faces d leaves with clearance >= eps.
  double passing_area(const Vec3& d, double eps) const {
    double ok = 0;
    for (size_t k = 0; k < n2.size(); ++k)
      if (len[k] > 0 && -dot(d, n2[k]) / len[k] >= eps) ok += len[k];
    return ok;
  }
};
SharedNormals shared_normals(const PartSet& set, uint32_t part, const std::vector<char>& in_r);

// What stage 4 asks of a part it changed (check_part without the
// self-intersection test): a valid solid, closed, manifold, oriented
// outward, in one piece.
inline bool valid_solid(const PartCheck& pc) {
  return pc.closed && pc.manifold_edges && pc.manifold_vertices && pc.oriented && pc.outward &&
         pc.connected;
}
// The first of `parts` (indices into set.parts) that is not a valid solid, or
// with single_label not of one label: checked side by side (valid_parts.cpp);
// -1 when every one is. What carving and the trim ask of the parts they rebuilt.
int64_t first_invalid_part(const PartSet& set, const std::vector<uint32_t>& parts, bool single_label);

// ---- direction_search.cpp

struct Candidates {
  std::vector<Vec3> dirs;
  // A direction within 1e-12 of one listed is the same candidate, except that
  // the one with more exactly zero coordinates is kept, in the earlier one's
  // place: a pull that is an axis up to rounding (a slider between walls, its
  // mean normal 1e-16 off +z) must not hide the axis itself, which slides on
  // the walls exactly where the pull cuts into them.
  void add_dir(Vec3 v) {
    if (!normalize(v)) return;
    auto zeros = [](const Vec3& x) { return (x[0] == 0) + (x[1] == 0) + (x[2] == 0); };
    for (Vec3& d : dirs)
      if (dot(d, v) > 1 - 1e-12) {
        if (zeros(v) > zeros(d)) d = v;
        return;
      }
    dirs.push_back(v);
  }
};

// The collision scene of the parts in place, built on the first global test:
// most searches fail on their shared faces before they need one, and building
// it takes every remaining part's triangles and convex edges (from the cache
// where a part is unchanged). The part set must not change while it is in use.
class LazyScene {
 public:
  LazyScene(const PartSet& set, std::vector<uint32_t> parts, PartFacesCache* cache)
      : set_(set), parts_(std::move(parts)), cache_(cache) {}
  const std::shared_ptr<const PartScene>& get() {
    if (!scene_) scene_ = std::make_shared<const PartScene>(set_, parts_, cache_);
    return scene_;
  }
  PartFacesCache* cache() const { return cache_; }

 private:
  const PartSet& set_;
  std::vector<uint32_t> parts_;
  PartFacesCache* cache_;
  std::shared_ptr<const PartScene> scene_;
};

// §3.4 direction search for one part against the parts `remaining`.
struct Search {
  bool found = false;
  Vec3 direction{0, 0, 1};
  double clearance = 0;
  Vec3 best{0, 0, 1};  // o_i when not found: best clearance among the failures
  double best_clearance = -2;
  size_t locally_valid = 0, collision_tests = 0, directions = 0;
  std::string reason;
};
Search search_direction(const PartSet& set, uint32_t part, const std::vector<uint32_t>& remaining,
                        LazyScene& scene, const std::vector<Vec3>& sphere,
                        const ExtractOptions& opt);

// max over candidate directions of min over `normals` of -d·n: how well a
// piece with these shared faces could leave them (the local filter alone).
double best_local_clearance(std::vector<Vec3> normals, const Vec3& area_sum,
                            const std::vector<Vec3>& sphere);

// ---- check_extractable.cpp

// check_extractable, taking the parts' faces from `cache` (nullptr: its own).
ExtractabilityCheck check_extractable_with(const PartSet& set, uint32_t part, const Vec3& direction,
                                           const std::vector<uint32_t>& remaining_in,
                                           PartFacesCache* cache);

// ---- split.cpp

// The part of a surface triangle (corners, their signed distances `side` to
// a plane with unit normal `plane_normal`) that the plane leaves in a wedge
// thinner than `wall`: the crossing's length × wall / tan(angle between the
// plane and the face), the width at most 20 walls (split.cpp's plane choice).
double thin_wedge_area(const std::array<Vec3, 3>& corner, const double* side, const Vec3& plane_normal,
                       double wall);

struct SplitAttempt {
  bool done = false;
  std::string reason;
  SplitRecord record;
};

// §3.4 division plane: anchor at the centroid of the part's interface
// vertices, normal o_i × r_i. Variants rotate the normal about o_i and move
// the anchor; each is tried on a scratch copy of the part, and the one whose
// pieces can best leave their shared faces (the paper: "extractability is
// optimized") is cut for real, the paper's plane winning ties. `skip`: the
// first usable planes in that ranking passed over (a retry of the plan
// search, extract_loop.cpp; 0 for the best); none left: not done.
Result<SplitAttempt> split_part(TetMesh& tets, std::vector<uint32_t>& tet_region,
                                std::vector<uint32_t>& region_label, PartSet& set, uint32_t part,
                                const std::vector<char>& in_r, const Vec3& o,
                                const std::vector<Vec3>& sphere, const ExtractOptions& opt,
                                int skip, Context& ctx);

// ---- peel.cpp

// The direction for a peel: the candidate under which the least shared area blocks.
struct PeelTarget {
  Vec3 direction{0, 0, 1};
  double blocking_fraction = 1;  // of the shared area
  std::vector<Vec3> runners_up;  // the next best directions, at least 15° apart, best first
};
PeelTarget peel_target(const PartSet& set, uint32_t part, const std::vector<char>& in_r,
                       const std::vector<Vec3>& sphere, const ExtractOptions& opt);

struct PeelResult {
  size_t moved = 0;
  size_t blocking_left = 0;  // blocking faces after the last move
  bool rejected = false;  // the final check found a broken part (the caller restores)
  bool rebuilt = false;   // `set` was replaced by the peeled partition's parts
  PartSet previous;       // when rebuilt: the parts before (the caller's undo)
};

// Peeling (peel.cpp): interior tets move across the faces that block d.
Result<PeelResult> peel_part(TetMesh& tets, std::vector<uint32_t>& tet_region,
                             const std::vector<uint32_t>& region_label, PartSet& set,
                             uint32_t part, const std::vector<char>& in_r_part, const Vec3& d,
                             const ExtractOptions& opt, Context& ctx);

// ---- straighten.cpp

// Straightening: a smoothed interface keeps tet-scale overhangs where
// smoothing could not move its vertices (the frozen band near the outer loop,
// paper Fig. 20's thickness limit), and a single face tilted against every
// direction locks a part. Here interior interface vertices of the faces that
// block `d` slide along ±d, a fraction of their shortest edge, until those
// faces clear d. Outer-surface vertices never move (attribute conformance),
// every incident tet stays positive (no fold, no overlap), and only vertices
// of parts still in place move. The caller rebuilds the parts' geometry.
struct StraightenResult {
  size_t moved_vertices = 0;
  size_t blocking_before = 0, blocking_after = 0;  // blocking faces of the part
};

StraightenResult straighten_part(TetMesh& tets, const std::vector<uint32_t>& tet_region,
                                 tet_edit::VertexStars& stars, const PartSet& set, uint32_t part,
                                 const std::vector<char>& in_r_part, const Vec3& d,
                                 const ExtractOptions& opt);

// ---- carve.cpp

// Directions to carve along: the least blocked ones (as for a peel), but only
// those for which every loop edge can carry an interface face that clears d.
// At a loop edge e between the part's outer face A and a remaining part's
// outer face B, the solid is a wedge of angle W between A and B. An interface
// half-plane at angle θ from A (the part on A's side) has the outward normal
// n(θ) = -sin θ u0 - cos θ n_A (u0: into A, perpendicular to e; n_A: A's
// outer normal), so its clearance is g(θ) = sin θ (d·u0) + cos θ (d·n_A).
// If g stays below 2ε over the wedge (kept a tenth of W away from A and B,
// so tets there are not flat), no interface through e clears d, and no
// carving (or anything that keeps the outer surface) can free the part.
std::vector<Vec3> carve_directions(const TetMesh& tets, const std::vector<uint32_t>& tet_region,
                                   const std::vector<uint32_t>& region_label, const PartSet& set,
                                   uint32_t part, const std::vector<char>& in_r_part,
                                   const std::vector<uint32_t>& remaining, LazyScene& scene,
                                   const std::vector<Vec3>& sphere, const ExtractOptions& opt);

// Carving (extract/carve.cpp): the material of part `part` under each tet of a
// part in place across a face that blocks d goes to that tet's part, cut
// exactly. The parts are rebuilt into `fresh` when something moved and every
// touched part is still a valid solid; the mesh is changed either way, and
// the caller restores it when the carving is not kept.
struct CarveOutcome {
  size_t moved_tets = 0;
  bool rebuilt = false;
  PartSet fresh;  // when rebuilt
};

// The carving's inputs along d: its options, and the locks as pairs of a
// part tet and the tet in place across a face of it that blocks d.
struct CarvePlan {
  CarveOptions options;
  std::vector<char> touched;  // by region: the part's and the locks'
  std::vector<uint32_t> locking;
  std::vector<CarveSource> sources;  // one per locking tet
  std::map<uint32_t, std::vector<CarveSource>> mine_by_lock;  // part tets at each lock
};

CarvePlan plan_carving(const TetMesh& tets, const std::vector<uint32_t>& tet_region,
                       const std::vector<uint32_t>& region_label, const PartSet& set, uint32_t part,
                       const std::vector<char>& in_r_part, const Vec3& d, const ExtractOptions& opt);

Result<CarveOutcome> carve_part(TetMesh& tets, std::vector<uint32_t>& tet_region,
                                const std::vector<uint32_t>& region_label, const PartSet& set,
                                uint32_t part, const CarvePlan& cp, const Vec3& d, Context& ctx,
                                CarveScratch& marks);

// ---- trim_hull.cpp, trim.cpp

// The convex polyhedron a trim cuts a part to: the hull of its painted
// vertices, with a plate of `plate_mm` behind each painted facet whose
// material lies beyond it (a flat patch: behind the whole patch). Facets as
// planes with outward unit normals; empty (with a reason) when there is none.
// tol: how far a point may lie off a plane and be on it (mm). A hull of
// more than max_facets facets gives way to its 26-DOP (`dop`).
struct TrimHull {
  std::vector<Plane> facets;
  BoundingBox box;         // of the hull's points
  bool flat = false;       // the painting is flat: the hull is its prism
  bool dop = false;        // the hull had too many facets: these are its 26-DOP's
  bool plane = false;      // the plane of the part's loop, then its outline's sides (trim_loop_plane)
  size_t plates = 0;       // painted faces that got a plate behind them
  std::string reason;      // why there is no hull
};
TrimHull trim_hull(const Part& part, double plate_mm, double tol, size_t max_facets);

// A round part's hull (trim_plane.cpp), when the painting's boundary loop lies
// in the painting's supporting plane away from its mean outer normal (at
// least half the loop's length within tol): that plane raised by half the gap
// to the next painting of any part above it (at most plate_mm), first, then
// the sides of the painting's outline prism, leaning in beyond the plane.
// Empty, with a reason, otherwise.
TrimHull trim_loop_plane(const PartSet& set, uint32_t part, double plate_mm, double tol);

// The trim of part `part` to `hull` (extract/trim.cpp): its material beyond
// the hull goes to the parts in place it touches, theirs inside the hull and
// off the outer surface to it, cut exactly. `reason` says why it was refused
// (the mesh is changed either way: the caller undoes it unless it keeps
// `fresh`, set when every part that changed hands is still a valid solid).
struct TrimOutcome {
  bool rebuilt = false;
  size_t moved_tets = 0, new_tets = 0;
  double moved_out_mm3 = 0, moved_in_mm3 = 0;
  std::string reason;
  PartSet fresh;
};
Result<TrimOutcome> trim_part(TetMesh& tets, std::vector<uint32_t>& tet_region,
                              const std::vector<uint32_t>& region_label, const PartSet& set,
                              uint32_t part, const std::vector<char>& in_r_part, const TrimHull& hull,
                              const ExtractOptions& opt, Context& ctx, CarveScratch& marks);

// ---- extract_loop.cpp, plan_search.cpp

// What a run of the loop is told beyond the options: per split (in the order
// they are made), how many usable planes split_part passes over (missing: 0,
// the greedy choice); and whether to stop at the first part given up on (a
// retry that cannot verify any more: no collapse, no final check).
// before_change, when set, is called before the run first changes the
// meshes (plan_search.cpp copies them for the retries meanwhile).
struct LoopChoices {
  std::vector<int> skip;
  bool stop_at_give_up = false;
  std::function<void()> before_change;
};
struct LoopOutcome {
  ExtractionPlan plan;
  bool abandoned = false;  // stopped at a part given up on: plan is partial
};
// One run of stage 4's loop on these meshes (changed in place), then the
// collapse and the final check unless abandoned.
Result<LoopOutcome> run_loop(TetMesh& tets, std::vector<uint32_t>& tet_region,
                             std::vector<uint32_t>& region_label, PartSet& set,
                             const ExtractOptions& opt, const LoopChoices& choices, Context& ctx);

// A copy of the mesh and its regions, the arrays side by side (extract_loop.cpp).
void copy_meshes(const TetMesh& from, const std::vector<uint32_t>& from_region, TetMesh& to,
                 std::vector<uint32_t>& to_region);

// ---- options.cpp

// The options' ranges (kInvalidOption naming the field).
Status check_options(const ExtractOptions& o);

}  // namespace volseg::extract
