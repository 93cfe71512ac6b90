// The state of one smooth_interfaces() call (stage 3, §3.3), shared by the
// files of this folder, one step of Algorithm 1 each:
//   vertex_classes.cpp   the vertex roles, the input tets' signs, vertex -> tets
//   interface_setup.cpp  each interface's mesh, kept components, loop distances
//   junctions.cpp        junction curves and their 1-D Laplacian moves
//   interior.cpp         the optional Laplacian of the tet vertices off every part surface
//   propose.cpp          one interface's proposal: the DE of Eqs. 8-11 (interface-wide), or fairing
//   vertex_de.cpp        ... the default per-vertex DE, over vertex_colouring.cpp's classes,
//                        with local_energy.h's incremental Eq. 11
//   distance_bounds.cpp  setup's distances to the outer surface, exact or a lower bound
//   guards.cpp           the thickness rule (lines 13-17) and the inversion guard
//   tet_guard.cpp        ... the guard's tet test over per-vertex tet lists
//   monotone.cpp         the guarded moves undone where f*, area or mean |H| rose
//   smooth.cpp           the driver: setup, the outer loop, the statistics
#pragma once

#include <tbb/parallel_for.h>

#include <cstdint>
#include <vector>

#include "smooth/interface_mesh.h"
#include "smooth/surface_distance.h"
#include "smooth/tet_guard.h"
#include "volseg/context.h"
#include "volseg/metrics.h"
#include "volseg/smooth.h"

namespace volseg::smooth {

// Vertex roles in the whole tet mesh.
enum Role : uint8_t {
  kInterior = 0,  // on no part surface
  kOuter,         // on the outer surface
  kFree,          // on exactly one interface, with a gene
  kKept,          // on one interface but in a component without fixed vertices
  kJunctionCurve, // on >= 2 interfaces, smoothed along its curve
  kJunctionFixed, // on >= 2 interfaces, fixed
  kFrozen,        // in a non-positive input tet: never moves
};

struct Move {
  uint32_t vertex;
  Vec3 to;
};

// options_check.cpp
Status check_options(const SmoothOptions& o);
Status check_inputs(const TetMesh& tets, const PartSet& ps, const TriMesh& input, bool need_input);

// propose.cpp: appends the moves from base to target of m's free vertices to
// out if f* at target (best_fitness, one evaluation) is below current; else
// best_fitness = current and nothing moves.
void propose_if_lower(const IfaceMesh& m, const std::vector<Vec3>& base, const std::vector<Vec3>& target,
                      double current, double gamma, std::vector<Move>& out, double& best_fitness, uint64_t& evals);

// guards.cpp: the exact orientation of a, b, c, d is positive (CGAL's predicate).
bool positively_oriented(const Vec3& a, const Vec3& b, const Vec3& c, const Vec3& d);

class Smoother {
 public:
  Smoother(const TetMesh& tets, const PartSet& ps, const TriMesh& input, const SmoothOptions& o,
           Context& ctx)
      : tets_(tets), ps_(ps), input_(input), o_(o), ctx_(ctx),
        weights_(o.method == SmoothMethod::kFairing ? o.fairing_weights : o.de_weights),
        pos_(ps.positions) {}

  Result<SmoothResult> run();

