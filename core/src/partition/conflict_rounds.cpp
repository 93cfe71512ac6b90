#include "partition/conflict_rounds.h"

#include <algorithm>
#include <array>
#include <string>
#include <utility>

#include "partition/contacts.h"
#include "tet_edit/edge_bisection.h"

namespace volseg::detail {
namespace {

std::string str(uint64_t v) { return std::to_string(v); }

// The tets a round changed, ascending: its children (appended from nt0 on)
// and the tets they were split from. Each of those is its child's neighbour
// across the face between them and holds the new vertex (>= nv0); a tet the
// round left alone holds only old vertices.
std::vector<uint32_t> split_tets(const TetMesh& m, size_t nt0, size_t nv0) {
  std::vector<uint32_t> out;
  for (size_t w = nt0; w < m.tets.size(); ++w) {
    out.push_back(static_cast<uint32_t>(w));
    for (int32_t u : m.neighbors[w]) {
      if (u < 0 || static_cast<size_t>(u) >= nt0) continue;
      const auto& q = m.tets[u];
      if (std::any_of(q.begin(), q.end(), [&](uint32_t v) { return v >= nv0; })) out.push_back(static_cast<uint32_t>(u));
    }
  }
  std::sort(out.begin(), out.end());
  out.erase(std::unique(out.begin(), out.end()), out.end());
  return out;
}

// The conflicts after a round: those of the tets it left alone, as they were
// (their corners, faces and the regions around those are unchanged: a split
// surface face's halves keep its region), and the split tets' found anew.
// m.boundary must be sorted by tet (as EdgeSplitter::finish writes it).
Result<std::vector<Conflict>> next_conflicts(const TetMesh& m, const Regions& regions,
                                             const std::vector<Conflict>& before, const std::vector<uint32_t>& split) {
  std::vector<Conflict> out;
  for (const Conflict& c : before)
    if (!std::binary_search(split.begin(), split.end(), c.tet)) out.push_back(c);
  if (split.empty()) return out;
  const size_t nb = m.boundary.size();
  std::vector<uint32_t> face_region(nb);
  for (size_t i = 0; i < nb; ++i) face_region[i] = regions.face_region[m.boundary[i].input_face];
  const SurfaceContacts surface = surface_contacts(m, std::move(face_region));
  size_t b = 0;
  for (uint32_t t : split) {
    while (b < nb && m.boundary[b].tet < t) ++b;
    std::array<int32_t, 4> bface{-1, -1, -1, -1};
    for (size_t i = b; i < nb && m.boundary[i].tet == t; ++i) bface[m.boundary[i].local] = static_cast<int32_t>(i);
    uint32_t region = kNoRegion;
    Conflict k;
    const Contact c = classify_contacts(m, surface, t, bface, region, k);
    if (c == Contact::kTwoAtOnePoint)
      return make_error(ErrorCode::kInternal, "partition: tet " + str(t) + " touches two regions at one point");
    if (c == Contact::kConflict) out.push_back(k);
  }
  std::sort(out.begin(), out.end(), [](const Conflict& x, const Conflict& y) { return x.tet < y.tet; });
  return out;
}

}  // namespace

Result<size_t> bisect_conflicts(TetMesh& m, const Regions& regions, std::vector<Conflict> conflicts,
                                uint32_t max_rounds, Context& ctx) {
  if (conflicts.empty()) return size_t{0};
  tet_edit::EdgeSplitter splitter(m);
  size_t bisected = 0;
  std::vector<tet_edit::EdgeCut> cuts;
  for (uint32_t round = 0; !conflicts.empty(); ++round) {
    if (Status s = ctx.check(); !s) return s.error();
    if (round >= max_rounds) {
      const Conflict& k = conflicts.front();
      return make_error(ErrorCode::kPartitionFailed,
                        "partition: " + str(conflicts.size()) + " tets still touch two regions' patches after " +
                            str(round) + " bisection rounds; first: tet " + str(k.tet) + " (regions " +
                            str(k.region_a) + ", " + str(k.region_b) + ")");
    }
    cuts.clear();
    for (const Conflict& c : conflicts) cuts.push_back({c.a, c.b, 0.5});
    const size_t nt0 = m.tets.size(), nv0 = m.positions.size();
    bisected += splitter.split(cuts);
    splitter.finish();  // the boundary records as bisect_edges leaves them: sorted by tet
    auto next = next_conflicts(m, regions, conflicts, split_tets(m, nt0, nv0));
    if (!next.ok()) return next.error();
    conflicts = std::move(next.value());
  }
  return bisected;
}

}  // namespace volseg::detail
