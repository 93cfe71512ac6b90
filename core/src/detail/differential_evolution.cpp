#include "detail/differential_evolution.h"

#include <tbb/parallel_for.h>

#include <algorithm>

namespace volseg::detail {

namespace {

// The stream of individual i in generation g (g = 0: the initial population).
SplitMix64 stream(uint64_t seed, size_t g, size_t i) {
  return SplitMix64(SplitMix64::mix(seed ^ SplitMix64::mix((uint64_t{g} << 32) ^ i)));
}

template <class F>
void for_each_individual(size_t count, bool parallel, const F& one) {
  if (parallel && count > 1) {
    tbb::parallel_for(size_t(0), count, one);
  } else {
    for (size_t i = 0; i < count; ++i) one(i);
  }
}

}  // namespace

DeResult de_minimize(size_t dim, const DeFitness& fitness, const DeOptions& o, uint64_t seed,
                     const std::function<bool()>& should_stop,
                     const std::vector<std::vector<double>>& initial) {
  DeResult r;
  const size_t np = std::max<size_t>(o.population, 4);
  const double lo = o.lower, hi = o.upper;
  std::vector<double> pop(np * dim), trial(np * dim);
  std::vector<double> fit(np), trial_fit(np);
  auto genes = [&](std::vector<double>& v, size_t i) { return std::span<const double>(v.data() + i * dim, dim); };

  for_each_individual(np, o.parallel, [&](size_t i) {
    double* x = &pop[i * dim];
    if (i < initial.size() && initial[i].size() == dim) {
      std::copy(initial[i].begin(), initial[i].end(), x);
    } else {
      SplitMix64 rng = stream(seed, 0, i);
      for (size_t j = 0; j < dim; ++j) x[j] = lo + (hi - lo) * uniform01(rng);
    }
    fit[i] = fitness(genes(pop, i));
  });
  r.evaluations += np;
  auto best_of = [&] { return static_cast<size_t>(std::min_element(fit.begin(), fit.end()) - fit.begin()); };
  r.history.push_back(fit[best_of()]);

  for (size_t g = 0; g < o.generations && dim > 0; ++g) {
    if (should_stop && should_stop()) {
      r.stopped = true;
      break;
    }
    for_each_individual(np, o.parallel, [&](size_t i) {
      SplitMix64 rng = stream(seed, g + 1, i);
      // DE/rand/1: three distinct donors, all different from the target i.
      size_t r1, r2, r3;
      three_donors(rng, np, i, r1, r2, r3);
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
      trial_fit[i] = fitness(genes(trial, i));
    });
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
