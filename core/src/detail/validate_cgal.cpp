// CGAL part of validate(): self-intersections (box-filtered exact triangle
// tests) and nesting of closed components (ray-parity point-in-mesh).

#include "detail/validate_cgal.h"

#include <CGAL/AABB_face_graph_triangle_primitive.h>
#include <CGAL/AABB_traits.h>
#include <CGAL/AABB_tree.h>
#include <CGAL/Exact_predicates_inexact_constructions_kernel.h>
#include <CGAL/Polygon_mesh_processing/self_intersections.h>
#include <CGAL/Side_of_triangle_mesh.h>
#include <CGAL/Surface_mesh.h>

#include <algorithm>
#include <array>
#include <atomic>
#include <exception>
#include <memory>
#include <optional>
#include <string>

namespace volseg::detail {
namespace {

using Kernel = CGAL::Exact_predicates_inexact_constructions_kernel;
using Point = Kernel::Point_3;
using Mesh = CGAL::Surface_mesh<Point>;
using VertexIndex = Mesh::Vertex_index;
using HalfedgeIndex = Mesh::Halfedge_index;
using FaceIndex = Mesh::Face_index;

// Thrown from inside CGAL (through TBB, which rethrows it in this thread) to
// abandon the test when the job is cancelled.
struct CancelSignal {};

// The mesh's points, plus a cancellation check: CGAL reads vertex positions
// for every candidate face pair, so this is the one hook that runs often
// inside self_intersections(). Reading an atomic per call is cheap; the full
// check (deadline: a clock read) runs every 4096 reads per thread.
struct CancellablePointMap {
  using key_type = VertexIndex;
  using value_type = Point;
  using reference = const Point&;
  using category = boost::readable_property_map_tag;

  struct Shared {
    const Context* ctx = nullptr;
    std::atomic<bool> stop{false};
    Error error{ErrorCode::kOk, {}};  // written once, by the thread that sets stop first
    std::atomic<bool> error_set{false};
  };

  const Mesh::Property_map<VertexIndex, Point>* points = nullptr;
  Shared* shared = nullptr;

