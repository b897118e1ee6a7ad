#include "bpql/deep/agents/agent.hpp"

#include "bpql/deep/nn/parallel.hpp"
#include "agents/agent_state.hpp"
#include "agents/discrete_agent.hpp"

#include <cmath>

namespace bpql::deep {

Status ParseAlgorithm(const std::string& name, Algorithm* algorithm) {
  if (name == "bpql") *algorithm = Algorithm::kBpql;
  else if (name == "augmented-sac") *algorithm = Algorithm::kAugmentedSac;
  else if (name == "normal-sac") *algorithm = Algorithm::kNormalSac;
  else if (name == "delayed-sac") *algorithm = Algorithm::kDelayedSac;
  else if (name == "sac") *algorithm = Algorithm::kSac;
  else
    return Status::InvalidArgument("unknown algorithm '" + name +
                                   "' (bpql, augmented-sac, normal-sac, delayed-sac, sac)");
  return Status::Ok();
}

std::string AlgorithmName(Algorithm algorithm) {
  switch (algorithm) {
    case Algorithm::kBpql: return "bpql";
    case Algorithm::kAugmentedSac: return "augmented-sac";
    case Algorithm::kNormalSac: return "normal-sac";
    case Algorithm::kDelayedSac: return "delayed-sac";
    case Algorithm::kSac: return "sac";
  }
  return "?";
}

namespace {


class SacAgent final : public Agent {
 public:
  SacAgent(const AgentConfig& c, Rng& rng)
      : c_(c),
        aug_dim_(c.obs_dim + c.delay * c.act_dim),
        actor_dim_(UsesAugmentedActor() ? aug_dim_ : c.obs_dim),
        critic_dim_(c.algorithm == Algorithm::kAugmentedSac ? aug_dim_ : c.obs_dim),
        target_entropy_(std::isnan(c.target_entropy) ? -static_cast<float>(c.act_dim) : c.target_entropy),
        replay_(c.algorithm == Algorithm::kBpql || c.algorithm == Algorithm::kAugmentedSac ? aug_dim_ : 0,
                c.algorithm == Algorithm::kAugmentedSac ? 0 : c.obs_dim, c.act_dim, c.replay_capacity),
        actor_(Mlp::LayerSizes(actor_dim_, c.hidden, 2 * c.act_dim)),
        q1_(Mlp::LayerSizes(critic_dim_ + c.act_dim, c.hidden, 1)),
        q2_(Mlp::LayerSizes(critic_dim_ + c.act_dim, c.hidden, 1)) {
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
      model_ = Mlp(Mlp::LayerSizes(c.obs_dim + c.act_dim, c.model_hidden, c.obs_dim));
      model_.InitOrthogonal(rng, relu_gain, 0.1f);
      adam_model_ = Adam(model_.num_params(), c.lr);
      g_model_ = Vector::Zero(model_.num_params());
      model_cache_ = model_.MakeCache(c.batch_size);
      model_one_ = model_.MakeCache(1);
      model_in_ = Matrix::Zero(c.obs_dim + c.act_dim, c.batch_size);
      model_d_ = Matrix::Zero(c.obs_dim, c.batch_size);
      predict_in_ = Matrix::Zero(c.obs_dim + c.act_dim, 1);
    }
    const int b = c.batch_size, a = c.act_dim;
    replay_.MakeBatch(b, &batch_);
    actor_cache_ = actor_.MakeCache(b);
    next_actor_cache_ = actor_.MakeCache(b);
    q1_cache_ = q1_.MakeCache(b);
    q2_cache_ = q2_.MakeCache(b);
    q1_target_cache_ = q1_target_.MakeCache(b);
    q2_target_cache_ = q2_target_.MakeCache(b);
    actor_one_ = actor_.MakeCache(1);
    critic_in_ = Matrix::Zero(critic_dim_ + a, b);
    noise_ = Matrix::Zero(a, b);
    next_noise_ = Matrix::Zero(a, b);
    t_ = Matrix::Zero(a, b);
    log_prob_ = RowVector::Zero(b);
    target_ = RowVector::Zero(b);
    d_q1_ = Matrix::Zero(1, b);
    d_q2_ = Matrix::Zero(1, b);
    d_in1_ = Matrix::Zero(critic_dim_ + a, b);
    d_in2_ = Matrix::Zero(critic_dim_ + a, b);
    d_t_ = Matrix::Zero(a, b);
    d_log_prob_ = RowVector::Zero(b);
    d_actor_out_ = Matrix::Zero(2 * a, b);
    act_in_ = Matrix::Zero(actor_dim_, 1);
    noise_one_ = Matrix::Zero(a, 1);
    t_one_ = Matrix::Zero(a, 1);
    log_prob_one_ = RowVector::Zero(1);
  }

