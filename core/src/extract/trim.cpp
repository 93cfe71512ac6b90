// Trimming a locked part to the hull of its painting (stage 4, after carving,
// before any split; docs/method-extraction.md "Trimming a part to the hull of
// its patch"). The partition's interface of a CAD part (a pin, a slider, a
// label) bulges past its patch into the body, and the bulge locks it. The part
// is cut exactly along the facets of its trim hull (trim_hull.cpp): its
// material beyond the hull goes, piece by piece, to the part in place that
// piece shares most faces with; the material of the parts in place inside the
// hull goes to the part, unless it carries an outer face (the outer surface
// keeps its labels). The cuts are tet_edit's (cut_to_convex). The tets a
// trim's cuts make and the volume it takes from a neighbour are bounded, and
// every part it touched must still be a valid solid; the
// caller undoes the mesh when the trim is not kept.
#include "extract/internal.h"

#include <algorithm>
#include <limits>

#include "detail/rebuild_parts.h"
#include "tet_edit/convex_cut.h"

namespace volseg::extract {
namespace {

double dist(const Plane& p, const Vec3& x) { return dot(p.normal, sub(x, p.anchor)); }

bool beyond_any(const TetMesh& m, uint32_t t, const std::vector<Plane>& facets, double tol) {
  for (const Plane& f : facets)
    for (uint32_t v : m.tets[t])
      if (dist(f, m.positions[v]) > tol) return true;
  return false;
}

// Whether tet t may meet the hull's interior: no facet has all four corners
// on or beyond it.
bool may_meet(const TetMesh& m, uint32_t t, const std::vector<Plane>& facets, double tol) {
  for (const Plane& f : facets) {
    double lo = std::numeric_limits<double>::infinity();
    for (uint32_t v : m.tets[t]) lo = std::min(lo, dist(f, m.positions[v]));
    if (!(lo < -tol)) return false;
  }
  return true;
}

bool has_outer_face(const TetMesh& m, uint32_t t) {
  for (int32_t nb : m.neighbors[t])
    if (nb < 0) return true;
  return false;
}

// What one trim works with: the mesh, the regions' roles, and its tallies.
struct Trimmer {
  TetMesh& m;
  std::vector<uint32_t>& region;
  const std::vector<Plane>& facets;
  const tet_edit::FeatureSize feature;
  Context& ctx;
  CarveScratch& marks;
  uint32_t rp = 0, out_scratch = 0, in_scratch = 0;
  std::vector<char> in_place;  // by region: a part in place other than the trimmed one
  TrimOutcome& out;
  std::vector<char> exchanged = std::vector<char>(in_place.size(), 0);  // by region: gave or took tets

  // Tets the cuts may make, at most. Only made tets count: a moved tet is a
  // relabel, and how many tets a bulge holds is the mesh's density there (a
  // level-set interface's cut pieces gave the DIP switch's sliders 1.5x the
  // staircase's moved tets for the same volume, and two of its eight trims
  // went over a bound on moved plus made).
  size_t max_cost = 0;