 private:
  Status setup();
  Status iterate(std::vector<double>& current);
  void finish();
  size_t thin_vertices(const IfaceMesh& m) const;
  void classify();
  void build_interface(size_t i, std::vector<uint32_t>& local_of);
  void build_junctions();
  void build_interior();
  void build_guard();
  // dist_ and exact_ of the free and junction-curve vertices (distance_bounds.cpp).
  void initial_distances();
  // Interface i's moves for outer iteration `iteration` (from 1), its f* after them, evaluations.
  Status propose(size_t i, uint32_t iteration, std::vector<Move>& out, double& best_fitness, uint64_t& evals);
  Status propose_per_vertex(size_t i, uint32_t iteration, std::vector<Move>& out, double& best_fitness,
                            uint64_t& evals);
  std::vector<Move> junction_moves() const;
  std::vector<Move> interior_moves() const;
  // Thickness filter, apply, inversion guard. Counts rejections by role.
  Status apply(std::vector<Move>& moves, bool thickness);
  // apply()'s state, indexed like its move list: the positions before, the
  // distance at the target (exact or a lower bound), halvings, kept.
  struct Pending {
    std::vector<Vec3> old;
    std::vector<double> dist;
    std::vector<uint8_t> exact;
    std::vector<uint32_t> halvings;
    std::vector<uint8_t> keep;
  };
  bool thickness_ok(uint32_t v, const Vec3& from, const Vec3& to, double& d, uint8_t& exact) const;
  void thickness_filter(std::vector<Move>& moves, Pending& st);
  std::vector<uint32_t> place(const std::vector<Move>& moves, const Pending& st);
  bool pull_back(const std::vector<uint32_t>& bad, bool check_thickness, Pending& st, std::vector<uint32_t>& changed);
  // apply(), then undo and retry without the moves on any interface whose f*
  // rose, until none rose; current[i] becomes the f* of every touched interface.
  // Also undone: moves on an interface whose area or mean |H| (surface_metrics,
  // the numbers the stats and issue 4 judge) rose; quality_ follows the state.
  Status apply_monotone(std::vector<Move> moves, std::vector<double>& current);
  // Marks (vertex_stamp_ = stamp_) the moves of interface i to drop after its
  // area or mean |H| rose; h_after: its vertex_abs_h in the rejected state,
  // next: its metrics there. pos_ is the state before.
  void blame_quality(uint32_t i, const std::vector<double>& h_after, const SurfaceMetrics& next);
  double fitness_now(size_t i);
  // The DE's seed for interface i in outer iteration `iteration`, from SmoothOptions::seed.
  uint64_t de_seed(size_t i, uint32_t iteration) const;
  void count_reject(uint32_t v, bool thickness);
  bool parallel() const { return o_.parallel; }
  template <class F>
  void for_each(size_t n, const F& f) const {
    if (parallel() && n > 1) tbb::parallel_for(size_t(0), n, f);
    else for (size_t i = 0; i < n; ++i) f(i);
  }

  const TetMesh& tets_;
  const PartSet& ps_;
  const TriMesh& input_;
  const SmoothOptions& o_;
  Context& ctx_;
  LaplacianWeights weights_ = LaplacianWeights::kUniform;

  std::vector<Vec3> pos_;
  SurfaceDistance distance_;

  std::vector<uint8_t> role_;
  std::vector<uint32_t> owner_;       // the interface of a kFree/kKept vertex
  std::vector<double> dist_;          // distance to the outer surface of movable surface vertices,
  std::vector<uint8_t> exact_;        //   exact or (0) a lower bound
  TetGuard guard_;                    // the tets around each movable vertex
  std::vector<uint8_t> in_check_;     // TetGuard::failing's membership marks
  std::vector<IfaceMesh> ifaces_;
  std::vector<std::array<uint32_t, 2>> curve_nbrs_;  // per junction-curve vertex (indexed via curve_)
  std::vector<uint32_t> curve_;                      // junction-curve vertices
  std::vector<uint32_t> interior_, in_off_, in_adj_;  // interior vertices and tet-edge neighbours
  std::vector<uint8_t> moved_ever_, thick_hit_;
  std::vector<uint32_t> move_index_;   // vertex -> index in the current move list
  std::vector<uint32_t> vertex_stamp_;
  uint32_t stamp_ = 0;
  std::vector<uint8_t> in_moves_;      // vertex is in the move list apply_monotone is trying
  std::vector<SurfaceMetrics> quality_;  // per interface at the current positions

  SmoothStats stats_;
};

}  // namespace volseg::smooth
