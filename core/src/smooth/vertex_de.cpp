// One interface's DE proposal with SmoothOptions::de_scope = kVertex: each
// free vertex's gene alpha_i (Eq. 8) gets a DE of its own over the part of
// Eq. 11 it changes (local_energy.h), colour class after colour class
// (vertex_colouring.cpp), so a class sees the moves of the classes before it
// and its vertices run side by side. Each vertex draws from its own stream,
// seeded by the interface, the outer iteration and the vertex: the proposal
// does not depend on the thread count.
#include <tbb/blocked_range.h>
#include <tbb/enumerable_thread_specific.h>
#include <tbb/parallel_for.h>

#include <array>

#include "detail/differential_evolution.h"
#include "smooth/local_energy.h"
#include "smooth/smoother.h"

namespace volseg::smooth {

Status Smoother::propose_per_vertex(size_t i, uint32_t iteration, std::vector<Move>& out, double& best_fitness,
                                    uint64_t& evals) {
  IfaceMesh& m = ifaces_[i];
  const size_t n = m.global.size();
  std::vector<Vec3> base(n);
  for (size_t v = 0; v < n; ++v) base[v] = pos_[m.global[v]];
  if (weights_ == LaplacianWeights::kCotangent) set_weights(m, base, weights_);
  const double current = fitness(m, base, o_.gamma);
  best_fitness = current;
  evals += 1;
  if (m.free.empty()) return {};
  std::vector<Vec3> d(n, Vec3{0, 0, 0}), q = base;
  for (uint32_t v : m.free) d[v] = laplacian(m, base, v);

  detail::ScalarDeOptions de;
  de.population = o_.vertex_population;
  de.f = o_.de_f;
  de.generations = o_.vertex_generations;
  de.lower = 0;
  de.upper = 2;
  de.tolerance = o_.vertex_tolerance;
  const uint64_t stream = de_seed(i, iteration);
  // alpha 0 (stay: the DE never returns worse) and 1 (the plain Laplacian step) seed every population.
  static constexpr std::array<double, 2> kInitial = {0.0, 1.0};
  tbb::enumerable_thread_specific<OneRingEnergy> scratch;
  std::vector<double> alpha(n, 0);
  std::vector<uint32_t> count(n, 0);
  for (uint32_t c = 0; c + 1 < m.colour_off.size(); ++c) {
    if (Status s = ctx_.check(); !s.ok()) return s;
    const uint32_t b = m.colour_off[c], e = m.colour_off[c + 1];
    auto one = [&](uint32_t v) {
      if (d[v] == Vec3{0, 0, 0}) return;
      OneRingEnergy& energy = scratch.local();
      one_ring_energy(m, q, v, d[v], o_.gamma, energy);
      detail::SplitMix64 rng(stream ^ detail::SplitMix64::mix(m.global[v]));
      const detail::ScalarDeResult r = detail::de_minimize_scalar(energy, de, rng, kInitial);
      alpha[v] = r.best;
      count[v] = static_cast<uint32_t>(r.evaluations);
    };
    if (parallel() && e - b > 32)
      tbb::parallel_for(tbb::blocked_range<uint32_t>(b, e, 16), [&](const tbb::blocked_range<uint32_t>& r) {
        for (uint32_t k = r.begin(); k < r.end(); ++k) one(m.by_colour[k]);
      });
    else
      for (uint32_t k = b; k < e; ++k) one(m.by_colour[k]);
    for (uint32_t k = b; k < e; ++k) {
      const uint32_t v = m.by_colour[k];
      q[v] = add(base[v], scale(d[v], alpha[v]));
    }
  }
  for (uint32_t v : m.free) evals += count[v];
  propose_if_lower(m, base, q, current, o_.gamma, out, best_fitness, evals);
  return {};
}

}  // namespace volseg::smooth
