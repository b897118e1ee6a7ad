// Internal: VDPO's behaviour-cloning loss (vdpo.cpp, docs/vdpo.md), a function of the two
// actors' outputs so that its gradient can be checked on its own.
#pragma once

#include "bpql/deep/nn/mlp.hpp"

namespace bpql::deep {

/// The behaviour-cloning loss of VDPO's delayed actor: the mean over the B columns of
/// KL(pi_delayed(. | column b) || pi_ref(. | column b)), with `delayed_out` and
/// `reference_out` the two actors' outputs for the same minibatch (same shape), and its
/// gradient with respect to `delayed_out` (the reference is a fixed target), written to
/// `d_delayed_out` (same shape; overwritten).
///
/// Continuous (discrete = false): each output is 2A x B, the mean mu and the raw log standard
/// deviation of A independent Gaussians (policy.hpp; the log std is clamped to [kLogStdMin,
/// kLogStdMax] as when acting). The KL of two tanh-squashed Gaussians equals that of the
/// Gaussians before the squashing (the same invertible map on both), so per column it is
///   sum_i [ l_r,i - l_d,i + (exp(2 l_d,i) + (mu_d,i - mu_r,i)^2) / (2 exp(2 l_r,i)) - 1/2 ],
/// l the clamped log std. Where the delayed actor's raw log std is clamped its gradient is 0.
/// Discrete (discrete = true): each output is K x B logits of a softmax policy, and the KL is
/// sum_k p_d,k (log p_d,k - log p_r,k), computed exactly.
/// Precondition: the shapes agree (2A x B or K x B, B >= 1). Allocation-free for the
/// continuous case; the discrete case uses `scratch` (4 matrices, K x B when allocation-free
/// calls are wanted; resized otherwise).
float BehaviourCloningLoss(bool discrete, const Matrix& delayed_out, const Matrix& reference_out, Matrix* d_delayed_out,
                           Matrix scratch[4]);

}  // namespace bpql::deep
