// Private: `bpql sweep --aux-table N,M,D`, the table of issue 16: the exact return of the policy
// improved from each auxiliary delay n = 0..D on Garnets of increasing branching.
#pragma once

#include <cstdint>
#include <string>

#include "bpql/support/status.hpp"

namespace bpql::cli {

struct AuxTableArgs {
  std::string sizes;       // "N,M,D": Garnet states and actions, the delay
  std::string branchings;  // "B1,B2,...": the stochasticity knob, each in 1..N
  int seeds = 3;           // Garnet seeds 0..K-1 per branching
  double discount = 0.9;
  double alpha = 0.05;     // temperature of the policy iteration (--pi-alpha)
  std::string csv_path;    // per-run rows, written atomically
  bool quiet = false;
};

/// Parses and checks the arguments (InvalidArgument naming --aux-table, --branchings, --seeds,
/// --pi-alpha or --discount), refuses the largest request before any work when its memory
/// estimate does not fit, then for every branching b and seed k: Garnet(N, M, b, seed k), the
/// optimal augmented return (α = 0) and, for n = 0..D and both critics, the plain return of
/// AuxPolicyIteration at --pi-alpha, all from InitialAugmentedLaw with uniform fillers. Prints
/// the mean gap to the optimum per (b, n, critic) and writes the CSV.
Status AuxDelayTable(const AuxTableArgs& args);

}  // namespace bpql::cli
