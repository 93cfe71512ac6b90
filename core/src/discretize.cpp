// Stage 1 (paper §3.1): TetGen tetrahedralization, label transfer to the
// boundary tets, and the split of boundary tets with differently labelled
// faces (Fig. 4).
#include "volseg/discretize.h"

#include <tbb/blocked_range.h>
#include <tbb/parallel_reduce.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <functional>
#include <string>
#include <unordered_map>
#include <utility>

#include "detail/first_where.h"
#include "detail/huge_pages.h"
#include "detail/tetgen_runner.h"
#include "tet_edit/multilabel_split.h"
#include "tetrahedralize/tetgen_attempts.h"

namespace volseg {
namespace {

using Clock = std::chrono::steady_clock;
using Tet = std::array<uint32_t, 4>;
static_assert(sizeof(Tet) == 4 * sizeof(int32_t), "TetGen's tets are copied as they are");

double seconds_since(Clock::time_point t0) {
  return std::chrono::duration<double>(Clock::now() - t0).count();
}

Status check_input(const TriMesh& s) {
  if (s.triangles.empty()) return make_error(ErrorCode::kNoFaces, "the surface has no triangles");
  if (s.face_labels.size() != s.triangles.size())
    return make_error(ErrorCode::kInvalidOption,
                      std::to_string(s.face_labels.size()) + " face labels for " +
                          std::to_string(s.triangles.size()) + " triangles");
  if (s.triangles.size() >= 0x7fffffffu || s.positions.size() >= 0x7fffffffu)
    return make_error(ErrorCode::kTooLarge, "too many triangles or vertices for TetGen");
  for (size_t f = 0; f < s.triangles.size(); ++f)
    for (uint32_t v : s.triangles[f])
      if (v >= s.positions.size())
        return make_error(ErrorCode::kIndexOutOfRange,
                          "face " + std::to_string(f) + " refers to vertex " + std::to_string(v) +
                              " of " + std::to_string(s.positions.size()));
  for (size_t v = 0; v < s.positions.size(); ++v)
    for (double c : s.positions[v])
      if (!std::isfinite(c))
        return make_error(ErrorCode::kNonFiniteVertex,
                          "vertex " + std::to_string(v) + " has a non-finite coordinate");
  return {};
}

Status check_options(const DiscretizeOptions& o) {
  if (!(o.radius_edge_ratio >= kMinRadiusEdgeRatio) || !std::isfinite(o.radius_edge_ratio))
    return make_error(ErrorCode::kInvalidOption, "radius_edge_ratio must be >= 1.1, got " +
                                                     std::to_string(o.radius_edge_ratio));
  if (!(o.max_edge_mm >= 0) || !std::isfinite(o.max_edge_mm))
    return make_error(ErrorCode::kInvalidOption,
                      "max_edge_mm must be >= 0, got " + std::to_string(o.max_edge_mm));
  if (o.max_edge_mm == 0 && o.target_tets == 0)
    return make_error(ErrorCode::kInvalidOption, "target_tets must be > 0 when max_edge_mm is 0");
  if (std::isnan(o.timeout_s)) return make_error(ErrorCode::kInvalidOption, "timeout_s is NaN");
  return {};
}

double det3(const Vec3& a, const Vec3& b, const Vec3& c, const Vec3& d) {
  double ux = b[0] - a[0], uy = b[1] - a[1], uz = b[2] - a[2];
  double vx = c[0] - a[0], vy = c[1] - a[1], vz = c[2] - a[2];
  double wx = d[0] - a[0], wy = d[1] - a[1], wz = d[2] - a[2];
  return ux * (vy * wz - vz * wy) - uy * (vx * wz - vz * wx) + uz * (vx * wy - vy * wx);
}

// Vertex -> incident tets, compressed rows.
struct Incidence {
  std::vector<uint32_t> offset;  // #V+1
  std::vector<uint32_t> tets;
};

Incidence build_incidence(size_t num_vertices, const std::vector<Tet>& tets) {
  Incidence inc;
  inc.offset.assign(num_vertices + 1, 0);
  for (const Tet& t : tets)
    for (uint32_t v : t) ++inc.offset[v + 1];
  for (size_t v = 0; v < num_vertices; ++v) inc.offset[v + 1] += inc.offset[v];
  inc.tets.resize(inc.offset.back());
  std::vector<uint32_t> fill(inc.offset.begin(), inc.offset.end() - 1);
  for (uint32_t t = 0; t < tets.size(); ++t)
    for (uint32_t v : tets[t]) inc.tets[fill[v]++] = t;
  return inc;
}

int local_index(const Tet& t, uint32_t v) {
  for (int i = 0; i < 4; ++i)
    if (t[i] == v) return i;
  return -1;
}

// Sets tet t's four neighbours and the matching back pointers from the
// incidence (which must describe the current tets).
void link_tet(uint32_t t, const std::vector<Tet>& tets, const Incidence& inc,
              std::vector<std::array<int32_t, 4>>& nb) {
  for (int f = 0; f < 4; ++f) {
    uint32_t a = tets[t][kTetFace[f][0]], b = tets[t][kTetFace[f][1]], c = tets[t][kTetFace[f][2]];
    nb[t][f] = -1;
    for (uint32_t k = inc.offset[a]; k < inc.offset[a + 1]; ++k) {
      uint32_t u = inc.tets[k];
      if (u == t) continue;
      const Tet& tu = tets[u];
      int ib = local_index(tu, b), ic = local_index(tu, c);
      if (ib < 0 || ic < 0) continue;
      int ia = local_index(tu, a);
      nb[t][f] = static_cast<int32_t>(u);
      nb[u][6 - ia - ib - ic] = static_cast<int32_t>(t);  // the corner not on the face
      break;
    }
  }
}

// TetGen's neighbour list, if it matches "neighbour i is across the face
// opposite corner i" and is symmetric; otherwise false.
// Each face reads its neighbour's entries at a random place (a cache miss
// each, most of the check's time at 1M tets), so they are prefetched
// kPrefetchAhead tets before they are needed.
bool neighbors_consistent(const std::vector<Tet>& tets,
                          const std::vector<std::array<int32_t, 4>>& nb) {
  const int32_t n = static_cast<int32_t>(tets.size());
  constexpr size_t kPrefetchAhead = 16;
  auto bad = [&](size_t ti) {
    if (ti + kPrefetchAhead < tets.size())
      for (int32_t u : nb[ti + kPrefetchAhead])
        if (u >= 0 && u < n) __builtin_prefetch(&nb[u]), __builtin_prefetch(&tets[u]);
    const int32_t t = static_cast<int32_t>(ti);
    for (int f = 0; f < 4; ++f) {
      int32_t u = nb[t][f];
      if (u == -1) continue;
      if (u < 0 || u >= n || u == t) return true;
      int back = -1;
      for (int g = 0; g < 4; ++g)
        if (nb[u][g] == t) back = g;
      if (back < 0) return true;
      for (int k = 0; k < 3; ++k)
        if (local_index(tets[u], tets[t][kTetFace[f][k]]) < 0) return true;
    }
    return false;
  };
  return detail::first_where(tets.size(), bad) == tets.size();
}

struct FaceKey {
  uint32_t a, b, c;
  bool operator==(const FaceKey&) const = default;
};
struct FaceKeyHash {
  size_t operator()(const FaceKey& k) const {
    uint64_t h = (static_cast<uint64_t>(k.a) * 0x9E3779B97F4A7C15ull) ^
                 (static_cast<uint64_t>(k.b) * 0xC2B2AE3D27D4EB4Full) ^
                 (static_cast<uint64_t>(k.c) * 0x165667B19E3779F9ull);
    return static_cast<size_t>(h ^ (h >> 29));
  }
};
FaceKey sorted_key(uint32_t a, uint32_t b, uint32_t c) {
  if (a > b) std::swap(a, b);
  if (b > c) std::swap(b, c);
  if (a > b) std::swap(a, b);
  return {a, b, c};
}

Error failed(std::string message) {
  return make_error(ErrorCode::kTetrahedralizationFailed, std::move(message));
}

// TetGen's points, the input vertices first and unchanged (-J keeps unused ones).
Status take_points(const TriMesh& surface, detail::TetgenOutput& raw, TetMesh& mesh) {
  const size_t nv = raw.points.size() / 3, nt = raw.tets.size() / 4;
  const size_t nin = surface.positions.size();
  // Room for the tets and vertices later stages add (the multi-label split,
  // stage 4's carvings and cuts), so that their growth does not copy the
  // arrays; reserving only takes address space until it is used. Huge pages
  // (huge_pages.h): filling these arrays is otherwise mostly page faults.
  detail::reserve_huge(mesh.positions, nv + nv / 4);
  detail::reserve_huge(mesh.tets, nt + nt / 4);
  detail::reserve_huge(mesh.neighbors, nt + nt / 4);
  detail::reserve_huge(mesh.tet_labels, nt + nt / 4);
  mesh.positions.resize(nv);
  for (size_t v = 0; v < nv; ++v)
    mesh.positions[v] = {raw.points[3 * v], raw.points[3 * v + 1], raw.points[3 * v + 2]};
  raw.points = {};
  for (size_t v = 0; v < nin; ++v)
    if (mesh.positions[v] != surface.positions[v])
      return failed("TetGen moved input vertex " + std::to_string(v));
  return {};
}

// TetGen's tets, each corner checked to be a vertex.
Status take_tets(detail::TetgenOutput& raw, TetMesh& mesh) {
  const size_t nv = mesh.positions.size(), nt = raw.tets.size() / 4;
  auto out_of_range = [&](size_t t) {
    for (int k = 0; k < 4; ++k)
      if (raw.tets[4 * t + k] < 0 || static_cast<size_t>(raw.tets[4 * t + k]) >= nv) return true;
    return false;
  };
  if (const size_t t = detail::first_where(nt, out_of_range); t < nt) {
    int k = 0;
    while (raw.tets[4 * t + k] >= 0 && static_cast<size_t>(raw.tets[4 * t + k]) < nv) ++k;
    return make_error(ErrorCode::kInternal, "TetGen tet " + std::to_string(t) +
                                                " refers to vertex " +
                                                std::to_string(raw.tets[4 * t + k]));
  }
  mesh.tets.resize(nt);
  std::memcpy(mesh.tets.data(), raw.tets.data(), nt * sizeof(Tet));  // int32 in range = uint32
  raw.tets = {};
  return {};
}

// TetGen silently merges duplicated points; a surface vertex no tet uses
// was merged away, and the boundary would no longer match the input's.
Status check_none_merged(const TriMesh& surface, const TetMesh& mesh) {
  const size_t nin = surface.positions.size();
  std::vector<char> used(nin, 0);
  for (const Tet& t : mesh.tets)
    for (uint32_t v : t)
      if (v < nin) used[v] = 1;
  size_t merged = 0, first = 0;
  for (const Tri& tri : surface.triangles)
    for (uint32_t v : tri)
      if (!used[v]) {
        if (merged++ == 0) first = v;
        used[v] = 1;  // count each vertex once
      }
  if (merged > 0)
    return failed(std::to_string(merged) + " surface vertices are in no tet (first: vertex " +
                  std::to_string(first) + "): duplicated vertices merged by TetGen?");
  return {};
}

// TetGen orients all tets alike; find which way by the total signed volume
// (a per-tet sign test could flip a sliver against its neighbours). Returns
// whether the tets were flipped and the total (6 x volume, positive).
std::pair<bool, double> orient_positive(TetMesh& mesh) {
  double total = 0;
  for (const Tet& t : mesh.tets)
    total += det3(mesh.positions[t[0]], mesh.positions[t[1]], mesh.positions[t[2]],
                  mesh.positions[t[3]]);
  const bool flip = total < 0;
  if (flip)
    for (Tet& t : mesh.tets) std::swap(t[2], t[3]);
  return {flip, total};
}

// TetGen's neighbours when they are there and consistent, else our own.
void take_neighbors(detail::TetgenOutput& raw, bool flipped, TetMesh& mesh) {
  const size_t nt = mesh.tets.size();
  bool have_nb = raw.neighbors.size() == 4 * nt;
  if (have_nb) {
    mesh.neighbors.resize(nt);
    std::memcpy(mesh.neighbors.data(), raw.neighbors.data(), nt * sizeof(mesh.neighbors[0]));
    if (flipped)
      for (auto& nbt : mesh.neighbors) std::swap(nbt[2], nbt[3]);
    have_nb = neighbors_consistent(mesh.tets, mesh.neighbors);
  }
  raw.neighbors = {};
  if (!have_nb) {
    Incidence inc = build_incidence(mesh.positions.size(), mesh.tets);
    mesh.neighbors.assign(nt, {-1, -1, -1, -1});
    for (uint32_t t = 0; t < nt; ++t) link_tet(t, mesh.tets, inc, mesh.neighbors);
  }
}

// TetGen's Steiner points on segments are rounded, so a few tets are flat
// to rounding (volume ~1e-16 of the mean: positive by TetGen's exact
// predicates, of either sign in floating point). Later stages must cope.
void warn_flat(const TetMesh& mesh, double total, Context& ctx) {
  const size_t nt = mesh.tets.size();
  const double flat_below = 1e-10 * std::abs(total) / 6 / static_cast<double>(nt);
  auto is_flat = [&](size_t t) { return tet_volume(mesh, t) < flat_below; };
  const size_t first_flat = detail::first_where(nt, is_flat);
  const size_t flat = first_flat == nt
                          ? 0
                          : tbb::parallel_reduce(
                                tbb::blocked_range<size_t>(first_flat, nt, 16384), size_t{0},
                                [&](const tbb::blocked_range<size_t>& r, size_t c) {
                                  for (size_t t = r.begin(); t < r.end(); ++t) c += is_flat(t);
                                  return c;
                                },
                                std::plus<size_t>());
  if (flat > 0)
    ctx.warn("discretize: TetGen made " + std::to_string(flat) +
             " tets that are flat to rounding (first: tet " + std::to_string(first_flat) + ")");
}

// Boundary faces: every tet face without a neighbour is one of TetGen's
// boundary faces, whose marker is the input face index + 1.
Status attach_boundary(const TriMesh& surface, const detail::TetgenOutput& raw, TetMesh& mesh) {
  const size_t nb = raw.faces.size() / 3;
  if (raw.face_markers.size() != nb) return failed("TetGen returned no boundary face markers");
  std::unordered_map<FaceKey, uint32_t, FaceKeyHash> marker;
  marker.reserve(nb * 2);
  for (size_t i = 0; i < nb; ++i) {
    int32_t m = raw.face_markers[i];
    if (m < 1 || static_cast<size_t>(m) > surface.triangles.size())
      return failed("TetGen boundary face " + std::to_string(i) + " has marker " +
                    std::to_string(m) + ", not an input face");
    marker[sorted_key(static_cast<uint32_t>(raw.faces[3 * i]),
                      static_cast<uint32_t>(raw.faces[3 * i + 1]),
                      static_cast<uint32_t>(raw.faces[3 * i + 2]))] = static_cast<uint32_t>(m - 1);
  }
  for (uint32_t t = 0; t < mesh.tets.size(); ++t)
    for (int f = 0; f < 4; ++f) {
      if (mesh.neighbors[t][f] != -1) continue;
      const Tet& tt = mesh.tets[t];
      auto it = marker.find(sorted_key(tt[kTetFace[f][0]], tt[kTetFace[f][1]], tt[kTetFace[f][2]]));
      if (it == marker.end())
        return failed("face " + std::to_string(f) + " of tet " + std::to_string(t) +
                      " is on the outside but lies on no input face");
      mesh.boundary.push_back(
          {t, static_cast<uint8_t>(f), it->second, surface.face_labels[it->second]});
    }
  if (mesh.boundary.size() != nb)
    return failed(std::to_string(mesh.boundary.size()) + " open tet faces but " +
                  std::to_string(nb) + " TetGen boundary faces");
  return {};
}

// TetGen's flat output -> TetMesh with positive tets, neighbours and boundary.
Result<TetMesh> to_tet_mesh(const TriMesh& surface, detail::TetgenOutput&& raw, Context& ctx) {
  const size_t nv = raw.points.size() / 3, nt = raw.tets.size() / 4;
  const size_t nin = surface.positions.size();
  if (nt == 0) return failed("TetGen produced no tetrahedra (does the surface enclose a volume?)");
  if (nv < nin)
    return failed("TetGen returned " + std::to_string(nv) + " vertices for " + std::to_string(nin) +
                  " input vertices");
  TetMesh mesh;
  if (Status s = take_points(surface, raw, mesh); !s.ok()) return s.error();
  if (Status s = take_tets(raw, mesh); !s.ok()) return s.error();
  if (Status c = ctx.check(); !c.ok()) return c.error();
  if (Status s = check_none_merged(surface, mesh); !s.ok()) return s.error();
  const auto [flipped, total] = orient_positive(mesh);
  take_neighbors(raw, flipped, mesh);
  warn_flat(mesh, total, ctx);
  if (Status s = attach_boundary(surface, raw, mesh); !s.ok()) return s.error();
  mesh.tet_labels.assign(nt, kNoLabel);
  return mesh;
}

Result<TetMesh> tetrahedralize_surface(const TriMesh& surface, const DiscretizeOptions& options,
                                       Context& ctx, DiscretizeStats& stats) {
  if (Status s = check_options(options); !s.ok()) return s.error();
  if (Status s = check_input(surface); !s.ok()) return s.error();
  if (Status c = ctx.check(); !c.ok()) return c.error();

  const double volume = signed_volume(surface);
  const double diag = bounding_box(surface.positions).diagonal();
  if (!(volume > 1e-12 * diag * diag * diag))
    return failed("the surface encloses no volume (" + std::to_string(volume) +
                  " mm^3): is it closed and outward oriented?");
  auto raw = tetra::run_tetgen_planned(surface, options, ctx, stats);
  if (!raw.ok()) return raw.error();
  stats.tetgen_seconds = raw->seconds;
  auto mesh = to_tet_mesh(surface, std::move(raw.value()), ctx);
  if (!mesh.ok()) return mesh;
  stats.tetgen_tets = mesh->num_tets();
  return mesh;
}

}  // namespace

Result<TetMesh> run_tetgen(const TriMesh& surface, const DiscretizeOptions& options, Context& ctx,
                           DiscretizeStats* stats_out) {
  DiscretizeStats stats;
  auto mesh = tetrahedralize_surface(surface, options, ctx, stats);
  if (stats_out) *stats_out = stats;
  return mesh;
}

Result<Discretization> discretize(const TriMesh& surface, const DiscretizeOptions& options,
                                  Context& ctx) {
  Discretization d;
  auto mesh = tetrahedralize_surface(surface, options, ctx, d.stats);
  if (!mesh.ok()) return mesh.error();
  d.tets = std::move(mesh.value());

  auto t1 = Clock::now();
  auto split = tet_edit::split_multilabel(d.tets, surface.face_labels, ctx);
  if (!split.ok()) return split.error();
  d.stats.split_tets = d.tets.num_tets() - d.stats.tetgen_tets;
  d.stats.split_seconds = seconds_since(t1);

  // §3.1: each boundary tet takes its (now unique) face label.
  d.tets.tet_labels.assign(d.tets.num_tets(), kNoLabel);
  for (const BoundaryFace& b : d.tets.boundary) d.tets.tet_labels[b.tet] = b.label;
  return d;
}

}  // namespace volseg
