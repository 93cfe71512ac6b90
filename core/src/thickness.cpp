#include "volseg/thickness.h"

#include <CGAL/AABB_traits.h>
#include <CGAL/AABB_tree.h>
#include <CGAL/AABB_triangle_primitive.h>
#include <CGAL/Exact_predicates_inexact_constructions_kernel.h>
#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>
#include <tbb/parallel_invoke.h>

#include <algorithm>
#include <cmath>
#include <exception>
#include <iterator>
#include <limits>
#include <mutex>
#include <optional>
#include <queue>
#include <string>

#include "detail/vec3_ops.h"

namespace volseg {
namespace {

using K = CGAL::Exact_predicates_inexact_constructions_kernel;
using Triangles = std::vector<K::Triangle_3>;
using Primitive = CGAL::AABB_triangle_primitive<K, Triangles::const_iterator>;
using Tree = CGAL::AABB_tree<CGAL::AABB_traits<K, Primitive>>;

constexpr double kInf = std::numeric_limits<double>::infinity();

Vec3 lerp(const Vec3& a, const Vec3& b, double t) {
  return {a[0] + t * (b[0] - a[0]), a[1] + t * (b[1] - a[1]), a[2] + t * (b[2] - a[2])};
}

// Distance at C from a planar wavefront known at A and B (the fast-marching
// update on a triangle). +inf when the front's characteristic through C does
// not cross the edge AB (then only edge updates apply).
double planar_update(const Vec3& a, double ta, const Vec3& b, double tb, const Vec3& c) {
  const Vec3 e = sub(b, a);
  const double l = norm(e);
  if (!(l > 0)) return kInf;
  const Vec3 ac = sub(c, a);
  const double cx = dot(ac, e) / l;
  const double cy2 = dot(ac, ac) - cx * cx;
  if (!(cy2 > 1e-24 * l * l)) return kInf;
  const double cy = std::sqrt(cy2);
  const double nx = (tb - ta) / l;  // front direction along AB
  if (std::fabs(nx) >= 1) return kInf;
  const double ny = std::sqrt(1 - nx * nx);
  const double foot = cx - nx * cy / ny;  // where the characteristic through C meets AB
  if (foot < 0 || foot > l) return kInf;
  return ta + nx * cx + ny * cy;
}

// Geodesic distance on the outer faces from the loop vertices.
std::vector<double> loop_distance(const Part& part, const std::vector<uint32_t>& outer,
                                  const std::vector<uint8_t>& is_loop) {
  const auto& P = part.mesh.positions;
  const auto& T = part.mesh.triangles;
  const size_t n = P.size();
  std::vector<uint32_t> off(n + 1, 0), vf;
  for (uint32_t f : outer)
    for (uint32_t v : T[f]) off[v + 1]++;
  for (size_t v = 0; v < n; ++v) off[v + 1] += off[v];
  vf.resize(off[n]);
  std::vector<uint32_t> fill(off.begin(), off.end() - 1);
  for (uint32_t f : outer)
    for (uint32_t v : T[f]) vf[fill[v]++] = f;

  std::vector<double> d(n, kInf);
  std::vector<uint8_t> done(n, 0);
  using QE = std::pair<double, uint32_t>;
  std::priority_queue<QE, std::vector<QE>, std::greater<>> q;
  for (uint32_t v = 0; v < n; ++v)
    if (is_loop[v]) d[v] = 0, q.emplace(0.0, v);
  auto relax = [&](uint32_t v, double nd) {
    if (!done[v] && nd < d[v]) d[v] = nd, q.emplace(nd, v);
  };
  while (!q.empty()) {
    auto [dv, v] = q.top();
    q.pop();
    if (done[v] || dv > d[v]) continue;
    done[v] = 1;
    for (uint32_t k = off[v]; k < off[v + 1]; ++k) {
      const Tri& t = T[vf[k]];
      int i = 0;
      while (t[i] != v) ++i;
      const uint32_t a = t[(i + 1) % 3], b = t[(i + 2) % 3];
      relax(a, d[v] + norm(sub(P[a], P[v])));
      relax(b, d[v] + norm(sub(P[b], P[v])));
      if (done[a]) relax(b, planar_update(P[v], d[v], P[a], d[a], P[b]));
      if (done[b]) relax(a, planar_update(P[v], d[v], P[b], d[b], P[a]));
    }
  }
  return d;
}

// A triangle surface for ray queries: the faces `keep` admits, skipping
// degenerate ones; index maps a face to its tree triangle (-1: not in it).
struct SurfaceTree {
  Triangles tris;
  std::vector<int64_t> index;
  std::vector<Vec3> unit_normal;  // per tree triangle
  Tree tree;

