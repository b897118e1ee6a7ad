#include "agents/discrete_agent.hpp"

#include <cmath>

#include "agents/agent_state.hpp"

namespace bpql::deep {

namespace {


int ArgMax(const float* v, int n) {
  int best = 0;
  for (int i = 1; i < n; ++i)
    if (v[i] > v[best]) best = i;
  return best;
}

// Column-wise softmax and log-softmax of logits (K x B).
void Softmax(const Matrix& logits, Matrix* p, Matrix* log_p) {
  for (Eigen::Index b = 0; b < logits.cols(); ++b) {
    const float m = logits.col(b).maxCoeff();
    const float log_z = m + std::log((logits.col(b).array() - m).exp().sum());
    log_p->col(b) = logits.col(b).array() - log_z;
    p->col(b) = log_p->col(b).array().exp();
  }
}

class DiscreteSacAgent final : public Agent {
 public:
  DiscreteSacAgent(const AgentConfig& c, Rng& rng)
      : c_(c),
        k_(c.act_dim),
        aug_dim_(c.obs_dim + c.delay * c.act_dim),
        actor_dim_(UsesAugmentedActor() ? aug_dim_ : c.obs_dim),
        critic_dim_(c.algorithm == Algorithm::kAugmentedSac ? aug_dim_ : c.obs_dim),
        target_entropy_(std::isnan(c.target_entropy) ? 0.5f * std::log(static_cast<float>(c.act_dim))
                                                     : c.target_entropy),
        replay_(UsesAugmentedActor() ? aug_dim_ : 0, c.algorithm == Algorithm::kAugmentedSac ? 0 : c.obs_dim,
                c.act_dim, c.replay_capacity),
        actor_(Mlp::LayerSizes(actor_dim_, c.hidden, k_)),
        q1_(Mlp::LayerSizes(critic_dim_, c.hidden, k_)),
        q2_(Mlp::LayerSizes(critic_dim_, c.hidden, k_)) {
    const float relu_gain = std::sqrt(2.0f);
    actor_.InitOrthogonal(rng, relu_gain, 0.01f);
    q1_.InitOrthogonal(rng, relu_gain, 1.0f);
    q2_.InitOrthogonal(rng, relu_gain, 1.0f);
    q1_target_ = q1_;
    q2_target_ = q2_;
    log_alpha_ = Vector::Constant(1, std::log(c.initial_alpha));
    g_log_alpha_ = Vector::Zero(1);
    adam_actor_ = Adam(actor_.num_params(), c.lr);
    adam_q1_ = Adam(q1_.num_params(), c.lr);
    adam_q2_ = Adam(q2_.num_params(), c.lr);
    adam_alpha_ = Adam(1, c.lr);
    g_actor_ = Vector::Zero(actor_.num_params());
    g_q1_ = Vector::Zero(q1_.num_params());
    g_q2_ = Vector::Zero(q2_.num_params());
    if (c.algorithm == Algorithm::kDelayedSac) {
      model_ = Mlp(Mlp::LayerSizes(c.obs_dim + k_, c.model_hidden, c.obs_dim));
      model_.InitOrthogonal(rng, relu_gain, 0.1f);
      adam_model_ = Adam(model_.num_params(), c.lr);
      g_model_ = Vector::Zero(model_.num_params());
      model_cache_ = model_.MakeCache(c.batch_size);
      model_one_ = model_.MakeCache(1);
      model_in_ = Matrix::Zero(c.obs_dim + k_, c.batch_size);
      model_d_ = Matrix::Zero(c.obs_dim, c.batch_size);
      predict_in_ = Matrix::Zero(c.obs_dim + k_, 1);
    }
    const int b = c.batch_size;
    replay_.MakeBatch(b, &batch_);
    actor_cache_ = actor_.MakeCache(b);
    q1_cache_ = q1_.MakeCache(b);
    q2_cache_ = q2_.MakeCache(b);
    q1_target_cache_ = q1_target_.MakeCache(b);
    q2_target_cache_ = q2_target_.MakeCache(b);
    actor_one_ = actor_.MakeCache(1);
    p_ = Matrix::Zero(k_, b);
    log_p_ = Matrix::Zero(k_, b);
    g_ = Matrix::Zero(k_, b);
    d_q1_ = Matrix::Zero(k_, b);
    d_q2_ = Matrix::Zero(k_, b);
    d_logits_ = Matrix::Zero(k_, b);
    target_ = RowVector::Zero(b);
    taken_.assign(static_cast<std::size_t>(b), 0);
    act_in_ = Matrix::Zero(actor_dim_, 1);
    p_one_ = Matrix::Zero(k_, 1);
    log_p_one_ = Matrix::Zero(k_, 1);
  }

  Algorithm algorithm() const override { return c_.algorithm; }
  const AgentConfig& config() const override { return c_; }
  long replay_size() const override { return replay_.size(); }

