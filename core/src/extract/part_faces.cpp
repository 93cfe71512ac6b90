// One part's faces as the collision test reads them (collision_internal.h),
// and the caches of them: PartFacesCache, PartScene.
#include <algorithm>
#include <cmath>

#include <tbb/parallel_for.h>
#include <tbb/parallel_invoke.h>

#include "detail/edge_buckets.h"
#include "extract/collision_internal.h"
#include "extract/exact_tests.h"

namespace volseg::extract {

void parallel_blocks(size_t blocks, const std::function<void(size_t)>& body) {
  tbb::parallel_for(size_t{0}, blocks, [&](size_t b) { body(b); });
}

PartFaces::PartFaces(const PartSet& set, uint32_t p) : part(p) {
  const Part& pr = set.parts[p];
  local_tris = pr.mesh.triangles;
  global_vertex = pr.global_vertex;
  positions.reserve(global_vertex.size());
  for (uint32_t g : global_vertex) positions.push_back(set.positions[g]);
  // The triangles and the convex edges are independent: side by side.
  tbb::parallel_invoke([&] { collect_faces(set); }, [&] { find_convex_edges(set); });
}

// The faces' normals, and the proper ones with their corners and balls.
void PartFaces::collect_faces(const PartSet& set) {
  verts.reserve(local_tris.size());
  face.reserve(local_tris.size());
  balls.reserve(local_tris.size());
  normals.resize(local_tris.size());
  for (uint32_t f = 0; f < local_tris.size(); ++f) {
    const Tri& t = local_tris[f];
    const Tri g{global_vertex[t[0]], global_vertex[t[1]], global_vertex[t[2]]};
    const Vec3 u = sub(set.positions[g[1]], set.positions[g[0]]),
               v = sub(set.positions[g[2]], set.positions[g[0]]), n = cross(u, v);
    const double len = std::sqrt(dot(n, n));
    normals[f] = len > 1e-5 * std::sqrt(dot(u, u) * dot(v, v)) ? scale(n, 1 / len) : Vec3{0, 0, 0};
    if (exactly_collinear(set.positions[g[0]], set.positions[g[1]], set.positions[g[2]])) {
      ++degenerate;
      continue;
    }
    Ball ball{scale(add(add(set.positions[g[0]], set.positions[g[1]]), set.positions[g[2]]), 1.0 / 3), 0};
    for (uint32_t k : g) ball.r = std::max(ball.r, norm(sub(set.positions[k], ball.c)));
    ball.r *= 1 + 1e-12;
    balls.push_back(ball);
    verts.push_back(g);
    face.push_back(f);
  }
}


void PartFaces::find_convex_edges(const PartSet& set) {
  // Half-edges by their lower global vertex, each vertex's by the other
  // end: the kept edges come out sorted.
  struct Half {
    uint32_t hi;              // the other end (global)
    uint32_t face, opposite;  // local face, its vertex off the edge (global)
  };
  std::vector<Tri> global_tris(local_tris.size());
  for (size_t f = 0; f < local_tris.size(); ++f)
    for (int k = 0; k < 3; ++k) global_tris[f][k] = global_vertex[local_tris[f][k]];
  std::vector<uint32_t> start;
  const std::vector<Half> half = detail::edges_by_low_vertex<Half>(
      global_tris, set.positions.size(),
      [&](uint32_t f, int k, uint32_t, uint32_t hi) { return Half{hi, f, global_tris[f][(k + 2) % 3]}; },
      start);
  // The buckets in fixed slices of about equal numbers of half-edges, side
  // by side (the exact predicate per edge is most of the cost), joined in order.
  constexpr uint32_t kSlices = 16;
  auto slice_start = [&](uint32_t s) {  // the first bucket of slice s
    const uint64_t want = uint64_t{start.back()} * s / kSlices;
    return static_cast<uint32_t>(std::lower_bound(start.begin(), start.end() - 1, want) - start.begin());
  };
  std::vector<std::vector<Edge>> slice_edges(kSlices);
  std::vector<std::vector<std::array<uint32_t, 2>>> slice_faces(kSlices);
  tbb::parallel_for(uint32_t{0}, kSlices, [&](uint32_t s) {
    const uint32_t g0 = slice_start(s), g1 = s + 1 == kSlices ? static_cast<uint32_t>(start.size() - 1)
                                                             : slice_start(s + 1);
    std::vector<Edge>& out_edges = slice_edges[s];
    std::vector<std::array<uint32_t, 2>>& out_faces = slice_faces[s];
    for (uint32_t g = g0; g < g1; ++g) {  // most buckets are empty: the part's vertices only
      const auto b0 = half.begin() + start[g], b1 = half.begin() + start[g + 1];
      for (auto it = b0; it != b1;) {
        auto jt = it + 1;
        while (jt != b1 && jt->hi == it->hi) ++jt;
        bool keep = true;  // a non-manifold edge stays (the parts are checked manifold elsewhere)
        std::array<uint32_t, 2> faces{kNoFace, kNoFace};
        if (jt - it == 2) {
          // The first face's plane, oriented outward (counter-clockwise seen
          // from outside): the other face's far vertex strictly inside means
          // a convex edge.
          const Tri& t = global_tris[it->face];
          keep = strictly_below(set.positions[t[0]], set.positions[t[1]], set.positions[t[2]],
                                set.positions[(it + 1)->opposite]);
          faces = {it->face, (it + 1)->face};
        }
        if (keep) {
          out_edges.push_back({g, it->hi});
          out_faces.push_back(faces);
        }
        it = jt;
      }
    }
  });
  size_t total = 0;
  for (const auto& e : slice_edges) total += e.size();
  edges.reserve(total);
  edge_faces.reserve(total);
  for (uint32_t s = 0; s < kSlices; ++s) {
    edges.insert(edges.end(), slice_edges[s].begin(), slice_edges[s].end());
    edge_faces.insert(edge_faces.end(), slice_faces[s].begin(), slice_faces[s].end());
  }
}

bool PartFaces::matches(const PartSet& set, uint32_t p) const {
  const Part& pr = set.parts[p];
  if (pr.mesh.triangles != local_tris || pr.global_vertex != global_vertex) return false;
  for (size_t i = 0; i < global_vertex.size(); ++i)
    if (set.positions[global_vertex[i]] != positions[i]) return false;
  return true;
}

void PartFaces::faces_at(uint32_t g, uint32_t also, std::vector<Tri>& out) const {
  std::call_once(at_once_, [&] {
    at_.reserve(3 * local_tris.size());
    for (uint32_t f = 0; f < local_tris.size(); ++f)
      for (uint32_t k : local_tris[f]) at_.emplace_back(global_vertex[k], f);
    std::sort(at_.begin(), at_.end());
  });
  auto it = std::lower_bound(at_.begin(), at_.end(), std::pair<uint32_t, uint32_t>{g, 0});
  for (; it != at_.end() && it->first == g; ++it) {
    const Tri& t = local_tris[it->second];
    const Tri c{global_vertex[t[0]], global_vertex[t[1]], global_vertex[t[2]]};
    if (also == kNoVertex || incident(c, also)) out.push_back(c);
  }
}

size_t PartFacesCache::reused_verdicts() const {
  std::lock_guard<std::mutex> lock(impl_->mutex);
  return impl_->reused;
}

PartFacesCache::PartFacesCache() : impl_(std::make_unique<Impl>()) {}
PartFacesCache::~PartFacesCache() = default;

std::shared_ptr<const PartFaces> PartFacesCache::get(const PartSet& set, uint32_t p) {
  std::shared_ptr<const PartFaces> have;
  {
    std::lock_guard<std::mutex> lock(impl_->mutex);
    if (p < impl_->entries.size()) have = impl_->entries[p];
  }
  if (have && have->matches(set, p)) return have;
  auto fresh = std::make_shared<const PartFaces>(set, p);
  std::lock_guard<std::mutex> lock(impl_->mutex);
  if (impl_->entries.size() <= p) impl_->entries.resize(p + 1);
  impl_->entries[p] = fresh;
  return fresh;
}

std::vector<std::shared_ptr<const PartFaces>> PartFacesCache::prepare(
    const PartSet& set, const std::vector<uint32_t>& parts) {
  std::vector<std::shared_ptr<const PartFaces>> out(parts.size());
  tbb::parallel_for(size_t{0}, parts.size(), [&](size_t i) {
    if (parts[i] < set.parts.size()) out[i] = get(set, parts[i]);
  });
  return out;
}

PartScene::PartScene(const PartSet& set, const std::vector<uint32_t>& parts, PartFacesCache* cache)
    : impl_(std::make_unique<Impl>()) {
  impl_->by_part.assign(set.parts.size(), nullptr);
  std::vector<uint32_t> wanted;
  for (uint32_t p : parts)
    if (p < set.parts.size() && std::find(wanted.begin(), wanted.end(), p) == wanted.end())
      wanted.push_back(p);
  PartFacesCache own;
  PartFacesCache& from = cache ? *cache : own;
  const auto entries = from.prepare(set, wanted);
  for (size_t i = 0; i < wanted.size(); ++i) {
    impl_->by_part[wanted[i]] = entries[i];
  }
}
PartScene::~PartScene() = default;

}  // namespace volseg::extract
