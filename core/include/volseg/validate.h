// Input validation: before any geometry work, every input is checked.
//
// Each failure has a typed code and a message that names what and where:
// counts and the first few offending face / edge / vertex indices, e.g.
//   OPEN_BOUNDARY: 4 edges are used by one face only, first: (3,7) in face 10, ...
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include "volseg/context.h"
#include "volseg/mesh.h"
#include "volseg/result.h"

namespace volseg {

struct ValidateOptions {
  uint32_t max_labels = 64;              // more distinct labels: kTooManyLabels (>= 1)
  bool allow_single_label = false;       // one label only: kSingleLabel ("nothing to segment")
  bool check_self_intersections = true;  // CGAL box-filtered triangle test, O(F log F)
  // Self-intersection test on all cores (TBB). Off by default: CGAL's parallel
  // path shuffles the boxes, and on 2 shared cores it measured 3x slower
  // (1.3M faces: 4.3 s vs 1.4 s); worth it on machines with many idle cores.
  bool parallel = false;
  double degenerate_area_rel = 1e-14;    // area below this × bbox diagonal² is zero (>= 0)
  size_t max_listed = 5;                 // offending indices named per problem
  // Repair with CGAL before checking (CLI --repair): repeated-index and duplicate
  // faces dropped, zero-area faces removed, holes of at most repair_max_hole_edges
  // edges filled, self-intersections re-meshed (validate_repair.cpp). A result
  // that is still invalid is reported as usual, each message starting "after --repair".
  bool repair = false;
  size_t repair_max_hole_edges = 1000;
};

// What --repair did (ValidationReport::repair; report.json "input.repair").
struct RepairReport {
  bool ran = false;
  uint64_t faces_before = 0, faces_after = 0;
  uint64_t duplicate_faces_removed = 0;   // repeated vertex index, or the same three vertices again
  uint64_t degenerate_faces_removed = 0;  // below degenerate_area_rel, gone after the repair
  uint64_t holes_filled = 0, hole_faces_added = 0;
  uint64_t holes_left = 0;                // over repair_max_hole_edges
  uint64_t self_intersections_found = 0;  // intersecting face pairs handed to CGAL
  std::string note;                       // a step that could not run, and why
  std::string summary() const;            // one line, also a validation warning
};

// One failed check. `where` holds the first (at most max_listed) offenders:
//   kIndexOutOfRange, kDegenerateFace, kTooManyLabels,
//   kSingleLabel                                        face indices
//   kNonFiniteVertex, kNonManifoldVertex                vertex indices
//   kOpenBoundary, kNonManifoldEdge,
//   kInconsistentOrientation                            edges as vertex pairs, flattened
//                                                       (a0, b0, a1, b1, ...)
//   kSelfIntersection                                   face pairs, flattened
//   kNestedComponents                                   (inner, outer) component pairs,
//                                                       flattened; components are numbered
//                                                       by their lowest face index
struct ValidationProblem {
  ErrorCode code = ErrorCode::kOk;
  std::string message;           // what and where, with counts
  uint64_t count = 0;            // offenders in total (faces, edges, vertices, pairs,
                                 // labels over the limit)
  std::vector<uint64_t> where;   // first offending indices, see above
};

struct ValidationReport {
  std::vector<ValidationProblem> problems;  // empty: the mesh is valid
  std::vector<std::string> warnings;        // e.g. orientation flipped (also sent to ctx.warn)
  size_t components = 0;                    // closed connected components (set when ok)
  bool flipped = false;                     // some component was inward and got flipped
  double volume_mm3 = 0;                    // enclosed volume after flipping (set when ok)
  RepairReport repair;                      // ran = false without ValidateOptions::repair

  bool ok() const { return problems.empty(); }
  Error first_error() const;  // problems[0] as an Error (precondition: !ok())
  // The first problem with this code, or nullptr.
  const ValidationProblem* find(ErrorCode code) const;
};

struct ValidationResult {
  AttributedMesh mesh;  // the input, with inward components flipped outward
  ValidationReport report;
};

// Checks, in this order (later checks are skipped when earlier ones fail and
// would be meaningless): no faces, label array size, indices in range, finite
// coordinates, label count, degenerate faces, open/non-manifold edges,
// non-manifold vertices, orientation consistency, self-intersections, nesting
// of components, a single label; then flips inward-oriented components. Several closed
// components are accepted when disjoint and not nested.
// Cancellation or a passed deadline yields one problem with kCancelled /
// kDeadlineExceeded. Progress is reported as stage "validate".
ValidationResult validate(AttributedMesh mesh, const ValidateOptions& options, Context& ctx);

// The repair step alone (validate() runs it when options.repair is set).
Result<TriMesh> repair_mesh(const TriMesh& mesh, const ValidateOptions& options, RepairReport& report,
                            Context& ctx);

}  // namespace volseg