  friend reference get(const CancellablePointMap& m, key_type v) {
    thread_local uint32_t reads = 0;
    if ((++reads & 4095u) == 0) {
      Status s = m.shared->ctx->check();
      if (!s.ok() && !m.shared->error_set.exchange(true)) {
        m.shared->error = s.error();
        m.shared->stop.store(true, std::memory_order_release);
      }
    }
    if (m.shared->stop.load(std::memory_order_relaxed)) throw CancelSignal{};
    return (*m.points)[v];
  }
};

// Builds the halfedge structure directly from the edge pairing validate()
// computed: linear, keeps face f as Face_index(f), and cannot hit the
// add_face() failure modes (all faces are known to form a closed 2-manifold).
Mesh build_surface_mesh(const ClosedSurface& s) {
  const TriMesh& m = *s.mesh;
  Mesh sm;
  sm.reserve(static_cast<Mesh::size_type>(m.num_vertices()), s.num_edges,
             static_cast<Mesh::size_type>(m.num_faces()));
  for (const Vec3& p : m.positions) sm.add_vertex(Point(p[0], p[1], p[2]));
  // Edge e's halfedge(e) runs from its lower to its higher vertex index.
  for (uint32_t e = 0; e < s.num_edges; ++e) sm.add_edge();
  const auto& ce = *s.corner_edge;
  auto corner_halfedge = [&](uint32_t f, int c) {
    const Tri& t = m.triangles[f];
    uint32_t a = t[c], b = t[(c + 1) % 3];
    HalfedgeIndex h = sm.halfedge(Mesh::Edge_index(ce[3 * f + c]));
    return a < b ? h : sm.opposite(h);
  };
  for (uint32_t f = 0; f < m.num_faces(); ++f) {
    FaceIndex fi = sm.add_face();
    const Tri& t = m.triangles[f];
    std::array<HalfedgeIndex, 3> h{corner_halfedge(f, 0), corner_halfedge(f, 1),
                                   corner_halfedge(f, 2)};
    for (int c = 0; c < 3; ++c) {
      VertexIndex target(t[(c + 1) % 3]);
      sm.set_target(h[c], target);
      sm.set_face(h[c], fi);
      sm.set_next(h[c], h[(c + 1) % 3]);
      sm.set_halfedge(target, h[c]);  // any incoming halfedge: no border on a closed mesh
    }
    sm.set_halfedge(fi, h[0]);
  }
  CGAL_assertion(sm.is_valid(false));  // debug builds: the hand-made connectivity is sound
  return sm;
}

template <class Tag>
void collect_intersections(const Mesh& sm, const CancellablePointMap& vpm,
                           std::vector<std::pair<FaceIndex, FaceIndex>>& out) {
  namespace PMP = CGAL::Polygon_mesh_processing;
  PMP::self_intersections<Tag>(sm, std::back_inserter(out),
                               CGAL::parameters::vertex_point_map(vpm).geom_traits(Kernel()));
}

using Tree = CGAL::AABB_tree<
    CGAL::AABB_traits<Kernel, CGAL::AABB_face_graph_triangle_primitive<Mesh>>>;
using Side = CGAL::Side_of_triangle_mesh<Mesh, Kernel, CGAL::Default, Tree>;

struct Box {
  Vec3 min, max;
  bool contains(const Box& o) const {
    for (int k = 0; k < 3; ++k)
      if (o.min[k] < min[k] || o.max[k] > max[k]) return false;
    return true;
  }
};

// Component i lies inside j iff any of its points does, as they do not
// intersect; a point on j's surface decides nothing, so try a few vertices.
Status find_nested(const ClosedSurface& s, const Mesh& sm, size_t max_listed, Context& ctx,
                   GeometryFindings& out) {
  const TriMesh& m = *s.mesh;
  const auto& comp = *s.face_component;
  const uint32_t k = s.num_components;
  std::vector<std::vector<FaceIndex>> faces(k);
  std::vector<Box> box(k);
  std::vector<char> seen(k, 0);
  for (uint32_t f = 0; f < m.num_faces(); ++f) {
    uint32_t c = comp[f];
    faces[c].push_back(FaceIndex(f));
    for (uint32_t v : m.triangles[f]) {
      const Vec3& p = m.positions[v];
      if (!seen[c]) {
        box[c] = {p, p};
        seen[c] = 1;
      }
      for (int d = 0; d < 3; ++d) {
        box[c].min[d] = std::min(box[c].min[d], p[d]);
        box[c].max[d] = std::max(box[c].max[d], p[d]);
      }
    }
  }
  std::vector<std::unique_ptr<Tree>> trees(k);
  std::vector<std::unique_ptr<Side>> sides(k);
  for (uint32_t i = 0; i < k; ++i) {
    if (Status st = ctx.check(); !st.ok()) return st;
    for (uint32_t j = 0; j < k; ++j) {
      if (i == j || !box[j].contains(box[i])) continue;
      if (!sides[j]) {
        trees[j] = std::make_unique<Tree>(faces[j].begin(), faces[j].end(), sm);
        sides[j] = std::make_unique<Side>(*trees[j]);
      }
      bool inside = true;  // every probe on the boundary: touching, not separate
      constexpr size_t kProbes = 8;
      for (size_t n = 0; n < std::min(kProbes, faces[i].size()); ++n) {
        const Tri& t = m.triangles[faces[i][n].idx()];
        const Vec3& p = m.positions[t[n % 3]];
        CGAL::Bounded_side side = (*sides[j])(Point(p[0], p[1], p[2]));
        if (side == CGAL::ON_BOUNDARY) continue;
        inside = side == CGAL::ON_BOUNDED_SIDE;
        break;
      }
      if (!inside) continue;
      ++out.nested;
      if (out.first_nested.size() < max_listed) out.first_nested.emplace_back(i, j);
    }
  }
  return {};
}

}  // namespace

Result<GeometryFindings> check_geometry(const ClosedSurface& surface, bool check_intersections,
                                        bool parallel, size_t max_listed, Context& ctx) {
  GeometryFindings out;
  CancellablePointMap::Shared shared;
  shared.ctx = &ctx;
  try {
    Mesh sm = build_surface_mesh(surface);
    if (Status st = ctx.check(); !st.ok()) return st.error();
    ctx.progress("validate", 0.35);
    if (check_intersections) {
      auto points = sm.points();
      CancellablePointMap vpm{&points, &shared};
      std::vector<std::pair<FaceIndex, FaceIndex>> found;
      if (parallel) {
        collect_intersections<CGAL::Parallel_if_available_tag>(sm, vpm, found);
      } else {
        collect_intersections<CGAL::Sequential_tag>(sm, vpm, found);
      }
      std::vector<std::pair<uint32_t, uint32_t>> pairs;
      pairs.reserve(found.size());
      for (auto [a, b] : found) {
        uint32_t f = static_cast<uint32_t>(a.idx()), g = static_cast<uint32_t>(b.idx());
        // CGAL reports a face with exactly collinear corners as (f, f).
        if (f == g) out.collinear_faces.push_back(f);
        else pairs.emplace_back(std::min(f, g), std::max(f, g));
      }
      std::sort(pairs.begin(), pairs.end());
      pairs.erase(std::unique(pairs.begin(), pairs.end()), pairs.end());
      std::sort(out.collinear_faces.begin(), out.collinear_faces.end());
      out.intersections_checked = true;
      out.intersecting_pairs = pairs.size();
      pairs.resize(std::min(pairs.size(), max_listed));
      out.first_pairs = std::move(pairs);
      ctx.progress("validate", 0.85);
    }
    // Nesting is meaningless when shells cross each other.
    if (surface.num_components > 1 && out.intersecting_pairs == 0 && out.collinear_faces.empty()) {
      if (Status st = find_nested(surface, sm, max_listed, ctx, out); !st.ok()) return st.error();
      out.nesting_checked = true;
    }
  } catch (const CancelSignal&) {
    return shared.error;
  } catch (const std::exception& e) {
    return make_error(ErrorCode::kInternal,
                      std::string("CGAL failed in the self-intersection/nesting test: ") + e.what());
  } catch (...) {
    return make_error(ErrorCode::kInternal,
                      "CGAL failed in the self-intersection/nesting test (unknown exception)");
  }
  return out;
}

}  // namespace volseg::detail
