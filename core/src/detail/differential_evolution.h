// DE/rand/1/bin [Storn & Price 1997] over a box [lower, upper]^dim.
//
// Synchronous generations: all trials of a generation are built from the
// previous population, each with its own counter-based stream, and evaluated
// (in parallel when asked), then selected. The result therefore depends only
// on the seed, never on thread scheduling.
//
// de_minimize_scalar: DE/rand/1 over one gene in [lower, upper], the
// per-vertex DE of smoothing (SmoothOptions::de_scope = kVertex). With one
// gene, binomial crossover always takes the mutant (gene jrand), so a trial is
// x_r1 + F (x_r2 - x_r3), reflected as de_minimize does; generations are
// synchronous, and the run stops early once the population's genes span at
// most `tolerance`.
#pragma once

#include <cstddef>
#include <algorithm>
#include <cstdint>
#include <functional>
#include <limits>
#include <span>
#include <vector>

namespace volseg::detail {

struct DeOptions {
  size_t population = 16;        // NP (>= 4: rand/1 needs three donors besides the target)
  double f = 0.5;                // differential weight F
  double cr = 0.9;               // binomial crossover probability CR
  size_t generations = 30;       // generations after the initial population
  double lower = 0, upper = 2;   // bounds of every gene
  bool parallel = true;          // evaluate a generation's individuals with TBB
};

struct DeResult {
  std::vector<double> best;        // genes of the best individual
  double best_fitness = 0;
  std::vector<double> history;     // best fitness after initialisation and each generation
  size_t evaluations = 0;
  bool stopped = false;            // should_stop returned true
};

// Must be thread-safe when options.parallel is set.
using DeFitness = std::function<double(std::span<const double> genes)>;

// Portable draws (std:: distributions differ between standard libraries),
// from any generator of 64-bit words (std::mt19937_64, SplitMix64).
template <class Rng>
double uniform01(Rng& rng) {  // [0, 1)
  return static_cast<double>(rng() >> 11) * 0x1.0p-53;
}
template <class Rng>
size_t uniform_index(Rng& rng, size_t n) {  // [0, n), n >= 1
  // Rejection sampling: unbiased and the same on every platform.
  const uint64_t limit = std::numeric_limits<uint64_t>::max() -
                         std::numeric_limits<uint64_t>::max() % static_cast<uint64_t>(n);
  uint64_t r;
  do r = rng();
  while (r >= limit);
  return static_cast<size_t>(r % n);
}

// A counter-based stream [Steele et al. 2014, SplitMix64]: one 64-bit state,
// cheap to seed per vertex (std::mt19937_64 fills 312 words when seeded).
struct SplitMix64 {
  using result_type = uint64_t;
  uint64_t state = 0;
  explicit SplitMix64(uint64_t seed) : state(seed) {}
  static constexpr uint64_t min() { return 0; }
  static constexpr uint64_t max() { return ~uint64_t{0}; }
  static uint64_t mix(uint64_t z) {
    z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9ull;
    z = (z ^ (z >> 27)) * 0x94D049BB133111EBull;
    return z ^ (z >> 31);
  }
  uint64_t operator()() { return mix(state += 0x9E3779B97F4A7C15ull); }
};

// DE/rand/1's donors: three distinct indices below np, all different from the target i.
template <class Rng>
void three_donors(Rng& rng, size_t np, size_t i, size_t& r1, size_t& r2, size_t& r3) {
  do r1 = uniform_index(rng, np);
  while (r1 == i);
  do r2 = uniform_index(rng, np);
  while (r2 == i || r2 == r1);
  do r3 = uniform_index(rng, np);
  while (r3 == i || r3 == r1 || r3 == r2);
}

// Minimises fitness over [lower, upper]^dim. The initial population is
// uniform random; `initial` individuals (each of size dim), if any, replace
// its first members. Mutants outside the box are reflected half-way back
// towards their base vector (no extra random draws). should_stop is polled
// once per generation. Every individual of the initial population and every
// trial draws from its own SplitMix64 stream, keyed by seed, generation and
// target, so trials are built and evaluated side by side with the same draws
// on any thread count.
DeResult de_minimize(size_t dim, const DeFitness& fitness, const DeOptions& options, uint64_t seed,
                     const std::function<bool()>& should_stop,
                     const std::vector<std::vector<double>>& initial = {});

struct ScalarDeOptions {
  size_t population = 8;        // NP (>= 4)
  double f = 0.5;               // differential weight F
  size_t generations = 8;       // at most, after the initial population
  double lower = 0, upper = 2;  // bounds of the gene
  double tolerance = 0;         // stop once max - min of the genes <= tolerance
};

struct ScalarDeResult {
  double best = 0, best_fitness = 0;
  size_t evaluations = 0;
};

// Minimises fitness(x) over [lower, upper]. `initial` genes (clamped) replace
// the first members of the uniform random population; with x = 0 among them
// the result is never worse than fitness(0). Draws: NP for the population,
// then three donor indices per trial, from rng (any 64-bit generator).
template <class Fitness, class Rng>
ScalarDeResult de_minimize_scalar(const Fitness& fitness, const ScalarDeOptions& o, Rng& rng,
                                  std::span<const double> initial = {}) {
  constexpr size_t kMax = 64;
  const size_t np = std::clamp<size_t>(o.population, 4, kMax);
  const double lo = o.lower, hi = o.upper;
  double x[kMax], fx[kMax], u[kMax];
  ScalarDeResult r;
  for (size_t i = 0; i < np; ++i) x[i] = lo + (hi - lo) * uniform01(rng);
  for (size_t i = 0; i < std::min(np, initial.size()); ++i) x[i] = std::clamp(initial[i], lo, hi);
  for (size_t i = 0; i < np; ++i) fx[i] = fitness(x[i]);
  r.evaluations = np;
  for (size_t g = 0; g < o.generations; ++g) {
    const auto [mn, mx] = std::minmax_element(x, x + np);
    if (*mx - *mn <= o.tolerance) break;
    for (size_t i = 0; i < np; ++i) {
      size_t r1, r2, r3;
      three_donors(rng, np, i, r1, r2, r3);
      double v = x[r1] + o.f * (x[r2] - x[r3]);
      if (v < lo) v = 0.5 * (x[r1] + lo);
      if (v > hi) v = 0.5 * (x[r1] + hi);
      u[i] = v;
    }
    for (size_t i = 0; i < np; ++i) {
      const double fu = fitness(u[i]);
      if (fu <= fx[i]) x[i] = u[i], fx[i] = fu;  // selection: not worse replaces
    }
    r.evaluations += np;
  }
  const size_t b = static_cast<size_t>(std::min_element(fx, fx + np) - fx);
  r.best = x[b];
  r.best_fitness = fx[b];
  return r;
}

}  // namespace volseg::detail
