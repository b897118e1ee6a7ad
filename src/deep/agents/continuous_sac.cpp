#include "agents/continuous_sac.hpp"

#include "agents/policy_head.hpp"
#include "agents/sac_core.hpp"

#include "bpql/deep/agents/policy.hpp"

namespace bpql::deep {

namespace {

class ContinuousSac final : public SacLosses {
 public:
  std::vector<int> ActorSizes(const AgentConfig& c, int actor_dim) const override {
    return Mlp::LayerSizes(actor_dim, c.hidden, 2 * c.act_dim);
  }
  std::vector<int> CriticSizes(const AgentConfig& c, int critic_dim) const override {
    return Mlp::LayerSizes(critic_dim + c.act_dim, c.hidden, 1);
  }
  float DefaultTargetEntropy(const AgentConfig& c) const override { return -static_cast<float>(c.act_dim); }

  void Prepare(const AgentConfig& c, int critic_dim, const SacNetworks& n) override {
    c_ = c;
    critic_dim_ = critic_dim;
    const int b = c.batch_size, a = c.act_dim;
    actor_cache_ = n.actor.MakeCache(b);
    next_actor_cache_ = n.actor.MakeCache(b);
    q1_cache_ = n.q1.MakeCache(b);
    q2_cache_ = n.q2.MakeCache(b);
    q1_target_cache_ = n.q1_target.MakeCache(b);
    q2_target_cache_ = n.q2_target.MakeCache(b);
    actor_one_ = n.actor.MakeCache(1);
    critic_in_ = Matrix::Zero(critic_dim + a, b);
    noise_ = Matrix::Zero(a, b);
    next_noise_ = Matrix::Zero(a, b);
    t_ = Matrix::Zero(a, b);
    log_prob_ = RowVector::Zero(b);
    target_ = RowVector::Zero(b);
    d_q1_ = Matrix::Zero(1, b);
    d_q2_ = Matrix::Zero(1, b);
    d_in1_ = Matrix::Zero(critic_dim + a, b);
    d_in2_ = Matrix::Zero(critic_dim + a, b);
    d_t_ = Matrix::Zero(a, b);
    d_log_prob_ = RowVector::Zero(b);
    d_actor_out_ = Matrix::Zero(2 * a, b);
    head_ = PolicyHead(a, false, c.log_scale_sum);
  }

  void Act(SacNetworks& n, const Matrix& input, bool deterministic, Rng& rng, float* action) override {
    n.actor.Forward(input, actor_one_);
    head_.Act(actor_one_.output(), deterministic, rng, action);
  }

