#include "detail/differential_evolution.h"

#include <tbb/parallel_for.h>

#include <algorithm>
#include <limits>

namespace volseg::detail {

double uniform01(std::mt19937_64& rng) {
  return static_cast<double>(rng() >> 11) * 0x1.0p-53;
}

size_t uniform_index(std::mt19937_64& rng, size_t n) {
  // Rejection sampling: unbiased and the same on every platform.
  const uint64_t limit = std::numeric_limits<uint64_t>::max() -
                         std::numeric_limits<uint64_t>::max() % static_cast<uint64_t>(n);
  uint64_t r;
  do r = rng();
  while (r >= limit);
  return static_cast<size_t>(r % n);
}

namespace {

void evaluate(const DeFitness& fitness, const std::vector<double>& genes, size_t dim, size_t count,
              std::vector<double>& out, bool parallel) {
  auto one = [&](size_t i) {
    out[i] = fitness(std::span<const double>(genes.data() + i * dim, dim));
  };
  if (parallel && count > 1) {
    tbb::parallel_for(size_t(0), count, one);
  } else {
    for (size_t i = 0; i < count; ++i) one(i);
  }
}

}  // namespace

DeResult de_minimize(size_t dim, const DeFitness& fitness, const DeOptions& o,
                     std::mt19937_64& rng, const std::function<bool()>& should_stop,
                     const std::vector<std::vector<double>>& initial) {
  DeResult r;
  const size_t np = std::max<size_t>(o.population, 4);
  const double lo = o.lower, hi = o.upper;
  std::vector<double> pop(np * dim), trial(np * dim);
  std::vector<double> fit(np), trial_fit(np);

  for (size_t i = 0; i < np; ++i)
    for (size_t j = 0; j < dim; ++j) pop[i * dim + j] = lo + (hi - lo) * uniform01(rng);
  for (size_t i = 0; i < std::min(np, initial.size()); ++i)
    if (initial[i].size() == dim) std::copy(initial[i].begin(), initial[i].end(), pop.begin() + i * dim);
  evaluate(fitness, pop, dim, np, fit, o.parallel);
  r.evaluations += np;
  auto best_of = [&] { return static_cast<size_t>(std::min_element(fit.begin(), fit.end()) - fit.begin()); };
  r.history.push_back(fit[best_of()]);

  for (size_t g = 0; g < o.generations && dim > 0; ++g) {
    if (should_stop && should_stop()) {
      r.stopped = true;
      break;
    }
    for (size_t i = 0; i < np; ++i) {
      // DE/rand/1: three distinct donors, all different from the target i.
      size_t r1, r2, r3;
      do r1 = uniform_index(rng, np);
      while (r1 == i);
      do r2 = uniform_index(rng, np);
      while (r2 == i || r2 == r1);
      do r3 = uniform_index(rng, np);
      while (r3 == i || r3 == r1 || r3 == r2);
      const double* x1 = &pop[r1 * dim];
      const double* x2 = &pop[r2 * dim];
      const double* x3 = &pop[r3 * dim];
      const double* xi = &pop[i * dim];
      double* u = &trial[i * dim];
      // bin: each gene from the mutant with probability CR, gene jrand always.
      const size_t jrand = uniform_index(rng, dim);
      for (size_t j = 0; j < dim; ++j) {
        if (j == jrand || uniform01(rng) < o.cr) {
          double v = x1[j] + o.f * (x2[j] - x3[j]);
          if (v < lo) v = 0.5 * (x1[j] + lo);
          if (v > hi) v = 0.5 * (x1[j] + hi);
          u[j] = v;
        } else {
          u[j] = xi[j];
        }
      }
    }
    evaluate(fitness, trial, dim, np, trial_fit, o.parallel);
    r.evaluations += np;
    // Selection: the trial replaces its target when not worse (Storn & Price).
    for (size_t i = 0; i < np; ++i) {
      if (trial_fit[i] <= fit[i]) {
        std::copy(trial.begin() + i * dim, trial.begin() + (i + 1) * dim, pop.begin() + i * dim);
        fit[i] = trial_fit[i];
      }
    }
    r.history.push_back(fit[best_of()]);
  }
  const size_t b = best_of();
  r.best.assign(pop.begin() + b * dim, pop.begin() + (b + 1) * dim);
  r.best_fitness = fit[b];
  return r;
}

}  // namespace volseg::detail
