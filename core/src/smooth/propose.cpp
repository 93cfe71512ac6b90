// One interface's proposal for an outer iteration of Algorithm 1: the DE
// over the genes alpha_i of Eqs. 8-11, or the fairing option's fixed steps.
#include <tbb/enumerable_thread_specific.h>

#include <span>

#include "detail/differential_evolution.h"
#include "smooth/smoother.h"

namespace volseg::smooth {

Status Smoother::propose(size_t i, uint32_t iteration, std::vector<Move>& out, double& best_fitness,
                         uint64_t& evals) {
  if (o_.method == SmoothMethod::kDifferentialEvolution && o_.de_scope == DeScope::kVertex)
    return propose_per_vertex(i, iteration, out, best_fitness, evals);
  IfaceMesh& m = ifaces_[i];
  std::vector<Vec3> base(m.global.size());
  for (size_t v = 0; v < base.size(); ++v) base[v] = pos_[m.global[v]];
  // Weights from the base positions, fixed during this iteration's DE.
  if (weights_ == LaplacianWeights::kCotangent) set_weights(m, base, weights_);
  const double current = fitness(m, base, o_.gamma);
  best_fitness = current;
  if (m.free.empty()) return {};
  std::vector<Vec3> d(m.free.size());
  for (size_t k = 0; k < m.free.size(); ++k) d[k] = laplacian(m, base, m.free[k]);

  std::vector<Vec3> target = base;
  if (o_.method == SmoothMethod::kDifferentialEvolution) {
    // Eq. 8: candidate v'_i = v_i + alpha_i d_i, alpha_i in [0, 2] (the genes).
    // One candidate buffer per thread, not a copy of base per evaluation:
    // every evaluation rewrites all free vertices, the others stay base's.
    tbb::enumerable_thread_specific<std::vector<Vec3>> scratch([&] { return base; });
    auto f = [&](std::span<const double> alpha) {
      std::vector<Vec3>& p = scratch.local();
      for (size_t k = 0; k < m.free.size(); ++k) p[m.free[k]] = add(base[m.free[k]], scale(d[k], alpha[k]));
      return fitness(m, p, o_.gamma);
    };
    detail::DeOptions de;
    de.population = o_.population;
    de.f = o_.de_f;
    de.cr = o_.de_cr;
    de.generations = o_.generations;
    de.lower = 0;
    de.upper = 2;
    de.parallel = o_.parallel;
    auto stop = [&] { return !ctx_.check().ok(); };
    detail::DeResult r = detail::de_minimize(m.free.size(), f, de, de_seed(i, iteration), stop);
    evals += r.evaluations;
    if (r.stopped) return ctx_.check();
    if (!(r.best_fitness < current)) return {};  // no individual beats the current interface
    best_fitness = r.best_fitness;
    for (size_t k = 0; k < m.free.size(); ++k) target[m.free[k]] = add(base[m.free[k]], scale(d[k], r.best[k]));
  } else {
    // Jacobi sweeps of Eq. 8 with alpha = fairing_step for every free vertex.
    std::vector<Vec3> next = target;
    for (uint32_t s = 0; s < o_.fairing_sweeps; ++s) {
      if (s > 0 && weights_ == LaplacianWeights::kCotangent) set_weights(m, target, weights_);
      for (uint32_t v : m.free) next[v] = add(target[v], scale(laplacian(m, target, v), o_.fairing_step));
      std::swap(target, next);
      next = target;
    }
    propose_if_lower(m, base, target, current, o_.gamma, out, best_fitness, evals);
    return {};
  }
  for (uint32_t v : m.free)
    if (target[v] != base[v]) out.push_back({m.global[v], target[v]});
  return {};
}

void propose_if_lower(const IfaceMesh& m, const std::vector<Vec3>& base, const std::vector<Vec3>& target,
                      double current, double gamma, std::vector<Move>& out, double& best_fitness, uint64_t& evals) {
  best_fitness = fitness(m, target, gamma);
  evals += 1;
  if (!(best_fitness < current)) {
    best_fitness = current;
    return;
  }
  for (uint32_t v : m.free)
    if (target[v] != base[v]) out.push_back({m.global[v], target[v]});
}

}  // namespace volseg::smooth
