// The smallest user of bpql-exact through pkg-config (no CMake):
//   g++ -std=c++20 -O2 exact_only.cpp $(pkg-config --cflags --libs bpql-exact)
// Verifies a built-in toy MDP and checks the beta values are finite.
#include <cstdio>

#include "bpql/delay/augmented.hpp"
#include "bpql/mdp/mdp.hpp"
#include "bpql/delay/policy.hpp"
#include "bpql/verify/verify.hpp"

int main() {
  bpql::FiniteMdp mdp;
  if (!bpql::MakeToyMdp(bpql::ToyMdpNames().front(), 0.9, &mdp).ok()) return 1;
  bpql::VerifyOptions options;
  options.delay = 1;
  bpql::AugmentedSpace space;
  if (!bpql::AugmentedSpace::Create(mdp.num_states, mdp.num_actions, options.delay, &space).ok()) return 1;
  bpql::VerifyResult result;
  if (!bpql::RunVerify(mdp, bpql::UniformPolicy(space), options, &result).ok()) return 1;
  if (!result.beta_values.direct.allFinite()) return 1;
  std::printf("exact-only: %s, d = 1, V_beta(0) = %.6f\n", mdp.name.c_str(), result.beta_values.direct(0));
  return 0;
}
