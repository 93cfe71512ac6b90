// Stage 4's check of the parts a step rebuilt (extract/internal.h).
#include "extract/internal.h"

#include <tbb/parallel_for.h>

namespace volseg::extract {

int64_t first_invalid_part(const PartSet& set, const std::vector<uint32_t>& parts, bool single_label) {
  VerifyOptions vo;
  vo.self_intersections = false;
  std::vector<char> valid(parts.size(), 0);
  tbb::parallel_for(size_t{0}, parts.size(), [&](size_t i) {
    const PartCheck pc = check_part(set.parts[parts[i]], vo);
    valid[i] = valid_solid(pc) && (!single_label || pc.single_label);
  });
  for (size_t i = 0; i < valid.size(); ++i)
    if (!valid[i]) return parts[i];
  return -1;
}

}  // namespace volseg::extract
