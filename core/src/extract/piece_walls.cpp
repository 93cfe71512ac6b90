#include "extract/piece_walls.h"

#include <algorithm>
#include <cmath>

#include <tbb/parallel_for.h>

#include "detail/vec3_ops.h"
#include "volseg/thickness.h"

namespace volseg::extract {
namespace {

// The thinnest sample of `st` whose ray ends within `tol` of the cut; adds
// the samples that hit to `samples`, those of them ending there below
// `wall` to `thin`.
double thinnest_on_cut(const ThicknessStats& st, const tet_edit::Plane& cut, double tol, double wall,
                       size_t& samples, size_t& thin) {
  double out = std::numeric_limits<double>::infinity();
  for (const ThicknessSample& s : st.samples) {
    if (!std::isfinite(s.thickness_mm)) continue;
    ++samples;
    const Vec3 end = add(s.position, scale(s.inward, s.thickness_mm));  // the ray's end
    if (!(std::fabs(dot(sub(end, cut.anchor), cut.normal)) <= tol)) continue;
    out = std::min(out, s.thickness_mm);
    thin += s.thickness_mm < wall ? 1 : 0;
  }
  return out;
}

}  // namespace

Result<CutWalls> measure_cut_walls(const PartSet& pieces, const tet_edit::Plane& cut, double wall,
                                   Context& ctx) {
  ThicknessOptions to;
  to.min_thickness_mm = wall;
  const size_t n = pieces.parts.size();
  std::vector<Result<ThicknessStats>> stats(n, ThicknessStats{});
  tbb::parallel_for(size_t{0}, n, [&](size_t i) {
    Context quiet;  // worker threads: no progress, no warnings
    stats[i] = part_thickness(pieces.parts[i], to, quiet);
  });
  if (Status s = ctx.check(); !s) return s.error();
  tet_edit::Plane unit = cut;
  normalize(unit.normal);
  CutWalls out;
  out.min_mm.assign(n, std::numeric_limits<double>::infinity());
  for (size_t i = 0; i < n; ++i) {
    if (!stats[i].ok()) return stats[i].error();
    out.min_mm[i] = thinnest_on_cut(*stats[i], unit, wall / 4, wall, out.samples, out.thin_samples);
    out.thin += out.min_mm[i] < wall ? 1 : 0;
    out.thinnest_mm = std::min(out.thinnest_mm, out.min_mm[i]);
  }
  return out;
}

void mark_shared_faces(PartSet& pieces) {
  const auto across_any = static_cast<int32_t>(pieces.parts.size());  // no piece has this index
  for (Part& p : pieces.parts)
    for (size_t f = 0; f < p.face_neighbor.size() && f < p.face_input.size(); ++f)
      if (p.face_neighbor[f] < 0 && p.face_input[f] != kNoInputFace) p.face_neighbor[f] = across_any;
}

}  // namespace volseg::extract
