#include "volseg/extract.h"

#include <algorithm>

#include "detail/vec3_ops.h"

namespace volseg {

std::vector<TriMesh> exploded_view(const PartSet& set, const ExtractionPlan& plan, double factor) {
  std::vector<TriMesh> out;
  out.reserve(set.parts.size());
  const double diag = bounding_box(set.positions).diagonal();
  const double n = static_cast<double>(std::max<size_t>(set.parts.size(), 1));
  for (const Part& p : set.parts) {
    TriMesh m = p.mesh;
    if (p.index < plan.parts.size() && plan.parts[p.index].order >= 0) {
      const PartExtraction& pe = plan.parts[p.index];
      const Vec3 shift = scale(pe.direction, factor * diag * (1 - pe.order / n));
      for (Vec3& x : m.positions) x = add(x, shift);
    }
    out.push_back(std::move(m));
  }
  return out;
}

}  // namespace volseg
