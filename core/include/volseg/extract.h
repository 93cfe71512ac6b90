// Stage 4 (paper §3.4): extraction refinement. Orders the parts from the
// outermost inward (the surround graph, Eq. 12-14), finds for each part a
// straight-line direction in which it leaves the parts still in place, splits
// parts that have none by a plane (Fig. 15), and verifies the whole plan with
// an independent collision test. Assembly is the reverse of extraction.
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include "volseg/context.h"
#include "volseg/mesh.h"
#include "volseg/parts.h"
#include "volseg/result.h"
#include "volseg/tet_mesh.h"

namespace volseg {

struct ExtractOptions {
  int direction_samples = 300;           // Fibonacci directions on the sphere tried per part
  double min_clearance = 1e-3;           // ε > 0: faces shared with a part in place need -d·n_out >= ε
  int max_global_tests = 16;             // locally valid directions collision-tested per part, best first
  double surround_min_convexity = 0.05;  // |s_c| / Σ|v_k - c| below this: flat, no surround edge
  int max_splits = 16;                   // bi-splits allowed over the whole job
  int split_retries = 4;                 // when the greedy plan fails: runs of stage 4 again, each one
                                         // with the trim on (the first) or taking a runner-up plane at
                                         // one split (method-extraction.md,
                                         // "Searching over the split planes"); 0: the greedy plan only
  bool retry_with_trim = false;          // the search's first retry turns `trim` on when it is off (off:
                                         // `trim` is on by default, so it is off only when asked)
  double min_piece_volume_mm3 = 1.0;     // pieces smaller than this are not created
  double min_piece_fraction = 0.02;      // nor pieces below this fraction of the split part's volume
  double min_piece_thickness_mm = 1.0;   // nor pieces reaching less than this far from the cut plane
  double split_max_thin_fraction = 1;    // a chosen split plane leaving more of the part's surface than
                                         // this in wedges thinner than min_piece_thickness_mm (it meets
                                         // the surface at grazing angles) is tilted or moved to leave
                                         // fewer, its pieces leaving as well (1: off, the default; 0.005
                                         // thickens knot-1.2M but adds splits elsewhere, method-extraction.md)
  int split_clean_tries = 1;             // when the best plane's cut is thin (more than 1 % of its pieces'
                                         // samples below min_piece_thickness_mm, the thinnest below half of
                                         // it), up to this many more usable planes are cut on the scratch
                                         // copy, and those not thin (and leaving as well) rank first (0:
                                         // off; 2-6 cost scaling-knot-400k 5 more splits; method-extraction.md,
                                         // "Split pieces below the printable minimum")
  int plane_trials = 15;                 // planes tried per split: the paper's, rotated about o_i, offset, tilted
                                         // (plus 15 through a tet-scale lock's blocking faces)
  double snap_rel_tol = 1e-9;            // vertices this close to a cut plane (× model diagonal) are on it
  // Minimum feature size of the cuts (docs/method.md "Minimum feature size"):
  // a cut point within max(rel × its edge's length, min_feature_mm) of an
  // edge end goes through that end instead (all 0: exact plane cuts).
  double min_feature_mm = 1e-3;          // mm, bi-split planes
  double min_feature_rel = 0.05;         // × edge length, bi-split planes
  // Carving's cuts: exact by default. 0.01 / 1e-3 with carve_sin_tilt 0.03
  // removes most of its slivers but loses carvings on fine meshes (method.md).
  double carve_min_feature_rel = 0;      // × edge length
  double carve_min_feature_mm = 0;       // mm
  double carve_sin_tilt = 0;             // carving cone half-angle (sine); at least 3 × min_clearance
  bool peel = true;                      // before splitting, move interior tets off tet-scale interlocks
  double peel_max_violating = 0.25;      // peel only when at most this share of the shared area blocks
  double peel_max_tets = 0.25;           // tets moved per peel, as a fraction of the part's tets
  int peel_max_rounds = 30;              // rounds of moves per peel
  bool straighten = true;                // before splitting, slide interior interface vertices
                                         // along d off tet-scale overhangs (smoothed meshes)
  double straighten_max_blocking = 0.05; // only when at most this share of the shared area blocks
  int straighten_directions = 4;         // directions tried: the least blocked one, then runners-up
  bool carve = true;                     // before splitting, cut out exactly the material under the
                                         // tets that lock a part and give it to their parts
  double carve_max_volume = 0.02;        // per locking tet, at most this fraction of the part's volume
  double carve_max_new_tets = 0.25;      // per carving, at most this fraction of the mesh's tets added by cuts
  bool trim = true;                      // after carving, cut a locked part to the hull of its painting
                                         // (docs/method-extraction.md, "Trimming a part to the hull of its patch")
  int trim_max_facets = 64;              // a hull with more facets (a curved patch) is not trimmed to ...
  bool trim_dop = false;                 // ... unless this is on: then to its 26-DOP (off: it costs, frees nothing)
  bool trim_plane = false;               // ... and without it, along the plane of its loop when that is one (a round
                                         // pin ending on a flat face of its body; off: see docs, "along the plane of its loop")
  double trim_max_volume = 0.25;         // per trim, at most this fraction of a neighbour's volume goes to the part
  double trim_max_tets = 0.05;           // per trim, tets its cuts add, × the mesh's tets
  double trim_budget = 0.5;              // the same summed over every trim tried in the job, × the mesh's tets
  // After the loop, before the verification: edges the cuts left shorter than
  // max(collapse_min_edge_mm, collapse_min_edge_rel × a tet's longest edge) are
  // collapsed (tet_edit/collapse.h; the outer surface stays the input surface,
  // no tet gets flatter than 1e-6 of its longest edge). `--min-edge` on the CLI
  // (0 turns the whole step off, the small angles below included).
  double collapse_min_edge_mm = 2e-3;    // mm (0 and rel 0: no collapse)
  double collapse_min_edge_rel = 0.025;  // × the longest edge of a tet at the edge (0: by length only; see docs)
  // In the same step, part faces with an angle below this (caps and needles
  // the cuts left) are edited away where the same rules allow (0: none).
  double collapse_min_angle_deg = 1;     // degrees (see docs/method.md, "With the small-angle pass")
  // A collapse refused because a few tets would turn over is tried again after
  // flips inside one region (tet_edit/flips.h; `--flips on|off` on the CLI).
  bool collapse_flips = true;
};

// One part's extraction, by part index.
struct PartExtraction {
  Vec3 direction{0, 0, 1};   // unit; the part leaves along it
  double clearance = 0;      // min over faces shared with parts still in place of -d·n_out (1 if none)
  int32_t order = -1;        // position in extraction_order
  bool verified = false;     // check_extractable passed against the parts extracted after it
  std::string problem;       // why not, when not verified
};

// One bi-split (§3.4, Fig. 15). The split part keeps its region id for the
// largest piece; the others get new region ids with the same label.
struct SplitRecord {
  uint32_t part = 0;             // part index (stable: new pieces are appended)
  uint32_t region = 0, label = 0;
  Vec3 blocked_direction{0, 0, 0};  // o_i: the best direction found, which failed
  Vec3 diameter{0, 0, 0};           // r_i: between the two interface vertices farthest apart
  Vec3 anchor{0, 0, 0}, normal{0, 0, 0};  // the cut plane actually used
  int plane_trial = 0;           // 0: the paper's plane (normal o_i × r_i); else a variant
                                 // (>= plane_trials: a local plane through the blocking faces)
  std::vector<uint32_t> pieces;  // part indices of the resulting pieces, `part` first
  std::vector<double> piece_volumes_mm3;
  uint32_t merged_pieces = 0;    // small components merged back into a neighbouring piece
  uint32_t thin_pieces = 0;      // pieces with a wall below min_piece_thickness_mm at the cut
  double thinnest_wall_mm = -1;  // the thinnest wall sample ending on the cut (-1: none does)
  size_t split_edges = 0, new_tets = 0;
};

struct ExtractionPlan {
  std::vector<uint32_t> extraction_order;  // part indices; the first is pulled off first
  std::vector<uint32_t> assembly_order;    // reverse of extraction_order
  std::vector<PartExtraction> parts;       // by part index
  struct Edge {
    uint32_t outer = 0, inner = 0;  // outer surrounds inner (Eq. 14)
    double convexity = 0;           // |s_c| / Σ|v_k - c| of their interface
  };
  std::vector<Edge> surround;              // the surround graph of the final parts
  std::vector<uint32_t> cycle_breaks;      // parts taken first as the largest of a cycle
  std::vector<SplitRecord> splits;
  std::vector<uint32_t> unextractable;     // parts for which no verified direction exists
  bool verified = false;                   // every part passed check_extractable in order
  std::string message;                     // summary; names the failing parts and why