  Algorithm algorithm() const override { return c_.algorithm; }
  const AgentConfig& config() const override { return c_; }
  long replay_size() const override { return replay_.size(); }

  void Act(const TemporaryBuffer& buffer, bool deterministic, Rng& rng, float* action) override {
    const int n = c_.obs_dim;
    if (UsesAugmentedActor()) {
      act_in_.col(0) = Eigen::Map<const Vector>(buffer.augmented_state(), aug_dim_);
    } else if (c_.algorithm == Algorithm::kDelayedSac) {
      // Roll the forward model through the pending actions c_{j-d}, ..., c_{j-1}.
      predict_in_.col(0).head(n) = Eigen::Map<const Vector>(buffer.latest_state(), n);
      for (int i = 0; i < c_.delay; ++i) {
        predict_in_.col(0).tail(c_.act_dim) = Eigen::Map<const Vector>(buffer.pending_action(i), c_.act_dim);
        model_.Forward(predict_in_, model_one_);
        predict_in_.col(0).head(n) += model_one_.output().col(0);
      }
      act_in_.col(0) = predict_in_.col(0).head(n);
    } else {
      act_in_.col(0) = Eigen::Map<const Vector>(buffer.latest_state(), n);
    }
    actor_.Forward(act_in_, actor_one_);
    if (deterministic) {
      MeanSquashedAction(actor_one_.output(), &t_one_);
    } else {
      FillNormal(rng, &noise_one_);
      SampleSquashedGaussian(actor_one_.output(), noise_one_, c_.log_scale_sum, &t_one_, &log_prob_one_);
    }
    for (int i = 0; i < c_.act_dim; ++i) action[i] = t_one_(i, 0);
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
    const int a = c_.act_dim;
    const float inv_b = 1.0f / static_cast<float>(c_.batch_size);
    replay_.Sample(rng, &batch_);
    const Matrix& actor_state = replay_has_actor() ? batch_.actor_state : batch_.critic_state;
    const Matrix& next_actor_state = replay_has_actor() ? batch_.next_actor_state : batch_.next_critic_state;
    const Matrix& critic_state = replay_has_critic() ? batch_.critic_state : batch_.actor_state;
    const Matrix& next_critic_state = replay_has_critic() ? batch_.next_critic_state : batch_.next_actor_state;
    const float alpha = std::exp(log_alpha_[0]);
    stats.alpha = alpha;

    // Soft target: y = r + gamma (1 - done) (min_i Q_i^tar(s', a') - alpha log pi(a'|s̄')).
    // Both actor passes see the actor before this update's step, so they run side by side;
    // the noise is drawn in the order of the passes, as it always was.
    FillNormal(rng, &next_noise_);
    FillNormal(rng, &noise_);
    Twin([&](int i) {
      if (i == 0) actor_.Forward(next_actor_state, next_actor_cache_);
      else actor_.Forward(actor_state, actor_cache_);
    });
    SampleSquashedGaussian(next_actor_cache_.output(), next_noise_, c_.log_scale_sum, &t_, &log_prob_);
    critic_in_.topRows(critic_dim_) = next_critic_state;
    critic_in_.bottomRows(a) = t_;
    // The twin critics are independent until their minimum: with two threads each runs on
    // its own thread, whole (no product is split), so the result is the same as on one.
    Twin([&](int i) { target_critic(i).Forward(critic_in_, target_cache(i)); });
    target_ = batch_.reward.array() +
              c_.gamma * batch_.not_terminated.array() *
                  (q1_target_cache_.output().row(0).array().min(q2_target_cache_.output().row(0).array()) -
                   alpha * log_prob_.array());

    // Critic step on 0.5 (Q_i(s, a) - y)^2.
    critic_in_.topRows(critic_dim_) = critic_state;
    critic_in_.bottomRows(a) = batch_.action;
    Twin([&](int i) {
      critic(i).Forward(critic_in_, critic_cache(i));
      critic_delta(i).row(0) = (critic_cache(i).output().row(0) - target_) * inv_b;
      critic(i).Backward(critic_cache(i), critic_delta(i), &critic_grad(i), nullptr);
      critic_adam(i).Step(critic(i).params(), critic_grad(i));
    });
    stats.critic_loss = 0.25f * static_cast<float>(c_.batch_size) * (d_q1_.squaredNorm() + d_q2_.squaredNorm());

    // Actor step on alpha log pi(a|s̄) - min_i Q_i(s, a), a reparameterised.
    SampleSquashedGaussian(actor_cache_.output(), noise_, c_.log_scale_sum, &t_, &log_prob_);
    critic_in_.bottomRows(a) = t_;
    Twin([&](int i) { critic(i).Forward(critic_in_, critic_cache(i)); });
    float min_q_sum = 0.0f;
    for (int b = 0; b < c_.batch_size; ++b) {
      const float v1 = q1_cache_.output()(0, b), v2 = q2_cache_.output()(0, b);
      const bool first = v1 <= v2;
      d_q1_(0, b) = first ? -inv_b : 0.0f;
      d_q2_(0, b) = first ? 0.0f : -inv_b;
      min_q_sum += first ? v1 : v2;
    }
    Twin([&](int i) { critic(i).Backward(critic_cache(i), critic_delta(i), nullptr, i == 0 ? &d_in1_ : &d_in2_); });
    d_t_ = d_in1_.bottomRows(a) + d_in2_.bottomRows(a);
    d_log_prob_.setConstant(alpha * inv_b);
    SquashedGaussianBackward(actor_cache_.output(), noise_, t_, d_t_, d_log_prob_, &d_actor_out_);
    actor_.Backward(actor_cache_, d_actor_out_, &g_actor_, nullptr);
    adam_actor_.Step(actor_.params(), g_actor_);
    const float mean_log_prob = log_prob_.sum() * inv_b;
    stats.actor_loss = alpha * mean_log_prob - min_q_sum * inv_b;
    stats.entropy = -mean_log_prob;

    // Temperature step on -log_alpha (log pi + target entropy).
    g_log_alpha_[0] = -(mean_log_prob + target_entropy_);
    adam_alpha_.Step(log_alpha_, g_log_alpha_);

    if (c_.algorithm == Algorithm::kDelayedSac) stats.model_loss = ModelStep();

    Twin([&](int i) { target_critic(i).PolyakUpdate(critic(i), c_.polyak); });
    return stats;
  }

