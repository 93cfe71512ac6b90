// Input validation: before any geometry work, every input is checked.
//
// Each failure has a typed code and a message that names what and where:
// counts and the first few offending face / edge / vertex indices.
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include "volseg/context.h"
#include "volseg/mesh.h"
#include "volseg/result.h"

namespace volseg {

struct ValidateOptions {
  uint32_t max_labels = 64;              // more distinct labels: kTooManyLabels
  bool check_self_intersections = true;  // CGAL triangle-soup test, O(F log F)
  double degenerate_area_rel = 1e-14;    // area below this × bbox diagonal² is zero
  size_t max_listed = 5;                 // offending indices named per problem
};

struct ValidationProblem {
  ErrorCode code = ErrorCode::kOk;
  std::string message;           // what and where, with counts
  std::vector<uint64_t> where;   // first offending indices (faces/vertices/edges)
};

struct ValidationReport {
  std::vector<ValidationProblem> problems;  // empty: the mesh is valid
  std::vector<std::string> warnings;        // e.g. orientation flipped
  size_t components = 0;                    // closed connected components
  bool flipped = false;                     // some component was inward and got flipped
  double volume_mm3 = 0;                    // after flipping

  bool ok() const { return problems.empty(); }
  Error first_error() const;  // problems[0] as an Error (precondition: !ok())
};

struct ValidationResult {
  AttributedMesh mesh;  // the input, with inward components flipped outward
  ValidationReport report;
};

// Checks, in this order (later checks are skipped when earlier ones fail and
// would be meaningless): no faces, indices in range, finite coordinates,
// label count, degenerate faces, open/non-manifold edges, non-manifold
// vertices, orientation consistency, self-intersections, nesting of
// components; then flips inward-oriented components.
ValidationResult validate(AttributedMesh mesh, const ValidateOptions& options, Context& ctx);

}  // namespace volseg
