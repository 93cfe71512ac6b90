// Paper §3.4, extractability test (the vertex test of Surface2Volume, made
// symmetric and completed by an edge sweep): part P moving along d to
// infinity collides with none of the remaining parts R when
//   - no ray from a vertex of P along d hits a triangle of R,
//   - no ray from a vertex of R along -d hits a triangle of P,
//   - no convex edge of P with a face facing d, swept along d, crosses a
//     convex edge of R with a face facing -d.
// The first two catch vertex-face contacts; two thin bars crossing each
// other can touch edge against edge with every vertex outside the other's
// sweep, which only the third catches (a first edge-edge contact that pushes
// in is always between strictly convex edges whose wedges a small step does
// not carry into themselves: PartFaces in collision_internal.h). A ray
// starting at a vertex shared with the other side ignores the faces incident
// to that vertex (it starts on them; the local filter on shared faces
// decides those), and edge pairs that share a vertex are not swept against
// each other. A ray is cast only against the faces it could enter through
// (their normal against it), which any ray entering the other side past its
// start meets; a ray from a vertex with such a face of the other side at it
// may enter at its start, and is cast against every face (it then leaves
// through one). Exact predicates (CGAL Epick) on the global positions
// decide; in front of them, the rays go through a grid of the faces' shadows
// across d (shadow_grid.h) and the edges through CGAL's box intersection.
//
// Files: part_faces.cpp (a part's faces, convex edges and the caches),
// shadow_grid.{h,cpp}, vertex_rays.cpp, edge_sweep.cpp, exact_tests.{h,cpp}
// (CGAL's predicates), collision.cpp (SweepTester: a direction's set-up and
// the kept verdicts); collision_internal.h is what they share.
#pragma once

#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include "volseg/mesh.h"
#include "volseg/parts.h"

namespace volseg::extract {

struct SweepHits {
  size_t forward_rays = 0;   // rays cast from P's vertices (after culling)
  size_t backward_rays = 0;  // rays cast from R's vertices (after culling)
  size_t edge_pairs = 0;     // edge pairs whose boxes overlap (across d, and not behind along d)
  size_t p_edges_swept = 0;  // edges of P in the sweep (convex, facing d, near R's shadow)
  size_t r_edges_swept = 0;  // edges of R swept against (convex, facing -d, near P and ahead of it)
  size_t forward_hits = 0;   // vertices of P whose ray along d hits R
  size_t backward_hits = 0;  // vertices of R whose ray along -d hits P
  size_t edge_hits = 0;      // edge pairs (P, R) whose sweep crosses
  size_t degenerate_faces = 0;  // zero-area faces left out of the ray tests (their edges stay)
  // Rays (from P's vertices, from R's) that met the other side only on a
  // face's border, in sliding contact (exact_tests.h touches_only): no hits.
  size_t forward_contacts = 0, backward_contacts = 0;
  std::string first;  // the first hit, e.g. "vertex 17 of part 2 hits part 0 face 40"
  std::string error;  // non-empty when the test could not run (then collides() is true)
  bool collides() const { return forward_hits + backward_hits + edge_hits > 0 || !error.empty(); }
};

// One part's faces as exact triangles, with its sorted edges (global vertices).
struct PartFaces;

// PartFaces by part index, reused while a part's faces and vertex positions
// stay the same (checked exactly on every use, not by a hash): stage 4 tests
// the same parts against each other again and again, and the convex edges
// take an exact predicate per edge. Thread-safe.
class PartFacesCache {
 public:
  PartFacesCache();
  ~PartFacesCache();
  PartFacesCache(const PartFacesCache&) = delete;
  PartFacesCache& operator=(const PartFacesCache&) = delete;
  // The faces of part p as they are now; built when missing or stale.
  std::shared_ptr<const PartFaces> get(const PartSet& set, uint32_t p);
  // get() for each of `parts`, in parallel; the entries in the order of `parts`.
  std::vector<std::shared_ptr<const PartFaces>> prepare(const PartSet& set,
                                                        const std::vector<uint32_t>& parts);
  // Full tests that found no collision, kept by (part, parts against, unit
  // direction) with the entries they ran on: while every one of those
  // entries is still the cache's entry (the parts exactly unchanged), the
  // same test is the same computation, and SweepTester::test returns the
  // kept result. The final verification re-tests each part against the parts
  // after it; those that nothing changed since the part left are not run twice.
  size_t reused_verdicts() const;

 private:
  friend class SweepTester;
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

// The faces of some parts (one tree each), tagged by part.
class PartScene {
 public:
  // cache: where to take the parts' faces from (nullptr: build them here).
  PartScene(const PartSet& set, const std::vector<uint32_t>& parts, PartFacesCache* cache = nullptr);
  ~PartScene();
  PartScene(const PartScene&) = delete;
  PartScene& operator=(const PartScene&) = delete;
  struct Impl;
  const Impl& impl() const { return *impl_; }

 private:
  std::unique_ptr<Impl> impl_;
};

// P against the parts `remaining`, which the scene must contain (faces of
// other parts in the scene, P's included, are skipped). Build once per
// (P, remaining) and test many directions.
class SweepTester {
 public:
  SweepTester(const PartSet& set, uint32_t part, const std::vector<uint32_t>& remaining,
              std::shared_ptr<const PartScene> scene, PartFacesCache* cache = nullptr);
  ~SweepTester();
  SweepTester(const SweepTester&) = delete;
  SweepTester& operator=(const SweepTester&) = delete;

  // d need not be unit. stop_at_first: return at the first vertex-ray hit
  // (for the search; the edge sweep always tests every pair). Rays and edge
  // pairs are tested in parallel; counts and the first hit reported do not
  // depend on the schedule.
  SweepHits test(const Vec3& d, bool stop_at_first) const;
  // Only the vertex rays (both ways), and only until more than give_up_after
  // of them hit: a cheap count of how much of P runs into R along d.
  SweepHits vertex_hits(const Vec3& d, size_t give_up_after) const;
  struct Impl;  // collision_internal.h

 private:
  SweepHits run(const Vec3& d, size_t give_up_after, bool edges) const;
  std::unique_ptr<Impl> impl_;
};

}  // namespace volseg::extract
