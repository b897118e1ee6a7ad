#include "agents/discrete_sac.hpp"

#include <cmath>

#include "agents/policy_head.hpp"
#include "agents/sac_core.hpp"

namespace bpql::deep {

void Softmax(const Matrix& logits, Matrix* p, Matrix* log_p) {
  for (Eigen::Index b = 0; b < logits.cols(); ++b) {
    const float m = logits.col(b).maxCoeff();
    const float log_z = m + std::log((logits.col(b).array() - m).exp().sum());
    log_p->col(b) = logits.col(b).array() - log_z;
    p->col(b) = log_p->col(b).array().exp();
  }
}

int ArgMax(const float* v, int n) {
  int best = 0;
  for (int i = 1; i < n; ++i)
    if (v[i] > v[best]) best = i;
  return best;
}

namespace {

class DiscreteSac final : public SacLosses {
 public:
  std::vector<int> ActorSizes(const AgentConfig& c, int actor_dim) const override {
    return Mlp::LayerSizes(actor_dim, c.hidden, c.act_dim);
  }
  std::vector<int> CriticSizes(const AgentConfig& c, int critic_dim) const override {
    return Mlp::LayerSizes(critic_dim, c.hidden, c.act_dim);
  }
  float DefaultTargetEntropy(const AgentConfig& c) const override {
    return 0.5f * std::log(static_cast<float>(c.act_dim));
  }

  void Prepare(const AgentConfig& c, int, const SacNetworks& n) override {
    c_ = c;
    k_ = c.act_dim;
    const int b = c.batch_size;
    actor_cache_ = n.actor.MakeCache(b);
    q1_cache_ = n.q1.MakeCache(b);
    q2_cache_ = n.q2.MakeCache(b);
    q1_target_cache_ = n.q1_target.MakeCache(b);
    q2_target_cache_ = n.q2_target.MakeCache(b);
    actor_one_ = n.actor.MakeCache(1);
    p_ = Matrix::Zero(k_, b);
    log_p_ = Matrix::Zero(k_, b);
    g_ = Matrix::Zero(k_, b);
    d_q1_ = Matrix::Zero(k_, b);
    d_q2_ = Matrix::Zero(k_, b);
    d_logits_ = Matrix::Zero(k_, b);
    target_ = RowVector::Zero(b);
    head_ = PolicyHead(k_, true, 0.0f);
  }

  void Act(SacNetworks& n, const Matrix& input, bool deterministic, Rng& rng, float* action) override {
    n.actor.Forward(input, actor_one_);
    head_.Act(actor_one_.output(), deterministic, rng, action);
  }

  void Step(SacNetworks& n, const SacBatch& batch, Rng&, UpdateStats* stats) override {
    const int size = c_.batch_size;
    const float inv_b = 1.0f / static_cast<float>(size);
    const float alpha = stats->alpha;

    // Soft target with the exact expectation over a': sum_a' pi (min Q^tar - alpha log pi).
    n.actor.Forward(batch.next_actor_state, actor_cache_);
    Softmax(actor_cache_.output(), &p_, &log_p_);
    n.q1_target.Forward(batch.next_critic_state, q1_target_cache_);
    n.q2_target.Forward(batch.next_critic_state, q2_target_cache_);
    g_ = q1_target_cache_.output().cwiseMin(q2_target_cache_.output()) - alpha * log_p_;
    target_ = batch.reward.array() +
              c_.gamma * batch.not_terminated.array() * (p_.array() * g_.array()).colwise().sum();

    // Critic step on 0.5 (Q_i(s, a_taken) - y)^2.
    n.q1.Forward(batch.critic_state, q1_cache_);
    n.q2.Forward(batch.critic_state, q2_cache_);
    d_q1_.setZero();
    d_q2_.setZero();
    float loss = 0.0f;
    for (int b = 0; b < size; ++b) {
      const int a = ArgMax(batch.action.col(b).data(), k_);
      const float e1 = q1_cache_.output()(a, b) - target_[b], e2 = q2_cache_.output()(a, b) - target_[b];
      d_q1_(a, b) = e1 * inv_b;
      d_q2_(a, b) = e2 * inv_b;
      loss += 0.25f * (e1 * e1 + e2 * e2);
    }
    stats->critic_loss = loss * inv_b;
    n.q1.Backward(q1_cache_, d_q1_, &n.g_q1, nullptr);
    n.q2.Backward(q2_cache_, d_q2_, &n.g_q2, nullptr);
    n.adam_q1.Step(n.q1.params(), n.g_q1);
    n.adam_q2.Step(n.q2.params(), n.g_q2);

    // Actor step on sum_a pi(a|s̄) (alpha log pi(a|s̄) - min_i Q_i(s, a)).
    n.actor.Forward(batch.actor_state, actor_cache_);
    Softmax(actor_cache_.output(), &p_, &log_p_);
    n.q1.Forward(batch.critic_state, q1_cache_);
    n.q2.Forward(batch.critic_state, q2_cache_);
    g_ = alpha * log_p_ - q1_cache_.output().cwiseMin(q2_cache_.output());
    float actor_loss = 0.0f, entropy = 0.0f;
    for (int b = 0; b < size; ++b) {
      const float inner = p_.col(b).dot(g_.col(b));
      actor_loss += inner;
      entropy -= p_.col(b).dot(log_p_.col(b));
      // d/dz_k of sum_a p_a g_a with p = softmax(z) (g held fixed; its log-p part adds
      // alpha * sum_a p_a d log p_a = 0).
      d_logits_.col(b) = (p_.col(b).array() * (g_.col(b).array() - inner)) * inv_b;
    }
    n.actor.Backward(actor_cache_, d_logits_, &n.g_actor, nullptr);
    n.adam_actor.Step(n.actor.params(), n.g_actor);
    stats->actor_loss = actor_loss * inv_b;
    stats->entropy = entropy * inv_b;
  }

  double MacsPerSample(const SacNetworks& n) const override {
    const double ma = static_cast<double>(n.actor.MacsPerSample());
    const double mq = static_cast<double>(n.q1.MacsPerSample());
    const double first_q = static_cast<double>(n.q1.sizes()[0]) * n.q1.sizes()[1];
    const double first_a = static_cast<double>(n.actor.sizes()[0]) * n.actor.sizes()[1];
    // Target, critic forward and backward, actor (critics forward only: the expectation over
    // actions needs no input gradient).
    return (ma + 2 * mq) + 2 * (3 * mq - first_q) + (ma + 2 * mq + 2 * ma - first_a);
  }

 private:
  AgentConfig c_;
  int k_ = 0;
  MlpCache actor_cache_, q1_cache_, q2_cache_, q1_target_cache_, q2_target_cache_, actor_one_;
  Matrix p_, log_p_, g_, d_q1_, d_q2_, d_logits_;
  PolicyHead head_;
  RowVector target_;
};

}  // namespace

std::unique_ptr<SacLosses> MakeDiscreteSacLosses() { return std::make_unique<DiscreteSac>(); }

}  // namespace bpql::deep
