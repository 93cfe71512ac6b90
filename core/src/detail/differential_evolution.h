// DE/rand/1/bin [Storn & Price 1997] over a box [lower, upper]^dim.
//
// Synchronous generations: all trials of a generation are built from the
// previous population with the caller's RNG (serially, in target order), then
// evaluated (in parallel when asked), then selected. The result therefore
// depends only on the RNG state, never on thread scheduling.
#pragma once

#include <cstddef>
#include <cstdint>
#include <functional>
#include <random>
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

// Portable draws (std:: distributions differ between standard libraries).
double uniform01(std::mt19937_64& rng);                  // [0, 1)
size_t uniform_index(std::mt19937_64& rng, size_t n);    // [0, n), n >= 1

// Minimises fitness over [lower, upper]^dim. The initial population is
// uniform random; `initial` individuals (each of size dim), if any, replace
// its first members. Mutants outside the box are reflected half-way back
// towards their base vector (no extra random draws). should_stop is polled
// once per generation.
DeResult de_minimize(size_t dim, const DeFitness& fitness, const DeOptions& options,
                     std::mt19937_64& rng, const std::function<bool()>& should_stop,
                     const std::vector<std::vector<double>>& initial = {});

}  // namespace volseg::detail