  void Act(const TemporaryBuffer& buffer, bool deterministic, Rng& rng, float* action) override {
    const int n = c_.obs_dim;
    if (UsesAugmentedActor()) {
      act_in_.col(0) = Eigen::Map<const Vector>(buffer.augmented_state(), aug_dim_);
    } else if (c_.algorithm == Algorithm::kDelayedSac) {
      predict_in_.col(0).head(n) = Eigen::Map<const Vector>(buffer.latest_state(), n);
      for (int i = 0; i < c_.delay; ++i) {
        predict_in_.col(0).tail(k_) = Eigen::Map<const Vector>(buffer.pending_action(i), k_);
        model_.Forward(predict_in_, model_one_);
        predict_in_.col(0).head(n) += model_one_.output().col(0);
      }
      act_in_.col(0) = predict_in_.col(0).head(n);
    } else {
      act_in_.col(0) = Eigen::Map<const Vector>(buffer.latest_state(), n);
    }
    actor_.Forward(act_in_, actor_one_);
    int index;
    if (deterministic) {
      index = ArgMax(actor_one_.output().data(), k_);
    } else {
      Softmax(actor_one_.output(), &p_one_, &log_p_one_);
      index = rng.Categorical(p_one_.data(), k_);
    }
    for (int i = 0; i < k_; ++i) action[i] = i == index ? 1.0f : 0.0f;
  }

  void Observe(const AgentStep& s) override {
    const ExpandedTransition* t = s.tuple;
    switch (c_.algorithm) {
      case Algorithm::kBpql:
        if (t != nullptr)
          replay_.Add(t->augmented_state, t->state, t->action, t->reward, t->terminated, t->next_augmented_state,
                      t->next_state);
        break;
      case Algorithm::kAugmentedSac:
        if (t != nullptr)
          replay_.Add(t->augmented_state, nullptr, t->action, t->reward, t->terminated, t->next_augmented_state,
                      nullptr);
        break;
      case Algorithm::kDelayedSac:
      case Algorithm::kSac:
        if (t != nullptr)
          replay_.Add(nullptr, t->state, t->action, t->reward, t->terminated, nullptr, t->next_state);
        break;
      case Algorithm::kNormalSac:
        replay_.Add(nullptr, s.observed_state, s.action, s.reward, s.terminated, nullptr, s.next_observed_state);
        break;
    }
  }

  UpdateStats Update(Rng& rng) override {
    UpdateStats stats;
    const int batch = c_.batch_size;
    const float inv_b = 1.0f / static_cast<float>(batch);
    replay_.Sample(rng, &batch_);
    const bool has_actor = UsesAugmentedActor(), has_critic = c_.algorithm != Algorithm::kAugmentedSac;
    const Matrix& actor_state = has_actor ? batch_.actor_state : batch_.critic_state;
    const Matrix& next_actor_state = has_actor ? batch_.next_actor_state : batch_.next_critic_state;
    const Matrix& critic_state = has_critic ? batch_.critic_state : batch_.actor_state;
    const Matrix& next_critic_state = has_critic ? batch_.next_critic_state : batch_.next_actor_state;
    const float alpha = std::exp(log_alpha_[0]);
    stats.alpha = alpha;

    // Soft target with the exact expectation over a': sum_a' pi (min Q^tar - alpha log pi).
    actor_.Forward(next_actor_state, actor_cache_);
    Softmax(actor_cache_.output(), &p_, &log_p_);
    q1_target_.Forward(next_critic_state, q1_target_cache_);
    q2_target_.Forward(next_critic_state, q2_target_cache_);
    g_ = q1_target_cache_.output().cwiseMin(q2_target_cache_.output()) - alpha * log_p_;
    target_ = batch_.reward.array() +
              c_.gamma * batch_.not_terminated.array() * (p_.array() * g_.array()).colwise().sum();

    // Critic step on 0.5 (Q_i(s, a_taken) - y)^2.
    q1_.Forward(critic_state, q1_cache_);
    q2_.Forward(critic_state, q2_cache_);
    d_q1_.setZero();
    d_q2_.setZero();
    float loss = 0.0f;
    for (int b = 0; b < batch; ++b) {
      const int a = ArgMax(batch_.action.col(b).data(), k_);
      taken_[static_cast<std::size_t>(b)] = a;
      const float e1 = q1_cache_.output()(a, b) - target_[b], e2 = q2_cache_.output()(a, b) - target_[b];
      d_q1_(a, b) = e1 * inv_b;
      d_q2_(a, b) = e2 * inv_b;
      loss += 0.25f * (e1 * e1 + e2 * e2);
    }
    stats.critic_loss = loss * inv_b;
    q1_.Backward(q1_cache_, d_q1_, &g_q1_, nullptr);
    q2_.Backward(q2_cache_, d_q2_, &g_q2_, nullptr);
    adam_q1_.Step(q1_.params(), g_q1_);
    adam_q2_.Step(q2_.params(), g_q2_);

    // Actor step on sum_a pi(a|s̄) (alpha log pi(a|s̄) - min_i Q_i(s, a)).
    actor_.Forward(actor_state, actor_cache_);
    Softmax(actor_cache_.output(), &p_, &log_p_);
    q1_.Forward(critic_state, q1_cache_);
    q2_.Forward(critic_state, q2_cache_);
    g_ = alpha * log_p_ - q1_cache_.output().cwiseMin(q2_cache_.output());
    float actor_loss = 0.0f, entropy = 0.0f;
    for (int b = 0; b < batch; ++b) {
      const float inner = p_.col(b).dot(g_.col(b));
      actor_loss += inner;
      entropy -= p_.col(b).dot(log_p_.col(b));
      // d/dz_k of sum_a p_a g_a with p = softmax(z) (g held fixed; its log-p part adds
      // alpha * sum_a p_a d log p_a = 0).
      d_logits_.col(b) = (p_.col(b).array() * (g_.col(b).array() - inner)) * inv_b;
    }
    actor_.Backward(actor_cache_, d_logits_, &g_actor_, nullptr);
    adam_actor_.Step(actor_.params(), g_actor_);
    stats.actor_loss = actor_loss * inv_b;
    stats.entropy = entropy * inv_b;

    // Temperature step on -log_alpha (target entropy - H).
    g_log_alpha_[0] = stats.entropy - target_entropy_;
    adam_alpha_.Step(log_alpha_, g_log_alpha_);

    if (c_.algorithm == Algorithm::kDelayedSac) {
      const int n = c_.obs_dim;
      model_in_.topRows(n) = batch_.critic_state;
      model_in_.bottomRows(k_) = batch_.action;
      model_.Forward(model_in_, model_cache_);
      model_d_ = (model_cache_.output() - (batch_.next_critic_state - batch_.critic_state)) * inv_b;
      stats.model_loss = 0.5f * model_d_.squaredNorm() * static_cast<float>(batch);
      model_.Backward(model_cache_, model_d_, &g_model_, nullptr);
      adam_model_.Step(model_.params(), g_model_);
    }
    q1_target_.PolyakUpdate(q1_, c_.polyak);
    q2_target_.PolyakUpdate(q2_, c_.polyak);
    (void)rng;
    return stats;
  }

