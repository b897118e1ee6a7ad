#include "agents/policy_head.hpp"

#include "agents/discrete_sac.hpp"
#include "bpql/deep/agents/policy.hpp"

namespace bpql::deep {

PolicyHead::PolicyHead(int act_dim, bool discrete, float log_scale_sum)
    : act_dim_(act_dim), discrete_(discrete), log_scale_sum_(log_scale_sum) {
  if (discrete) {
    p_ = Matrix::Zero(act_dim, 1);
    log_p_ = Matrix::Zero(act_dim, 1);
  } else {
    noise_ = Matrix::Zero(act_dim, 1);
    t_ = Matrix::Zero(act_dim, 1);
    log_prob_ = RowVector::Zero(1);
  }
}

void PolicyHead::Act(const Matrix& actor_out, bool deterministic, Rng& rng, float* action) {
  if (discrete_) {
    int index;
    if (deterministic) {
      index = ArgMax(actor_out.data(), act_dim_);
    } else {
      Softmax(actor_out, &p_, &log_p_);
      index = rng.Categorical(p_.data(), act_dim_);
    }
    for (int i = 0; i < act_dim_; ++i) action[i] = i == index ? 1.0f : 0.0f;
    return;
  }
  if (deterministic) {
    MeanSquashedAction(actor_out, &t_);
  } else {
    FillNormal(rng, &noise_);
    SampleSquashedGaussian(actor_out, noise_, log_scale_sum_, &t_, &log_prob_);
  }
  for (int i = 0; i < act_dim_; ++i) action[i] = t_(i, 0);
}

}  // namespace bpql::deep