  void Step(SacNetworks& n, const SacBatch& batch, Rng& rng, UpdateStats* stats) override {
    const int a = c_.act_dim;
    const float inv_b = 1.0f / static_cast<float>(c_.batch_size);
    const float alpha = stats->alpha;

    // Soft target: y = r + gamma (1 - done) (min_i Q_i^tar(s', a') - alpha log pi(a'|s̄')).
    // Both actor passes see the actor before this update's step, so they run side by side;
    // the noise is drawn in the order of the passes, as it always was.
    FillNormal(rng, &next_noise_);
    FillNormal(rng, &noise_);
    n.Twin([&](int i) {
      if (i == 0) n.actor.Forward(batch.next_actor_state, next_actor_cache_);
      else n.actor.Forward(batch.actor_state, actor_cache_);
    });
    SampleSquashedGaussian(next_actor_cache_.output(), next_noise_, c_.log_scale_sum, &t_, &log_prob_);
    critic_in_.topRows(critic_dim_) = batch.next_critic_state;
    critic_in_.bottomRows(a) = t_;
    // The twin critics are independent until their minimum: with two threads each runs on
    // its own thread, whole (no product is split), so the result is the same as on one.
    n.Twin([&](int i) { n.target_critic(i).Forward(critic_in_, target_cache(i)); });
    target_ = batch.reward.array() +
              c_.gamma * batch.not_terminated.array() *
                  (q1_target_cache_.output().row(0).array().min(q2_target_cache_.output().row(0).array()) -
                   alpha * log_prob_.array());

    // Critic step on 0.5 (Q_i(s, a) - y)^2.
    critic_in_.topRows(critic_dim_) = batch.critic_state;
    critic_in_.bottomRows(a) = batch.action;
    n.Twin([&](int i) {
      n.critic(i).Forward(critic_in_, critic_cache(i));
      critic_delta(i).row(0) = (critic_cache(i).output().row(0) - target_) * inv_b;
      n.critic(i).Backward(critic_cache(i), critic_delta(i), &n.critic_grad(i), nullptr);
      n.critic_adam(i).Step(n.critic(i).params(), n.critic_grad(i));
    });
    stats->critic_loss = 0.25f * static_cast<float>(c_.batch_size) * (d_q1_.squaredNorm() + d_q2_.squaredNorm());

    // Actor step on alpha log pi(a|s̄) - min_i Q_i(s, a), a reparameterised.
    SampleSquashedGaussian(actor_cache_.output(), noise_, c_.log_scale_sum, &t_, &log_prob_);
    critic_in_.bottomRows(a) = t_;
    n.Twin([&](int i) { n.critic(i).Forward(critic_in_, critic_cache(i)); });
    float min_q_sum = 0.0f;
    for (int b = 0; b < c_.batch_size; ++b) {
      const float v1 = q1_cache_.output()(0, b), v2 = q2_cache_.output()(0, b);
      const bool first = v1 <= v2;
      d_q1_(0, b) = first ? -inv_b : 0.0f;
      d_q2_(0, b) = first ? 0.0f : -inv_b;
      min_q_sum += first ? v1 : v2;
    }
    n.Twin([&](int i) { n.critic(i).Backward(critic_cache(i), critic_delta(i), nullptr, i == 0 ? &d_in1_ : &d_in2_); });
    d_t_ = d_in1_.bottomRows(a) + d_in2_.bottomRows(a);
    d_log_prob_.setConstant(alpha * inv_b);
    SquashedGaussianBackward(actor_cache_.output(), noise_, t_, d_t_, d_log_prob_, &d_actor_out_);
    n.actor.Backward(actor_cache_, d_actor_out_, &n.g_actor, nullptr);
    n.adam_actor.Step(n.actor.params(), n.g_actor);
    const float mean_log_prob = log_prob_.sum() * inv_b;
    stats->actor_loss = alpha * mean_log_prob - min_q_sum * inv_b;
    stats->entropy = -mean_log_prob;
  }

  double MacsPerSample(const SacNetworks& n) const override {
    const double ma = static_cast<double>(n.actor.MacsPerSample());
    const double mq = static_cast<double>(n.q1.MacsPerSample());
    const double first_q = static_cast<double>(n.q1.sizes()[0]) * n.q1.sizes()[1];
    const double first_a = static_cast<double>(n.actor.sizes()[0]) * n.actor.sizes()[1];
    return (ma + 2 * mq)                      // target: actor and two target critics
           + 2 * (3 * mq - first_q)           // critic forward and backward (no input grad)
           + (ma + 4 * mq + 2 * ma - first_a);  // actor: forward, critics fwd + input grad, backward
  }

 private:
  MlpCache& critic_cache(int i) { return i == 0 ? q1_cache_ : q2_cache_; }
  MlpCache& target_cache(int i) { return i == 0 ? q1_target_cache_ : q2_target_cache_; }
  Matrix& critic_delta(int i) { return i == 0 ? d_q1_ : d_q2_; }

  AgentConfig c_;
  int critic_dim_ = 0;
  MlpCache actor_cache_, next_actor_cache_, q1_cache_, q2_cache_, q1_target_cache_, q2_target_cache_, actor_one_;
  Matrix critic_in_, noise_, next_noise_, t_, d_q1_, d_q2_, d_in1_, d_in2_, d_t_, d_actor_out_;
  RowVector log_prob_, target_, d_log_prob_;
  PolicyHead head_;
};

}  // namespace

std::unique_ptr<SacLosses> MakeContinuousSacLosses() { return std::make_unique<ContinuousSac>(); }

}  // namespace bpql::deep