  // Save only reads the parts; one list serves both directions.
  Status Save(const std::string& dir) const override { return SaveAgentState(dir, const_cast<DiscreteSacAgent*>(this)->Parts()); }
  Status Load(const std::string& dir) override { return LoadAgentState(dir, Parts()); }

  Status SaveReplay(const std::string& path) const override { return replay_.Save(path); }
  Status LoadReplay(const std::string& path) override { return replay_.Load(path); }

  double FlopsPerUpdate() const override {
    const double ma = static_cast<double>(actor_.MacsPerSample());
    const double mq = static_cast<double>(q1_.MacsPerSample());
    const double first_q = static_cast<double>(q1_.sizes()[0]) * q1_.sizes()[1];
    const double first_a = static_cast<double>(actor_.sizes()[0]) * actor_.sizes()[1];
    const double macs = (ma + 2 * mq) + 2 * (3 * mq - first_q) + (ma + 2 * mq + 2 * ma - first_a);
    return 2.0 * macs * c_.batch_size;
  }

 private:
  AgentParts Parts() {
    const bool model = c_.algorithm == Algorithm::kDelayedSac;
    return {&actor_,     &q1_,     &q2_,     &q1_target_,  &q2_target_, model ? &model_ : nullptr,
            &adam_actor_, &adam_q1_, &adam_q2_, &adam_alpha_, model ? &adam_model_ : nullptr, &log_alpha_};
  }
  bool UsesAugmentedActor() const {
    return c_.algorithm == Algorithm::kBpql || c_.algorithm == Algorithm::kAugmentedSac;
  }

  AgentConfig c_;
  int k_, aug_dim_, actor_dim_, critic_dim_;
  float target_entropy_;
  ReplayMemory replay_;
  ReplayMemory::Batch batch_;
  Mlp actor_, q1_, q2_, q1_target_, q2_target_, model_;
  Adam adam_actor_, adam_q1_, adam_q2_, adam_alpha_, adam_model_;
  Vector g_actor_, g_q1_, g_q2_, g_model_, log_alpha_, g_log_alpha_;
  MlpCache actor_cache_, q1_cache_, q2_cache_, q1_target_cache_, q2_target_cache_, actor_one_, model_cache_,
      model_one_;
  Matrix p_, log_p_, g_, d_q1_, d_q2_, d_logits_, act_in_, p_one_, log_p_one_, model_in_, model_d_, predict_in_;
  RowVector target_;
  std::vector<int> taken_;
};

}  // namespace

std::unique_ptr<Agent> MakeDiscreteSacAgent(const AgentConfig& config, Rng& rng) {
  return std::make_unique<DiscreteSacAgent>(config, rng);
}

}  // namespace bpql::deep
