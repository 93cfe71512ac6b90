// The one place that calls TetGen (tetgen.h stays inside tetgen_runner.cpp).
//
// TetGen throws int on failure, has assert() compiled in, and can run for a
// very long time; run_tetgen_raw() can therefore run it in a forked child that
// only calls TetGen and write(2)s the result into a memfd the parent maps (a
// header on a pipe says it is there), so an abort, a hang or a cancel never
// takes the calling process down.
#pragma once

#include <cstdint>
#include <functional>
#include <string>
#include <vector>

#include "volseg/context.h"
#include "volseg/mesh.h"
#include "volseg/result.h"

namespace volseg::detail {

struct TetgenOutput;

struct TetgenRequest {
  std::string switches;          // TetGen command line without the dash, e.g. "pq1.6a0.1nzQ"
  bool isolate = true;           // run in a forked child (cancellable, survives aborts)
  double timeout_s = 0;          // > 0 and isolated: kill TetGen after this long
  // The timeout counts the child's CPU time rather than wall time (the
  // automatic timeouts: a hang in TetGen spins, while a loaded machine only
  // slows it down); wall time past 4 x timeout_s still stops it.
  bool timeout_on_cpu = false;
  double expected_seconds = 1;   // scale of the elapsed-time pseudo-progress
  // With switches "r...": the mesh to refine instead of the surface (its
  // points first, in order; its boundary faces keep their markers). Not owned.
  const TetgenOutput* refine_from = nullptr;
  // With switches "...i...": points TetGen inserts into the mesh (x, y, z
  // each), inside the domain and off its boundary. Not owned.
  const std::vector<double>* add_points = nullptr;
};

// TetGen's output as flat arrays, indices zero-based.
//   points        #P×3 coordinates (the input vertices first, in input order)
//   tets          #T×4 vertex indices, in TetGen's (consistent) orientation
//   neighbors     #T×4 tet across the face opposite corner i, -1 outside
//                 (may be empty when TetGen gave none)
//   faces         #B×3 vertex indices of the boundary faces
//   face_markers  #B facet markers of those faces (input face index + 1)
struct TetgenOutput {
  std::vector<double> points;
  std::vector<int32_t> tets;
  std::vector<int32_t> neighbors;
  std::vector<int32_t> faces;
  std::vector<int32_t> face_markers;
  double seconds = 0;  // wall time inside tetrahedralize()
};

// Each input triangle becomes one facet with marker face index + 1.
// Errors: kTetrahedralizationFailed (TetGen error, crash, timeout),
// kCancelled / kDeadlineExceeded (from ctx, isolated mode only), kInternal.
Result<TetgenOutput> run_tetgen_raw(const TriMesh& surface, const TetgenRequest& request,
                                    Context& ctx);

// Two TetGen runs at once, each in its own child process (isolated mode
// only): the first whose output is good() is kept and the other is killed.
// An output that is not good waits for the other run, and is kept only when
// that one fails. Both failing gives the first request's error.
struct RaceOutcome {
  Result<TetgenOutput> output = make_error(ErrorCode::kInternal, "TetGen did not run");
  int winner = -1;                   // 0 or 1: whose output it is; -1: none
  double seconds[2] = {0, 0};        // wall time each ran until it ended or was stopped
  std::string loser_error[2];        // why a run that did not win ended (empty: it won or
                                     // finished with an output that was not good)
};
RaceOutcome run_tetgen_race(const TriMesh& surface, const TetgenRequest& first,
                            const TetgenRequest& second,
                            const std::function<bool(const TetgenOutput&)>& good, Context& ctx);

// Whether running TetGen again with a slightly different max volume may
// succeed: it hung past the timeout or died on an internal assertion or a
// crash (TetGen 1.5 does both on some bounds and not on their neighbours).
// Not for its own error codes (bad input) or being killed from outside.
bool retry_may_help(const Error& error);

// "self-intersection", "out of memory", ... for TetGen's terminatetetgen() codes.
const char* tetgen_error_meaning(int code);

}  // namespace volseg::detail
