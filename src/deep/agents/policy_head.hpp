// Internal: one action from an actor's output for one state, as every agent acts (the SAC
// actor of the continuous and discrete losses, and VDPO's delayed actor): the work arrays are
// made once, so acting allocates nothing.
#pragma once

#include "bpql/deep/nn/mlp.hpp"

namespace bpql::deep {

class PolicyHead {
 public:
  PolicyHead() = default;
  /// For `act_dim` continuous components (a tanh-squashed Gaussian; `log_scale_sum` as in
  /// SampleSquashedGaussian) or, when `discrete`, `act_dim` actions (a softmax of logits).
  PolicyHead(int act_dim, bool discrete, float log_scale_sum);

  /// Writes the action for `actor_out` (2A x 1, or K x 1 logits): deterministic, tanh(mu) or
  /// the arg-max (one-hot); otherwise one standard normal per component drawn from `rng`
  /// (reparameterised), or one categorical draw from the softmax (one-hot).
  void Act(const Matrix& actor_out, bool deterministic, Rng& rng, float* action);

 private:
  int act_dim_ = 0;
  bool discrete_ = false;
  float log_scale_sum_ = 0.0f;
  Matrix noise_, t_, p_, log_p_;
  RowVector log_prob_;
};

}  // namespace bpql::deep
