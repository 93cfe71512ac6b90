#include "extract/carve_cone.h"

#include <algorithm>
#include <cmath>
#include <optional>

#include "detail/vec3_ops.h"
#include "tet_edit/convex_cut.h"

namespace volseg::extract {
namespace {

constexpr uint32_t kReached = 0xFFFFFFFEu;  // marks while flooding
constexpr uint32_t kMember = 0xFFFFFFFDu;
constexpr int kTetEdge[6][2] = {{0, 1}, {0, 2}, {0, 3}, {1, 2}, {1, 3}, {2, 3}};

// Unit vectors u, w completing d to an orthonormal frame.
std::pair<Vec3, Vec3> frame(const Vec3& d) {
  const Vec3 axis = std::fabs(d[0]) < 0.6 ? Vec3{1, 0, 0} : Vec3{0, 1, 0};
  Vec3 u = cross(d, axis);
  normalize(u);
  return {u, cross(d, u)};
}

double signed_dist(const Plane& p, const Vec3& x) { return dot(p.normal, sub(x, p.anchor)); }

// Whether x lies in the tet with corners c (closed, up to a relative tolerance).
bool in_tet(const std::array<Vec3, 4>& c, const Vec3& x) {
  const double scale = std::max(1e-300, norm(sub(c[1], c[0])) + norm(sub(c[2], c[0])) + norm(sub(c[3], c[0])));
  const double tol = 1e-9 * scale * scale * scale;
  for (int f = 0; f < 4; ++f) {
    const Vec3& a = c[kTetFace[f][0]];
    const Vec3 n = cross(sub(c[kTetFace[f][1]], a), sub(c[kTetFace[f][2]], a));
    const double opp = dot(n, sub(c[f], a)), here = dot(n, sub(x, a));
    if (opp > 0 ? here < -tol : here > tol) return false;
  }
  return true;
}

// The tets of `set` (all in region `from`) that are face-connected through
// `set` to a tet of the source's region lying inside the source's tet. The
// returned tets are in region `from` again; `from` may be `region`.
std::vector<uint32_t> connected_to_source(const TetMesh& m, std::vector<uint32_t>& tet_region,
                                          const std::vector<uint32_t>& set, const CarveSource& src,
                                          uint32_t from) {
  std::vector<uint32_t> reach;
  for (uint32_t t : set) tet_region[t] = kMember;
  for (uint32_t t : set)
    for (int32_t nb : m.neighbors[t]) {
      if (nb < 0 || tet_region[static_cast<size_t>(nb)] != src.region) continue;
      Vec3 c{0, 0, 0};
      for (uint32_t v : m.tets[static_cast<size_t>(nb)]) c = add(c, scale(m.positions[v], 0.25));
      if (in_tet(src.corners, c)) {
        tet_region[t] = kReached;
        reach.push_back(t);
        break;
      }
    }
  for (size_t i = 0; i < reach.size(); ++i)
    for (int32_t nb : m.neighbors[reach[i]])
      if (nb >= 0 && tet_region[static_cast<size_t>(nb)] == kMember) {
        tet_region[static_cast<size_t>(nb)] = kReached;
        reach.push_back(static_cast<uint32_t>(nb));
      }
  for (uint32_t t : set) tet_region[t] = from;
  return reach;
}

// The tets of `region` that may meet S ⊕ K (may_meet), face-connected to the
// source. The column below S runs through the whole model, but what it meets
// beyond a gap is a collision of its own, with a source of its own; so the
// search floods out from the source's pieces instead of scanning.
template <class MayMeet>
std::vector<uint32_t> flood_under(const TetMesh& m, const std::vector<uint32_t>& tet_region,
                                  uint32_t region, const CarveSource& src, MayMeet&& may_meet,
                                  StampSet& seen) {
  std::vector<uint32_t> inside;
  seen.begin(m.tets.size());
  std::vector<uint32_t> cells{src.tet};  // the pieces of S (earlier cuts may have split it)
  seen.insert(src.tet);
  for (size_t k = 0; k < cells.size(); ++k)
    for (int32_t nb : m.neighbors[cells[k]]) {
      if (nb < 0 || seen.has(static_cast<uint32_t>(nb))) continue;
      const auto u = static_cast<uint32_t>(nb);
      Vec3 c{0, 0, 0};
      for (uint32_t v : m.tets[u]) c = add(c, scale(m.positions[v], 0.25));
      if (in_tet(src.corners, c)) {
        seen.insert(u);
        cells.push_back(u);
      }
    }
  for (uint32_t c : cells) {
    if (tet_region[c] != src.region) continue;
    for (int32_t nb : m.neighbors[c]) {
      if (nb < 0 || seen.has(static_cast<uint32_t>(nb))) continue;
      const auto u = static_cast<uint32_t>(nb);
      seen.insert(u);
      if (tet_region[u] == region && may_meet(u)) inside.push_back(u);
    }
  }
  for (size_t k = 0; k < inside.size(); ++k)
    for (int32_t nb : m.neighbors[inside[k]]) {
      if (nb < 0 || seen.has(static_cast<uint32_t>(nb))) continue;
      const auto u = static_cast<uint32_t>(nb);
      if (tet_region[u] != region) continue;
      seen.insert(u);
      if (may_meet(u)) inside.push_back(u);
    }
  return inside;
}

// A tet that may meet the interior of the facets' polyhedron: no facet has
// all four corners outside.
bool may_meet(const TetMesh& m, uint32_t t, const std::vector<Plane>& facets, double tol) {
  for (const Plane& f : facets) {
    double lo = 1e300;
    for (uint32_t v : m.tets[t]) lo = std::min(lo, signed_dist(f, m.positions[v]));
    if (!(lo < -tol)) return false;
  }
  return true;
}

}  // namespace

std::vector<Plane> minkowski_cone_facets(const std::array<Vec3, 4>& s, const Vec3& d,
                                         double sin_tilt, int generators) {
  // The cone: rays -d tilted by the half-angle towards `generators` azimuths.
  const auto [u, w] = frame(d);
  const double ct = std::sqrt(std::max(0.0, 1 - sin_tilt * sin_tilt));
  std::vector<Vec3> gens;
  for (int j = 0; j < generators; ++j) {
    const double a = 2 * 3.14159265358979323846 * j / generators;
    gens.push_back(add(scale(d, -ct), add(scale(u, sin_tilt * std::cos(a)), scale(w, sin_tilt * std::sin(a)))));
  }
  double size = 0;
  for (int i = 0; i < 4; ++i)
    for (int j = i + 1; j < 4; ++j) size = std::max(size, norm(sub(s[i], s[j])));
  const double tol = 1e-9 * std::max(size, 1e-300);
  std::vector<Plane> out;
  // A supporting plane of S ⊕ K: every corner on the inner side and every
  // generator pointing inwards (or along it).
  auto consider = [&](Vec3 n, const Vec3& at) {
    if (!normalize(n)) return;
    for (int flip = 0; flip < 2; ++flip) {
      bool ok = true;
      for (const Vec3& c : s) ok = ok && dot(n, sub(c, at)) <= tol;
      for (const Vec3& g : gens) ok = ok && dot(n, g) <= 1e-12;
      if (ok) {
        for (const Plane& p : out)
          if (dot(p.normal, n) > 1 - 1e-12 && std::fabs(dot(p.normal, sub(at, p.anchor))) <= tol)
            return;  // the same plane again
        out.push_back({at, n});
        return;
      }
      n = scale(n, -1);
    }
  };
  for (int f = 0; f < 4; ++f) {  // faces of S
    const Vec3& a = s[kTetFace[f][0]];
    consider(cross(sub(s[kTetFace[f][1]], a), sub(s[kTetFace[f][2]], a)), a);
  }
  for (const auto& e : kTetEdge)  // an edge of S swept along a generator
    for (const Vec3& g : gens) consider(cross(sub(s[e[1]], s[e[0]]), g), s[e[0]]);
  for (const Vec3& c : s)  // a corner swept over a facet of the cone
    for (int j = 0; j < generators; ++j) consider(cross(gens[j], gens[(j + 1) % generators]), c);
  // Most tets are outside the column: test the steep walls first.
  std::stable_sort(out.begin(), out.end(), [&](const Plane& a, const Plane& b) {
    return std::fabs(dot(a.normal, d)) < std::fabs(dot(b.normal, d));
  });
  return out;
}

Result<CarveResult> carve_under(TetMesh& m, std::vector<uint32_t>& tet_region, uint32_t region,
                                uint32_t scratch, const std::vector<CarveSource>& sources,
                                const Vec3& d, const CarveOptions& opt, Context& ctx,
                                CarveScratch* marks) {
  CarveResult out;
  const double tol = opt.snap_tolerance;
  const tet_edit::FeatureSize feature(tol, opt.feature_rel, opt.feature_mm);
  // Outer vertices, and those also on another region's outer face. No tet
  // with an outer face changes region here, so the flags only grow with the
  // records the cuts append (a split outer face keeps its record for the
  // piece without the new vertex and appends one for the piece with it).
  std::vector<char> on_outer, foreign;
  size_t records_seen = 0;
  auto update_outer = [&] {
    on_outer.resize(m.positions.size(), 0);
    foreign.resize(m.positions.size(), 0);
    for (; records_seen < m.boundary.size(); ++records_seen) {
      const BoundaryFace& bf = m.boundary[records_seen];
      for (int k = 0; k < 3; ++k) {
        const uint32_t v = m.tets[bf.tet][kTetFace[bf.local][k]];
        on_outer[v] = 1;
        if (tet_region[bf.tet] != region) foreign[v] = 1;
      }
    }
  };
  update_outer();
  std::optional<CarveScratch> own;
  CarveScratch& sc = marks ? *marks : own.emplace();
  BoundaryIndex& records = sc.records;  // kept up to date by the cuts
  records.reset(m);
  CutScratch& cut_scratch = sc.cut;     // the cuts' marks
  StampSet& seen = sc.seen;             // the floods' marks
  for (uint32_t si = 0; si < sources.size(); ++si) {
    const CarveSource& src = sources[si];
    if (Status s = ctx.check(); !s) return s.error();
    if (opt.max_new_tets > 0 && opt.new_tets_before + out.new_tets > opt.max_new_tets) {
      // Cuts through the same loop edges make fans of slivers whose cost
      // grows with every further cut: give the part up to the splits instead.
      out.over_budget = true;
      break;
    }
    const std::vector<Plane> facets = minkowski_cone_facets(src.corners, d, opt.sin_tilt, opt.generators);
    if (facets.empty() || src.tet >= m.tets.size()) continue;
    auto meets = [&](uint32_t t) { return may_meet(m, t, facets, tol); };
    std::vector<uint32_t> inside = flood_under(m, tet_region, region, src, meets, seen);
    if (inside.empty()) {
      ++out.sources_empty;
      continue;
    }
    for (uint32_t t : inside) tet_region[t] = scratch;
    // Clip by one facet after the other; what falls outside goes back.
    auto clipped = tet_edit::cut_to_convex(m, tet_region, scratch, region, std::move(inside), facets,
                                           feature, ctx, records, cut_scratch);
    if (!clipped.ok()) return clipped.error();
    out.cuts += clipped->cuts;
    out.new_tets += clipped->new_tets;
    inside = std::move(clipped->inside);
    if (inside.empty()) {
      ++out.sources_empty;
      continue;
    }
    // Again after the cuts: a sliver of the cone's tilt that meets the
    // source at an edge at most would pinch both parts there.
    {
      std::vector<uint32_t> reach = connected_to_source(m, tet_region, inside, src, scratch);
      for (uint32_t t : inside) tet_region[t] = region;
      for (uint32_t t : reach) tet_region[t] = scratch;
      inside = std::move(reach);
      if (inside.empty()) {
        ++out.sources_empty;
        continue;
      }
    }
    std::sort(inside.begin(), inside.end());
    double volume = 0;
    for (uint32_t t : inside) volume += tet_volume(m, t);
    // The carved set may touch the outer surface only where another region
    // does (the painted loop): an outer face, or an outer vertex inside
    // this region's painting, would leave a part pinched at an edge or vertex.
    update_outer();
    bool outer = false;
    for (uint32_t t : inside)  // an outer face has no neighbour
      for (int32_t nb : m.neighbors[t]) outer = outer || nb < 0;
    for (uint32_t t : inside)
      for (uint32_t v : m.tets[t]) outer = outer || (on_outer[v] && !foreign[v]);
    if (outer || (opt.max_volume_mm3 > 0 && volume > opt.max_volume_mm3)) {
      for (uint32_t t : inside) tet_region[t] = region;
      ++out.sources_skipped;
      out.skipped.push_back(si);
      out.last_skip = outer ? "the material under it reaches the outer surface"
                            : "the material under it is " + std::to_string(volume) + " mm3";
      continue;
    }
    for (uint32_t t : inside) tet_region[t] = src.region;
    ++out.sources_used;
    out.moved_tets += inside.size();
    out.moved_volume_mm3 += volume;
  }
  return out;
}

size_t carve_reach(const TetMesh& m, const std::vector<uint32_t>& tet_region, uint32_t region,
                   const std::vector<CarveSource>& sources, const Vec3& d, const CarveOptions& opt,
                   StampSet* marks) {
  StampSet own;
  StampSet& seen = marks ? *marks : own;
  size_t reach = 0;
  for (const CarveSource& src : sources) {
    const std::vector<Plane> facets = minkowski_cone_facets(src.corners, d, opt.sin_tilt, opt.generators);
    if (facets.empty() || src.tet >= m.tets.size()) continue;
    auto meets = [&](uint32_t t) { return may_meet(m, t, facets, opt.snap_tolerance); };
    reach += flood_under(m, tet_region, region, src, meets, seen).size();
  }
  return reach;
}

}  // namespace volseg::extract