  template <class Keep>
  SurfaceTree(const std::vector<Vec3>& P, const std::vector<Tri>& T, Keep keep) : index(T.size(), -1) {
    for (size_t f = 0; f < T.size(); ++f) {
      if (!keep(f)) continue;
      const Vec3 &a = P[T[f][0]], &b = P[T[f][1]], &c = P[T[f][2]];
      K::Triangle_3 tri(K::Point_3(a[0], a[1], a[2]), K::Point_3(b[0], b[1], b[2]),
                        K::Point_3(c[0], c[1], c[2]));
      if (tri.is_degenerate()) continue;
      index[f] = static_cast<int64_t>(tris.size());
      tris.push_back(tri);
      const Vec3 nf = cross(sub(b, a), sub(c, a));
      const double l = norm(nf);
      unit_normal.push_back({nf[0] / l, nf[1] / l, nf[2] / l});
    }
    tree.insert(tris.begin(), tris.end());
    tree.build();
  }

  // Distance from `from` along the unit direction `dir` to the nearest face
  // the ray crosses, the ray started `eps` inside (and that added back);
  // face `self` and faces parallel to the ray (grazed, as on a convex crease)
  // are ignored. +inf when it crosses none.
  double crossing(const Vec3& from, const Vec3& dir, int64_t self, double eps) const {
    const K::Point_3 p(from[0] + eps * dir[0], from[1] + eps * dir[1], from[2] + eps * dir[2]);
    const K::Ray_3 ray(p, K::Vector_3(dir[0], dir[1], dir[2]));
    const auto skip = [&](Triangles::const_iterator it) {
      const int64_t id = it - tris.cbegin();
      return id == self || std::fabs(dot(unit_normal[id], dir)) < 1e-9;
    };
    const auto hit = tree.first_intersection(ray, skip);  // the nearest crossing only
    if (!hit) return kInf;
    const K::Point_3* q = boost::get<K::Point_3>(&hit->first);
    return q ? eps + std::sqrt(CGAL::squared_distance(p, *q)) : kInf;
  }
};

Status check_options(const ThicknessOptions& o) {
  if (!std::isfinite(o.spacing_mm) || o.spacing_mm <= 0)
    return make_error(ErrorCode::kInvalidOption, "thickness: spacing_mm must be > 0");
  if (o.contours < 1 || o.contours > 100000)
    return make_error(ErrorCode::kInvalidOption, "thickness: contours must be in [1, 100000]");
  if (!std::isfinite(o.min_thickness_mm) || o.min_thickness_mm < 0)
    return make_error(ErrorCode::kInvalidOption, "thickness: min_thickness_mm must be >= 0");
  return {};
}

Result<ThicknessStats> measure_part(const Part& part, const ThicknessOptions& o, Context& ctx) {
  ThicknessStats st;
  st.part = part.index;
  const auto& P = part.mesh.positions;
  const auto& T = part.mesh.triangles;
  const std::string where = "thickness: part " + std::to_string(part.index);
  if (part.face_neighbor.size() != T.size())
    return make_error(ErrorCode::kInvalidOption, where + ": face_neighbor has " +
                                                     std::to_string(part.face_neighbor.size()) +
                                                     " entries for " + std::to_string(T.size()) + " faces");
  for (size_t f = 0; f < T.size(); ++f)
    for (uint32_t v : T[f])
      if (v >= P.size())
        return make_error(ErrorCode::kInvalidOption,
                          where + ": face " + std::to_string(f) + " refers to vertex " + std::to_string(v));

  std::vector<uint32_t> outer;
  std::vector<uint8_t> on_outer(P.size(), 0), on_inner(P.size(), 0);
  for (uint32_t f = 0; f < T.size(); ++f) {
    const bool is_outer = part.face_neighbor[f] < 0;
    if (is_outer) outer.push_back(f);
    for (uint32_t v : T[f]) (is_outer ? on_outer : on_inner)[v] = 1;
  }
  std::vector<uint8_t> is_loop(P.size(), 0);
  bool any_loop = false;
  for (size_t v = 0; v < P.size(); ++v) any_loop |= (is_loop[v] = on_outer[v] && on_inner[v]);
  if (outer.empty() || !any_loop) return st;
  const std::vector<double> d = loop_distance(part, outer, is_loop);
  if (Status s = ctx.check(); !s.ok()) return s.error();

  // Contour samples: midpoint of the level-set segment in each crossed face.
  for (uint32_t k = 1; k <= o.contours; ++k) {
    const double level = k * o.spacing_mm;
    for (uint32_t f : outer) {
      const Tri& t = T[f];
      if (!std::isfinite(d[t[0]]) || !std::isfinite(d[t[1]]) || !std::isfinite(d[t[2]])) continue;
      Vec3 ends[2];
      int found = 0;
      for (int e = 0; e < 3 && found < 2; ++e) {
        const uint32_t i = t[e], j = t[(e + 1) % 3];
        if ((d[i] < level) == (d[j] < level)) continue;
        ends[found++] = lerp(P[i], P[j], (level - d[i]) / (d[j] - d[i]));
      }
      if (found != 2) continue;
      const Vec3 nrm = cross(sub(P[t[1]], P[t[0]]), sub(P[t[2]], P[t[0]]));
      const double nl = norm(nrm);
      if (!(nl > 0)) continue;
      ThicknessSample s;
      s.position = lerp(ends[0], ends[1], 0.5);
      s.inward = {-nrm[0] / nl, -nrm[1] / nl, -nrm[2] / nl};
      s.face = f;
      s.contour = k;
      s.distance_mm = level;
      st.samples.push_back(s);
    }
  }
  if (st.samples.empty()) return st;

  // Rays along the inward normal against the part's own surface.
  const SurfaceTree own(P, T, [](size_t) { return true; });
  // A contour through mesh vertices puts samples on edges: started exactly
  // there the ray would hit the neighbouring face at its origin. Start it a
  // hair inside and add that back.
  const double eps = 1e-7 * bounding_box(P).diagonal();
  tbb::parallel_for(size_t(0), st.samples.size(), [&](size_t i) {
    ThicknessSample& s = st.samples[i];
    s.thickness_mm = own.crossing(s.position, s.inward, own.index[s.face], eps);
  });
  if (Status s = ctx.check(); !s.ok()) return s.error();

  std::vector<double> hits;
  for (const ThicknessSample& s : st.samples) {
    if (std::isfinite(s.thickness_mm)) hits.push_back(s.thickness_mm);
    else st.misses++;
  }
  if (hits.empty()) return st;
  std::sort(hits.begin(), hits.end());
  const size_t m = hits.size();
  st.min_mm = hits.front();
  st.median_mm = m % 2 ? hits[m / 2] : 0.5 * (hits[m / 2 - 1] + hits[m / 2]);
  const size_t ok = static_cast<size_t>(hits.end() - std::lower_bound(hits.begin(), hits.end(), o.min_thickness_mm));
  st.fraction_ok = static_cast<double>(ok) / m;
  return st;
}

}  // namespace

Result<ThicknessStats> part_thickness(const Part& part, const ThicknessOptions& options, Context& ctx) {
  if (Status s = check_options(options); !s.ok()) return s.error();
  try {
    return measure_part(part, options, ctx);
  } catch (const std::exception& e) {
    return make_error(ErrorCode::kInternal, std::string("thickness: CGAL failed: ") + e.what());
  } catch (...) {
    return make_error(ErrorCode::kInternal, "thickness: CGAL failed");
  }
}

namespace {

// The input surface (every part's outer faces, global positions) for the
// samples' second rays; first[p] is part p's first face in it. Built beside
// the parts' own measures, before they have checked their meshes: a part
// whose faces, neighbours or global ids do not fit leaves it unbuilt, and
// `malformed` names it.
struct InputSurface {
  std::vector<size_t> first;
  std::vector<uint8_t> outer;
  std::optional<SurfaceTree> tree;
  std::string malformed;