  size_t peeled_parts = 0;       // parts freed by moving interior tets across their interfaces
  size_t peeled_tets = 0;        // tets those peels moved
  size_t straightened_parts = 0;     // parts freed by sliding interface vertices off overhangs
  size_t straightened_vertices = 0;  // vertices those moves changed
  size_t carved_parts = 0;       // parts freed by carving out the material under locking tets
  size_t carved_tets = 0;        // tets those carvings moved (after their cuts)
  size_t trimmed_parts = 0;      // parts freed by a trim to the hull of their painting
  size_t trimmed_tets = 0;       // tets those trims moved (after their cuts)
  size_t trims_tried = 0;        // trims cut and undone or kept
  size_t split_retries = 0;      // runs after the greedy plan failed (trim on, runner-up planes)
                                 // (ExtractOptions::split_retries; 0 when the greedy plan verified)
  std::vector<int> split_choices;  // per split of the plan kept: usable planes passed over (0: the best)
  bool retried_with_trim = false;  // the plan kept is a retry's with the trim on
  size_t collapsed_edges = 0;    // short edges collapsed after the loop
  size_t unblocked_edges = 0;    // ... of which made after flips (ExtractOptions::collapse_flips)
  size_t collapse_flips = 0;     // flips kept for those
  size_t short_edges_left = 0;   // short edges no allowed collapse could remove
  size_t small_angle_faces = 0;  // part faces below collapse_min_angle_deg (or with a short edge) after the short edges
  size_t small_angle_left = 0;   // ... of which no allowed edit removed
  size_t directions_tested = 0;  // local-filter evaluations
  size_t collision_tests = 0;    // global tests run during the search
  size_t reused_checks = 0;      // final checks answered by the part's passing test when it left
                                 // (it and the parts after it exactly unchanged since)
  double seconds = 0;
  struct StepSeconds {           // where the time went (the loop's steps, then the final check)
    double search = 0, peel = 0, straighten = 0, carve = 0, trim = 0, split = 0, collapse = 0, verify = 0;
    double retries = 0;          // the search's runs after a failed greedy plan, kept or not
  } step_seconds;
};

// Rewrites the partition so every part can be taken off in order: may cut
// tets (tets, tet_region grow; new regions are appended to region_label) and
// then replaces `parts` with extract_parts of the result. A plan that could
// not be completed is returned with verified = false and the parts listed in
// unextractable (a warning goes to ctx); errors are inconsistent inputs
// (kInvalidOption), a broken mesh (kInternal) and cancellation.
Result<ExtractionPlan> refine_extraction(TetMesh& tets, std::vector<uint32_t>& tet_region,
                                         std::vector<uint32_t>& region_label, PartSet& parts,
                                         const ExtractOptions& options, Context& ctx);

// The collision test on its own: moving `part` along `direction` to infinity
// against the parts in `remaining` (global positions). Rays from the part's
// vertices along d and from the remaining parts' vertices along -d, and the
// part's edges swept along d against their edges; shared faces must separate
// (min_clearance > 0) or slide, d lying exactly in their plane (CAD faces).
struct ExtractabilityCheck {
  size_t forward_rays = 0, backward_rays = 0, edge_pairs = 0;  // work done
  size_t forward_hits = 0;      // part vertices whose ray hits a remaining face
  size_t backward_hits = 0;     // remaining vertices whose reverse ray hits the part
  size_t edge_hits = 0;         // swept part edges crossing a remaining edge
  size_t shared_faces = 0;      // part faces shared with a remaining part
  size_t sliding_faces = 0;     // of them, faces d lies in exactly (sliding contact, allowed)
  double min_clearance = 1;     // min of -d·n_out over the others (1 when none)
  size_t degenerate_faces = 0;  // zero-area faces left out of the ray tests
  size_t contact_rays = 0;      // rays that only touched a face's border in sliding contact (no hits)
  std::string message;          // the first problem; empty when ok()
  bool ok() const {
    return message.empty() && forward_hits == 0 && backward_hits == 0 && edge_hits == 0 &&
           (shared_faces == 0 || min_clearance > 0);
  }
};
ExtractabilityCheck check_extractable(const PartSet& parts, uint32_t part, const Vec3& direction,
                                      const std::vector<uint32_t>& remaining);

// Each part's mesh moved along its direction by factor × model diagonal ×
// (1 - order / #parts): the first part off moves farthest. Parts without a
// direction in the plan stay put.
std::vector<TriMesh> exploded_view(const PartSet& parts, const ExtractionPlan& plan,
                                   double factor = 0.5);

}  // namespace volseg
