#include "partition/level_set_labels.h"

#include <algorithm>
#include <cmath>

namespace volseg::detail {

Status level_set_labels(TetMesh& m, const TetTopology& topo, std::vector<std::vector<double>>& u,
                        const tet_edit::LevelSetCutOptions& options, std::vector<uint32_t>& reg,
                        LevelSetStats& st, Context& ctx) {
  const uint32_t K = topo.num_regions;
  const size_t nv0 = m.positions.size();
  if (u.size() != K || K < 2) return make_error(ErrorCode::kInternal, "partition: level-set cut without fields");
  std::vector<uint8_t> locked(nv0, 0);
  for (size_t v = 0; v < nv0; ++v) locked[v] = topo.on_surface(static_cast<uint32_t>(v));
  // The cuts and the rim refinement add 10-40 % of the tets: room for them
  // once, not a fresh copy of the mesh's arrays for every cut.
  const size_t room = m.tets.size() + m.tets.size() / 2;
  m.tets.reserve(room);
  m.neighbors.reserve(room);
  reg.reserve(room);
  reg.assign(m.tets.size(), kNoRegion);
  // Forced tets (the surface dictates their region) constrain the fields'
  // signs at their corners: phi_r >= 0 at the corners of tets forced into r,
  // <= 0 at those of tets forced into another region. The zero set then
  // passes around (or through the corners of) every forced tet instead of
  // leaving it on the wrong side, where the override would make a tooth.
  std::vector<std::vector<uint32_t>> forced_at(nv0);
  for (uint32_t t = 0; t < m.tets.size(); ++t) {
    if (topo.fixed[t] == kNoRegion) continue;
    for (uint32_t v : m.tets[t]) {
      auto& list = forced_at[v];
      if (std::find(list.begin(), list.end(), topo.fixed[t]) == list.end()) list.push_back(topo.fixed[t]);
    }
  }
  std::vector<uint8_t> taken(K, 0);
  std::vector<double> phi;
  auto carry = [&](uint32_t p, uint32_t q, double t, uint32_t v) {
    for (auto& f : u) {
      f.resize(v + 1);
      f[v] = (1 - t) * f[p] + t * f[q];
    }
  };
  auto free_tet = [](uint32_t r) { return r == kNoRegion; };
  for (uint32_t r = 0; r + 1 < K; ++r) {
    const size_t nv = m.positions.size();
    phi.assign(nv, 0);
    for (size_t v = 0; v < nv; ++v) {
      double best = -1;
      for (uint32_t s = 0; s < K; ++s)
        if (s != r && !taken[s]) best = std::max(best, u[s][v]);
      phi[v] = u[r][v] - best;
      // Surface data are 0, 1/k or 1: a difference below rounding is a tie
      // (the derived field 1 - sum of the others is off by an ulp).
      if (v < nv0 && locked[v] && std::fabs(phi[v]) < 1e-9) phi[v] = 0;
      if (v >= nv0) continue;
      for (uint32_t s : forced_at[v]) {
        if (s == r) phi[v] = std::max(phi[v], 0.0);
        else if (!taken[s]) phi[v] = std::min(phi[v], 0.0);
      }
    }
    auto cut = tet_edit::cut_level_set(m, phi, reg, free_tet, locked, carry, options, ctx);
    if (!cut.ok()) return cut.error();
    st.edges_cut += cut->edges_cut;
    st.snapped += cut->snapped;
    st.rounds += cut->rounds;
    for (uint32_t t = 0; t < m.tets.size(); ++t)
      if (reg[t] == kNoRegion && tet_edit::tet_side(m, phi, t) > 0) reg[t] = r;
    taken[r] = 1;
  }
  for (uint32_t& r : reg)
    if (r == kNoRegion) r = K - 1;
  return Status::Ok();
}

}  // namespace volseg::detail
