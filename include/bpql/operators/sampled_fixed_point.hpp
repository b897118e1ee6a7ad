// The fixed point of BPQL's SAMPLED critic loss (equation (24)) in the tabular case.
//
// A beta critic table Q(s, a) trained on tuples (s̄_t, s_t, a_t, r_t, s̄_{t+1}, s_{t+1}) with
// target r_t + γ sum_a' π̄(a'|s̄_{t+1})(Q(s_{t+1}, a') - α log π̄(a'|s̄_{t+1})) converges to
//   Q(s, a) = R(s, a) + γ E[ sum_a' π̄(a'|s̄_{t+1})(Q(s_{t+1}, a') - α log π̄) | s_t = s, a_t = a ]
// under the stationary joint law of the tuple. The belief projection of equation (18)
// instead fits E_b[Q] to the target's expectation given s̄_t: the two differ because the
// sampled loss regresses on s_t (the square of an expectation against the expectation of
// a square), so both are computed.
#pragma once

#include <vector>

#include "bpql/delay/augmented.hpp"

namespace bpql {

struct SampledBetaQ {
  Eigen::MatrixXd q;       // n x m; NaN where undefined
  Eigen::MatrixXd weight;  // c(s, a) = sum_s̄ ρ(s̄) π̄(a|s̄) b(s̄)[s], the stationary law of (s_t, a_t)
  Eigen::Matrix<bool, Eigen::Dynamic, Eigen::Dynamic> defined;  // c(s, a) > 0
  double bellman_residual = 0.0;  // max |Q - (R + γ(KQ) + γα h)| over defined pairs
};

/// Exact fixed point, in O(j b n m²) time: the joint law is accumulated per (s̄_t, s_{t+1-d},
/// a_t) with the partial belief e_{s_{t+1-d}} P_{a_2} ... P_{a_d} of s_t, then the
/// (defined pairs) x (defined pairs) linear system is solved densely.
/// `stationary` must be the stationary law of the augmented chain under `policy`.
Status SolveBetaQSampled(const FiniteMdp& mdp, const AugmentedSpace& space, const RowMatrix& policy,
                         const Eigen::VectorXd& stationary, double alpha, SampledBetaQ* result);

/// The final step shared by the explicit and the matrix-free paths: given the stationary
/// statistics weight(s, a) = c(s, a), accumulated[a](s, a') = E[1{s_t=s, a_t=a} π̄(a'|s̄_{t+1})]
/// and entropy_next(s, a) = E[1{s_t=s, a_t=a} H(s̄_{t+1})], solves the linear system on the
/// defined pairs. With delay_zero the successor's policy row is policy(s_{t+1}, ·) itself.
Status SolveBetaQSampledFromStatistics(const FiniteMdp& mdp, bool delay_zero, const Eigen::MatrixXd& weight,
                                       const std::vector<Eigen::MatrixXd>& accumulated,
                                       const Eigen::MatrixXd& entropy_next, const RowMatrix& policy, double alpha,
                                       SampledBetaQ* result);

}  // namespace bpql
