// Random small CDMDP cases for property tests: Garnet sizes, branching, delay, γ and α
// drawn from a seeded stream, so every run tests the same cases.
#pragma once

#include <fmt/format.h>

#include <string>
#include <vector>

#include "bpql/delay/augmented.hpp"
#include "bpql/mdp/mdp.hpp"
#include "bpql/delay/policy.hpp"
#include "bpql/support/random.hpp"

namespace bpql::testing {

struct RandomCase {
  int n, m, branching, delay;
  double gamma, alpha, temperature;
  std::uint64_t seed;
  std::string Describe() const {
    return fmt::format("garnet({},{},{}) seed {} d={} gamma={:.3f} alpha={:.3f} temp={:.2f}", n, m, branching, seed,
                       delay, gamma, alpha, temperature);
  }
};

/// `count` cases with n*m^d <= max_augmented (and the hidden window n^(d+1) m^d <= max_window).
/// Branching is at least `min_branching` (1 allows deterministic, often reducible, chains).
inline std::vector<RandomCase> MakeRandomCases(int count, std::int64_t max_augmented, std::int64_t max_window,
                                               std::uint64_t stream = 7, int min_branching = 1) {
  Rng rng(stream);
  std::vector<RandomCase> cases;
  while (static_cast<int>(cases.size()) < count) {
    RandomCase c;
    c.n = 2 + static_cast<int>(rng.UniformInt(5));
    c.m = 2 + static_cast<int>(rng.UniformInt(2));
    c.branching = 1 + static_cast<int>(rng.UniformInt(static_cast<std::uint64_t>(c.n)));
    if (c.branching < min_branching) continue;
    c.delay = static_cast<int>(rng.UniformInt(5));
    c.gamma = rng.Uniform(0.5, 0.97);
    c.alpha = rng.Uniform() < 0.3 ? 0.0 : rng.Uniform(0.0, 1.0);
    c.temperature = rng.Uniform(0.3, 3.0);
    c.seed = rng.Next() % 100000;
    double j = c.n, window = c.n;
    for (int k = 0; k < c.delay; ++k) j *= c.m;
    for (int k = 0; k < c.delay; ++k) window *= c.n * c.m;
    if (j > static_cast<double>(max_augmented) || window > static_cast<double>(max_window)) continue;
    cases.push_back(c);
  }
  return cases;
}

struct BuiltCase {
  FiniteMdp mdp;
  AugmentedSpace space;
  RowMatrix policy;
};

inline BuiltCase BuildCase(const RandomCase& c) {
  BuiltCase b;
  if (!MakeGarnet(c.n, c.m, c.branching, c.seed, c.gamma, &b.mdp).ok()) std::abort();
  if (!AugmentedSpace::Create(c.n, c.m, c.delay, &b.space).ok()) std::abort();
  b.policy = SoftmaxPolicy(b.space, c.seed + 1, c.temperature);
  return b;
}

}  // namespace bpql::testing