  // Cuts `tets` (all of region reg) to the hull, one facet after the other
  // (tet_edit's cut_to_convex), what falls beyond going to `outside`; stops
  // with a reason once the cuts made more tets than the trim may cost.
  Status cut(uint32_t reg, uint32_t outside, std::vector<uint32_t> tets, std::vector<uint32_t>* inside) {
    for (const Plane& f : facets) {
      if (tets.empty()) break;
      auto c = tet_edit::cut_to_convex(m, region, reg, outside, std::move(tets), {f}, feature, ctx,
                                       marks.records, marks.cut);
      if (!c.ok()) return c.error();
      out.new_tets += c->new_tets;
      tets = std::move(c->inside);
      if (out.new_tets > max_cost) {
        out.reason = "its cuts would make more than " + std::to_string(max_cost) + " tets";
        break;
      }
    }
    if (inside) *inside = std::move(tets);
    return {};
  }
  // The material of the parts in place inside the hull (its box `box`) and
  // off the outer surface to the part; per region at most max_fraction of its volume.
  Status take_in(BoundingBox box, const std::vector<double>& region_volume, double max_fraction,
                 double tol) {
    for (int k = 0; k < 3; ++k) box.min[k] -= tol, box.max[k] += tol;
    std::map<uint32_t, std::vector<uint32_t>> theirs;
    for (uint32_t t = 0; t < m.tets.size(); ++t) {
      const uint32_t q = region[t];
      if (q >= in_place.size() || !in_place[q] || !in_box(t, box) || !may_meet(m, t, facets, tol)) continue;
      theirs[q].push_back(t);
    }
    for (auto& [q, list] : theirs) {
      for (uint32_t t : list) region[t] = in_scratch;
      std::vector<uint32_t> inside;
      if (Status s = cut(in_scratch, q, std::move(list), &inside); !s) return s;
      if (!out.reason.empty()) return {};  // the scratch tets go back to the part: undone anyway
      double volume = 0;
      for (uint32_t t : inside) {
        region[t] = has_outer_face(m, t) ? q : rp;
        if (region[t] == rp) volume += tet_volume(m, t), ++out.moved_tets;
      }
      out.moved_in_mm3 += volume;
      if (volume > 0) exchanged[q] = 1;
      if (volume > max_fraction * region_volume[q]) {
        out.reason = "it would take " + std::to_string(volume) + " mm3 of region " + std::to_string(q);
        return {};
      }
    }
    return {};
  }
  // The part's material beyond the hull, piece by piece, to the part in place
  // that the piece shares most faces with.
  void give_out() {
    std::vector<uint32_t> beyond;
    for (uint32_t t = 0; t < m.tets.size(); ++t)
      if (region[t] == out_scratch) beyond.push_back(t);
    std::vector<uint32_t> queue;
    for (uint32_t seed : beyond) {
      if (region[seed] != out_scratch) continue;
      queue.assign(1, seed);
      region[seed] = in_scratch;  // in this piece
      std::map<uint32_t, size_t> shared;
      bool outer = false;
      for (size_t k = 0; k < queue.size(); ++k) {
        const uint32_t t = queue[k];
        for (int32_t nb : m.neighbors[t]) {
          if (nb < 0) {
            outer = true;
            continue;
          }
          const auto u = static_cast<uint32_t>(nb);
          const uint32_t q = region[u];
          if (q == out_scratch) {
            region[u] = in_scratch;
            queue.push_back(u);
          } else if (q < in_place.size() && in_place[q]) {
            ++shared[q];
          }
        }
      }
      uint32_t to = rp;
      size_t most = 0;
      for (const auto& [q, n] : shared)
        if (n > most) most = n, to = q;
      if (outer || to == rp) {
        out.reason = outer ? "a painted face lies beyond the hull" : "a piece beyond the hull touches no part in place";
        return;
      }
      exchanged[to] = 1;
      for (uint32_t t : queue) {
        region[t] = to;
        out.moved_out_mm3 += tet_volume(m, t);
      }
      out.moved_tets += queue.size();
    }
  }
  bool in_box(uint32_t t, const BoundingBox& box) const {
    for (int k = 0; k < 3; ++k) {
      double lo = std::numeric_limits<double>::infinity(), hi = -lo;
      for (uint32_t v : m.tets[t]) lo = std::min(lo, m.positions[v][k]), hi = std::max(hi, m.positions[v][k]);
      if (hi < box.min[k] || lo > box.max[k]) return false;
    }
    return true;
  }
};

// The facets in the order that cuts least: the one with the most of the
// part's tets wholly beyond it first (a pin's bulge into the body goes with
// the one cut along the body's wall, and the later facets cut only the pin).
std::vector<Plane> cutting_order(const TetMesh& m, const std::vector<uint32_t>& tets,
                                 const std::vector<Plane>& facets, double tol) {
  std::vector<std::pair<size_t, size_t>> beyond(facets.size());  // (-count, facet)
  for (size_t i = 0; i < facets.size(); ++i) {
    size_t n = 0;
    for (uint32_t t : tets) {
      double lo = std::numeric_limits<double>::infinity();
      for (uint32_t v : m.tets[t]) lo = std::min(lo, dist(facets[i], m.positions[v]));
      n += lo > tol;
    }
    beyond[i] = {~n, i};
  }
  std::stable_sort(beyond.begin(), beyond.end());
  std::vector<Plane> out;
  for (const auto& [n, i] : beyond) out.push_back(facets[i]);
  return out;
}

}  // namespace

Result<TrimOutcome> trim_part(TetMesh& tets, std::vector<uint32_t>& tet_region,
                              const std::vector<uint32_t>& region_label, const PartSet& set,
                              uint32_t part, const std::vector<char>& in_r_part, const TrimHull& hull,
                              const ExtractOptions& opt, Context& ctx, CarveScratch& marks) {
  TrimOutcome out;
  const double tol = opt.snap_rel_tol * bounding_box(set.positions).diagonal();
  const size_t tets_before = tets.tets.size();
  std::vector<uint32_t> mine;
  for (uint32_t t = 0; t < tets.tets.size(); ++t)
    if (tet_region[t] == set.parts[part].region) mine.push_back(t);
  // A plane hull's first facet is the loop's plane: it goes first, so that
  // its sides cut only what is left on the painting's side.
  const std::vector<Plane> facets = hull.plane ? hull.facets : cutting_order(tets, mine, hull.facets, tol);
  Trimmer tr{tets, tet_region, facets, tet_edit::FeatureSize(tol, opt.carve_min_feature_rel, opt.carve_min_feature_mm),
             ctx, marks, set.parts[part].region, static_cast<uint32_t>(region_label.size()),
             static_cast<uint32_t>(region_label.size() + 1), std::vector<char>(region_label.size(), 0), out};
  std::vector<double> region_volume(region_label.size(), 0);
  for (const Part& q : set.parts) {
    if (q.index < in_r_part.size() && in_r_part[q.index] && q.region != tr.rp) tr.in_place[q.region] = 1;
    region_volume[q.region] = q.volume_mm3;
  }
  // The part's tets beyond a facet: cut, and set aside.
  bool cut_needed = false;
  for (uint32_t t : mine) cut_needed = cut_needed || beyond_any(tets, t, facets, tol);
  marks.records.reset(tets);
  tr.max_cost = static_cast<size_t>(opt.trim_max_tets * static_cast<double>(tets_before));
  if (cut_needed)
    if (Status s = tr.cut(tr.rp, tr.out_scratch, std::move(mine), nullptr); !s) return s.error();
  if (out.reason.empty())
    if (Status s = tr.take_in(hull.box, region_volume, opt.trim_max_volume, tol); !s) return s.error();
  if (out.reason.empty()) tr.give_out();
  for (uint32_t t = 0; t < tets.tets.size(); ++t)  // a refused trim leaves no scratch region behind
    if (tet_region[t] >= region_label.size()) tet_region[t] = tr.rp;
  if (out.reason.empty() && out.moved_tets == 0) out.reason = "the part is its hull already";
  if (!out.reason.empty()) return out;
  auto fresh = detail::rebuild_parts(tets, tet_region, region_label, ctx);
  if (!fresh.ok()) return fresh.error();
  if (fresh->parts.size() != set.parts.size()) {
    out.reason = "a part vanished";
    return out;
  }
  // Every part whose tets changed hands is still a valid solid.
  std::vector<uint32_t> to_check;
  for (const Part& q : fresh->parts)
    if (q.region == tr.rp || tr.exchanged[q.region]) to_check.push_back(q.index);
  if (const int64_t bad = first_invalid_part(*fresh, to_check, true); bad >= 0) {
    out.reason = "part " + std::to_string(bad) + " would not be a valid solid";
    return out;
  }
  out.fresh = std::move(*fresh);
  out.rebuilt = true;
  return out;
}

}  // namespace volseg::extract
