// Exact policy iteration with the critic on the n-delayed augmented state (docs/aux-delay.md):
// the policy still acts on the d-delayed state s̄, and is improved from B_n Q_n, the long-delay
// Q-values bootstrapped from the n-delayed critic. n = 0 is exact BPQL policy iteration
// (BpqlPolicyIteration), n = d soft policy iteration on the augmented MDP.
#pragma once

#include <Eigen/Dense>

#include "bpql/delay/augmented.hpp"
#include "bpql/mdp/mdp.hpp"
#include "bpql/solvers/policy_iteration.hpp"
#include "bpql/support/status.hpp"

namespace bpql {

struct AuxPolicyIterationOptions {
  int aux_delay = 0;                           // 0 <= n <= d
  BetaCritic critic = BetaCritic::kProjected;  // Q_n projected, or the sampled n-critic's fixed point
  double alpha = 0.1;                          // > 0: π̄ ∝ exp(B_n Q_n / α); 0: greedy (uniform over maximisers)
  int max_iterations = 100;
  double tolerance = 1e-10;                    // stop when max |π̄_{k+1} - π̄_k| <= tolerance
  Eigen::VectorXd initial_law;                 // law of s̄_0; empty: InitialAugmentedLaw with uniform fillers
};

struct AuxPolicyIterationResult {
  RowMatrix policy;         // the last π̄
  int iterations = 0;
  bool converged = false;
  double soft_return = 0.0;   // law · V̄ of the last policy at options.alpha
  double plain_return = 0.0;  // law · V̄ of the last policy at α = 0
};

/// From the uniform policy: Q_n ← the exact n-critic of π̄_k under its stationary law (the
/// critic's direct solve; undefined sampled entries count as 0), π̄_{k+1}(·|s̄) ∝
/// exp((B_n Q_n)(s̄, ·)/α), until the policy stops changing or max_iterations improvements.
/// InvalidArgument for n outside 0..d or α negative or not finite; the operators' errors.
[[nodiscard]] Status AuxPolicyIteration(const FiniteMdp& mdp, const AugmentedSpace& space,
                                        const AuxPolicyIterationOptions& options, AuxPolicyIterationResult* result);

}  // namespace bpql