  // Save only reads the parts; one list serves both directions.
  Status Save(const std::string& dir) const override { return SaveAgentState(dir, const_cast<SacAgent*>(this)->Parts()); }
  Status Load(const std::string& dir) override { return LoadAgentState(dir, Parts()); }

  Status SaveReplay(const std::string& path) const override { return replay_.Save(path); }
  Status LoadReplay(const std::string& path) override { return replay_.Load(path); }

  double FlopsPerUpdate() const override {
    const double ma = static_cast<double>(actor_.MacsPerSample());
    const double mq = static_cast<double>(q1_.MacsPerSample());
    const double first_q = static_cast<double>(q1_.sizes()[0]) * q1_.sizes()[1];
    const double first_a = static_cast<double>(actor_.sizes()[0]) * actor_.sizes()[1];
    double macs = (ma + 2 * mq)                      // target: actor and two target critics
                  + 2 * (3 * mq - first_q)           // critic forward and backward (no input grad)
                  + (ma + 4 * mq + 2 * ma - first_a);  // actor: forward, critics fwd + input grad, backward
    if (c_.algorithm == Algorithm::kDelayedSac) {
      const double mm = static_cast<double>(model_.MacsPerSample());
      macs += 3 * mm - static_cast<double>(model_.sizes()[0]) * model_.sizes()[1];
    }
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
  bool replay_has_actor() const { return UsesAugmentedActor(); }
  bool replay_has_critic() const { return c_.algorithm != Algorithm::kAugmentedSac; }
  // Twin critic i (0 or 1) and what belongs to it.
  Mlp& critic(int i) { return i == 0 ? q1_ : q2_; }
  Mlp& target_critic(int i) { return i == 0 ? q1_target_ : q2_target_; }
  MlpCache& critic_cache(int i) { return i == 0 ? q1_cache_ : q2_cache_; }
  MlpCache& target_cache(int i) { return i == 0 ? q1_target_cache_ : q2_target_cache_; }
  Matrix& critic_delta(int i) { return i == 0 ? d_q1_ : d_q2_; }
  Vector& critic_grad(int i) { return i == 0 ? g_q1_ : g_q2_; }
  Adam& critic_adam(int i) { return i == 0 ? adam_q1_ : adam_q2_; }
  // Runs f(0) and f(1), on the two threads when SetMlpThreads(2) is on.
  template <typename F>
  static void Twin(F&& f) {
    auto part = [&f](int i) { f(i); };
    RunInTwoParts(part);
  }

  // One step of the forward model on 0.5 ||model(y, c) - (y' - y)||^2 over true transitions.
  float ModelStep() {
    const int n = c_.obs_dim;
    const float inv_b = 1.0f / static_cast<float>(c_.batch_size);
    model_in_.topRows(n) = batch_.critic_state;
    model_in_.bottomRows(c_.act_dim) = batch_.action;
    model_.Forward(model_in_, model_cache_);
    model_d_ = (model_cache_.output() - (batch_.next_critic_state - batch_.critic_state)) * inv_b;
    const float loss = 0.5f * model_d_.squaredNorm() * static_cast<float>(c_.batch_size);
    model_.Backward(model_cache_, model_d_, &g_model_, nullptr);
    adam_model_.Step(model_.params(), g_model_);
    return loss;
  }

  AgentConfig c_;
  int aug_dim_, actor_dim_, critic_dim_;
  float target_entropy_;
  ReplayMemory replay_;
  ReplayMemory::Batch batch_;
  Mlp actor_, q1_, q2_, q1_target_, q2_target_, model_;
  Adam adam_actor_, adam_q1_, adam_q2_, adam_alpha_, adam_model_;
  Vector g_actor_, g_q1_, g_q2_, g_model_, log_alpha_, g_log_alpha_;
  MlpCache actor_cache_, next_actor_cache_, q1_cache_, q2_cache_, q1_target_cache_, q2_target_cache_, actor_one_, model_cache_,
      model_one_;
  Matrix critic_in_, noise_, next_noise_, t_, d_q1_, d_q2_, d_in1_, d_in2_, d_t_, d_actor_out_, act_in_, noise_one_, t_one_;
  Matrix model_in_, model_d_, predict_in_;
  RowVector log_prob_, target_, d_log_prob_, log_prob_one_;
};

}  // namespace

Status MakeAgent(const AgentConfig& config, Rng& rng, std::unique_ptr<Agent>* agent) {
  if (config.obs_dim <= 0 || config.act_dim <= 0)
    return Status::InvalidArgument("agent needs positive observation and action dimensions");
  if (config.delay < 0) return Status::InvalidArgument("delay must be >= 0");
  if (config.algorithm == Algorithm::kSac && config.delay != 0)
    return Status::InvalidArgument("sac is the undelayed reference: it needs zero delay (use normal-sac)");
  if (config.batch_size <= 0) return Status::InvalidArgument("batch size must be positive");
  if (config.replay_capacity <= 0) return Status::InvalidArgument("replay capacity must be positive");
  if (config.hidden.empty()) return Status::InvalidArgument("hidden layers must not be empty");
  for (int h : config.hidden)
    if (h <= 0) return Status::InvalidArgument("hidden layer sizes must be positive");
  if (!(config.initial_alpha > 0)) return Status::InvalidArgument("initial alpha must be positive");
  // Small products: Eigen's own OpenMP parallelism (when compiled with it) costs more than it
  // gains here, especially on a shared machine; SetMlpThreads(2) is the way to use two cores.
  SetMlpThreads(MlpThreads());
  if (config.discrete) {
    if (config.act_dim < 2) return Status::InvalidArgument("a discrete agent needs at least 2 actions");
    *agent = MakeDiscreteSacAgent(config, rng);
  } else {
    *agent = std::make_unique<SacAgent>(config, rng);
  }
  return Status::Ok();
}

}  // namespace bpql::deep
