// Exact control on the augmented MDP: true returns of augmented policies, the optimal
// augmented policy by (soft) value iteration, and exact BPQL policy iteration.
#pragma once

#include <Eigen/Dense>
#include <vector>

#include "bpql/delay/augmented.hpp"
#include "bpql/mdp/mdp.hpp"
#include "bpql/support/status.hpp"

namespace bpql {

/// The true (soft) return of π̄ from the law μ0 of the first augmented state:
///   J(π̄) = sum_s̄ μ0(s̄) V̄^π̄(s̄),
/// V̄ the exact soft value of the contract at temperature α (α = 0: the discounted reward).
/// The filler steps before s̄_0 earn the same for every policy and are left out.
Status ExactReturn(const FiniteMdp& mdp, const AugmentedSpace& space, const RowMatrix& policy, double alpha,
                   const Eigen::VectorXd& initial_law, double* value);

/// The expected discounted reward of the d filler steps before the first informed choice,
///   E[ sum_{k<d} γ^k R(x_k, u_k) ],  x_0 ~ initial law, u_k the fillers (uniform when
/// filler_action = -1, else that action). The same for every policy.
double FillerReturn(const FiniteMdp& mdp, int delay, int filler_action);

/// The true discounted return of the CDMDP from its first step under π̄:
///   FillerReturn + γ^d J(π̄)   (J of ExactReturn with α; α = 0 gives the plain return).
/// Unlike J alone it is comparable across delays: a longer delay can only lose reward.
Status ReturnFromStart(const FiniteMdp& mdp, const AugmentedSpace& space, const RowMatrix& policy, double alpha,
                       int filler_action, double* value);

struct ValueIterationOptions {
  double tolerance = 1e-11;  // stop when ||V_{k+1} - V_k||_∞ γ/(1-γ) <= tolerance
  int max_iterations = 1000000;
};

struct OptimalAugmented {
  Eigen::VectorXd values;  // V̄* (j)
  RowMatrix q;             // Q̄* (j x m)
  RowMatrix policy;        // softmax(Q̄*/α), or greedy (uniform over maximisers) for α = 0
  int iterations = 0;
  double error_bound = 0.0;  // sup-norm bound on V̄* - values
};

/// Value iteration on the augmented MDP, V(s̄) ← α log sum_a exp(Q(s̄, a)/α) with
/// Q = R̄ + γ P̄_a V (α > 0, the soft optimum), or max_a Q (α = 0). Its policy's soft value
/// is at least every augmented policy's, at every s̄ (within error_bound).
Status OptimalAugmentedPolicy(const FiniteMdp& mdp, const AugmentedSpace& space, double alpha,
                              const ValueIterationOptions& options, OptimalAugmented* result);

enum class BetaCritic {
  kProjected,  // beta_q_projected: the belief projection of equation (18)
  kSampled,    // beta_q_sampled: the fixed point of the sampled loss (24)
};
const char* BetaCriticName(BetaCritic critic);

struct BpqlPolicyIterationOptions {
  BetaCritic critic = BetaCritic::kProjected;
  double alpha = 0.1;  // > 0: soft improvement; 0: greedy in b(s̄)ᵀQ_β
  int max_iterations = 200;
  double tolerance = 1e-10;  // stop when max |π̄_{k+1} - π̄_k| <= tolerance
  RowMatrix initial_policy;  // empty: uniform
  Eigen::VectorXd initial_law;  // law of s̄_0 for the returns; empty: InitialAugmentedLaw with uniform fillers
};

struct BpqlPolicyIterationResult {
  RowMatrix policy;                // the last π̄
  Eigen::MatrixXd beta_q;          // the critic of the policy before the last improvement
  std::vector<double> returns;     // J(π̄_k) at α, k = 0 (initial) .. iterations
  int iterations = 0;
  bool converged = false;
  double final_return = 0.0;       // J(π̄) at α
  double optimal_return = 0.0;     // J of the optimal augmented policy at α
};

/// Exact BPQL policy iteration: Q_β ← the exact critic of π̄_k (stationary weights),
/// π̄_{k+1}(a|s̄) ∝ exp(b(s̄)ᵀQ_β(·, a)/α) (the minimiser of equation (23)); each policy's
/// true return by exact evaluation, and the optimal augmented return for comparison.
/// Undefined entries of beta_q_sampled (pairs of zero stationary weight) count as 0.
Status BpqlPolicyIteration(const FiniteMdp& mdp, const AugmentedSpace& space,
                           const BpqlPolicyIterationOptions& options, BpqlPolicyIterationResult* result);

/// What exact BPQL policy iteration with `critic` at temperature `alpha` (> 0) reaches from
/// the uniform policy in at most 100 improvements: the plain return (alpha 0) of its last
/// policy from the augmented law `law`, J = law · V̄ (the filler steps before s̄_0 not
/// included), and the improvements it took. BpqlPolicyIteration's errors.
[[nodiscard]] Status BpqlPolicyIterationReturn(const FiniteMdp& mdp, const AugmentedSpace& space, BetaCritic critic,
                                               double alpha, const Eigen::VectorXd& law, double* value,
                                               int* iterations);

}  // namespace bpql