  explicit InputSurface(const PartSet& parts) : first(parts.parts.size() + 1, 0) {
    std::vector<Tri> T;
    for (size_t p = 0; p < parts.parts.size(); ++p) {
      const Part& part = parts.parts[p];
      bool fits = part.face_neighbor.size() == part.mesh.triangles.size();
      for (const Tri& t : part.mesh.triangles)
        for (uint32_t v : t)
          fits = fits && v < part.global_vertex.size() &&
                 part.global_vertex[v] < parts.positions.size();
      if (!fits) {
        malformed = "thickness: part " + std::to_string(part.index) +
                    "'s faces, neighbours or global ids do not fit";
        return;
      }
      for (size_t f = 0; f < part.mesh.triangles.size(); ++f) {
        const Tri& t = part.mesh.triangles[f];
        T.push_back({part.global_vertex[t[0]], part.global_vertex[t[1]], part.global_vertex[t[2]]});
        outer.push_back(part.face_neighbor[f] < 0);
      }
      first[p + 1] = T.size();
    }
    tree.emplace(parts.positions, T, [&](size_t f) { return outer[f] != 0; });
  }
};

// Each sample's ray against the input surface: where the input itself is
// thinner than the minimum no partition can give the wall more, and the
// sample counts as thin_input.
void measure_input_thickness(const PartSet& parts, const InputSurface& in, double min_thickness_mm,
                             std::vector<ThicknessStats>& stats) {
  const SurfaceTree& input = *in.tree;
  const double eps = 1e-7 * bounding_box(parts.positions).diagonal();
  for (size_t p = 0; p < stats.size(); ++p) {
    ThicknessStats& st = stats[p];
    tbb::parallel_for(size_t(0), st.samples.size(), [&](size_t i) {
      ThicknessSample& s = st.samples[i];
      s.input_mm = input.crossing(s.position, s.inward, input.index[in.first[p] + s.face], eps);
    });
    size_t attainable = 0, ok = 0;
    for (const ThicknessSample& s : st.samples) {
      if (!std::isfinite(s.thickness_mm)) continue;  // a miss, left out as in the stats
      if (s.input_mm < min_thickness_mm) {
        ++st.thin_input;
        continue;
      }
      ++attainable;
      ok += s.thickness_mm >= min_thickness_mm;
    }
    st.fraction_ok_attainable = attainable ? static_cast<double>(ok) / attainable : 1.0;
  }
}

// part_thickness of every part, side by side on the cores (each part's
// distances and tree are its own; its samples' rays are in parallel too),
// the largest parts started first. Each result lands in its part's slot:
// the same values as one part after another.
std::vector<std::optional<Result<ThicknessStats>>> thickness_of_parts(
    const PartSet& parts, const ThicknessOptions& options, Context& ctx) {
  const size_t n = parts.parts.size();
  std::vector<std::optional<Result<ThicknessStats>>> per(n);
  std::vector<size_t> order(n);
  for (size_t i = 0; i < n; ++i) order[i] = i;
  std::stable_sort(order.begin(), order.end(), [&](size_t a, size_t b) {
    return parts.parts[a].mesh.triangles.size() > parts.parts[b].mesh.triangles.size();
  });
  std::mutex progress_mutex;
  size_t finished = 0;
  tbb::parallel_for(tbb::blocked_range<size_t>(0, n, 1), [&](const tbb::blocked_range<size_t>& r) {
    for (size_t k = r.begin(); k != r.end(); ++k) {
      const size_t i = order[k];
      if (Status s = ctx.check(); !s.ok()) {
        per[i].emplace(s.error());
        continue;
      }
      per[i].emplace(part_thickness(parts.parts[i], options, ctx));
      std::lock_guard<std::mutex> lock(progress_mutex);
      ctx.progress("thickness", static_cast<double>(++finished) / n);
    }
  });
  return per;
}

}  // namespace

Result<std::vector<ThicknessStats>> measure_thickness(const PartSet& parts, const ThicknessOptions& options,
                                                      Context& ctx) {
  // The parts, and beside them the input surface's tree (which reads only
  // the set); a failure of either is reported as one part after another
  // and then the input surface would.
  std::vector<std::optional<Result<ThicknessStats>>> per;
  std::optional<InputSurface> input;
  std::string input_error;
  tbb::parallel_invoke([&] { per = thickness_of_parts(parts, options, ctx); },
                       [&] {
                         try {
                           input.emplace(parts);
                         } catch (const std::exception& e) {
                           input_error = std::string("thickness: CGAL failed: ") + e.what();
                         }
                       });
  std::vector<ThicknessStats> out;
  out.reserve(per.size());
  for (auto& r : per) {
    if (!r->ok()) return r->error();
    out.push_back(std::move(r->value()));
  }
  if (!input_error.empty()) return make_error(ErrorCode::kInternal, input_error);
  if (!input->malformed.empty()) return make_error(ErrorCode::kInvalidOption, input->malformed);
  try {
    measure_input_thickness(parts, *input, options.min_thickness_mm, out);
  } catch (const std::exception& e) {
    return make_error(ErrorCode::kInternal, std::string("thickness: CGAL failed: ") + e.what());
  }
  if (Status s = ctx.check(); !s.ok()) return s.error();
  return out;
}

}  // namespace volseg
