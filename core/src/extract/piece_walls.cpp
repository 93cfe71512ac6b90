#include "extract/piece_walls.h"

#include <algorithm>
#include <cmath>

#include <tbb/parallel_for.h>

#include "volseg/thickness.h"

namespace volseg::extract {
namespace {

// The thinnest sample of `st` whose ray ends within `tol` of the cut.
double thinnest_on_cut(const ThicknessStats& st, const tet_edit::Plane& cut, double tol) {
  double out = std::numeric_limits<double>::infinity();
  for (const ThicknessSample& s : st.samples) {
    if (!std::isfinite(s.thickness_mm) || !(s.thickness_mm < out)) continue;
    double off = 0;  // the ray's end against the plane
    for (int k = 0; k < 3; ++k)
      off += (s.position[k] + s.thickness_mm * s.inward[k] - cut.anchor[k]) * cut.normal[k];
    if (std::fabs(off) <= tol) out = s.thickness_mm;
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
  const double l = std::sqrt(unit.normal[0] * unit.normal[0] + unit.normal[1] * unit.normal[1] +
                             unit.normal[2] * unit.normal[2]);
  for (double& c : unit.normal) c /= l > 0 ? l : 1;
  CutWalls out;
  out.min_mm.assign(n, std::numeric_limits<double>::infinity());
  for (size_t i = 0; i < n; ++i) {
    if (!stats[i].ok()) return stats[i].error();
    out.min_mm[i] = thinnest_on_cut(*stats[i], unit, wall / 4);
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
