#include "agents/sac_core.hpp"

#include <cmath>

#include "agents/agent_algorithm.hpp"
#include "agents/agent_state.hpp"

namespace bpql::deep {

namespace {

class SacAgent final : public Agent {
 public:
  SacAgent(const AgentConfig& c, std::unique_ptr<SacLosses> losses, std::unique_ptr<AgentAlgorithm> algorithm,
           Rng& rng)
      : c_(c),
        losses_(std::move(losses)),
        algorithm_(std::move(algorithm)),
        actor_view_(algorithm_->actor_view()),
        critic_view_(algorithm_->critic_view()),
        replay_(algorithm_->ReplayDims(c).augmented, algorithm_->ReplayDims(c).state, c.act_dim, c.replay_capacity) {
    const int actor_dim = ViewDim(actor_view_, c), critic_dim = ViewDim(critic_view_, c);
    SacNetworks& n = n_;
    n.actor = Mlp(losses_->ActorSizes(c, actor_dim));
    n.q1 = Mlp(losses_->CriticSizes(c, critic_dim));
    n.q2 = Mlp(losses_->CriticSizes(c, critic_dim));
    const float relu_gain = std::sqrt(2.0f);
    n.actor.InitOrthogonal(rng, relu_gain, 0.01f);
    n.q1.InitOrthogonal(rng, relu_gain, 1.0f);
    n.q2.InitOrthogonal(rng, relu_gain, 1.0f);
    n.threads = c.threads >= 2 ? 2 : 1;
    for (Mlp* net : {&n.actor, &n.q1, &n.q2}) net->set_threads(n.threads);
    n.q1_target = n.q1;
    n.q2_target = n.q2;
    n.log_alpha = Vector::Constant(1, std::log(c.initial_alpha));
    n.g_log_alpha = Vector::Zero(1);
    n.adam_actor = Adam(n.actor.num_params(), LearningRate(c.actor_lr, c.lr));
    n.adam_q1 = Adam(n.q1.num_params(), LearningRate(c.critic_lr, c.lr));
    n.adam_q2 = Adam(n.q2.num_params(), LearningRate(c.critic_lr, c.lr));
    n.adam_alpha = Adam(1, LearningRate(c.alpha_lr, c.lr));
    for (Adam* adam : {&n.adam_actor, &n.adam_q1, &n.adam_q2, &n.adam_alpha}) adam->set_threads(n.threads);
    n.g_actor = Vector::Zero(n.actor.num_params());
    n.g_q1 = Vector::Zero(n.q1.num_params());
    n.g_q2 = Vector::Zero(n.q2.num_params());
    n.target_entropy = std::isnan(c.target_entropy) ? losses_->DefaultTargetEntropy(c) : c.target_entropy;
    replay_.set_threads(n.threads);
    algorithm_->Init(c, rng);
    replay_.MakeBatch(c.batch_size, &batch_);
    losses_->Prepare(c, critic_dim, n);
    act_in_ = Matrix::Zero(actor_dim, 1);
  }

  Algorithm algorithm() const override { return c_.algorithm; }
  const AgentConfig& config() const override { return c_; }
  long replay_size() const override { return replay_.size(); }

  void Act(const TemporaryBuffer& buffer, bool deterministic, Rng& rng, float* action) override {
    if (algorithm_->Act(buffer, deterministic, rng, action)) return;
    algorithm_->ActorInput(buffer, &act_in_);
    losses_->Act(n_, act_in_, deterministic, rng, action);
  }

  void Observe(const AgentStep& step) override { algorithm_->Observe(step, &replay_); }

  UpdateStats Update(Rng& rng) override {
    UpdateStats stats;
    replay_.Sample(rng, &batch_);
    const SacBatch batch{Seen(actor_view_, false), Seen(actor_view_, true),  Seen(critic_view_, false),
                         Seen(critic_view_, true), batch_.action,            batch_.reward,
                         batch_.not_terminated};
    stats.alpha = std::exp(n_.log_alpha[0]);
    losses_->Step(n_, batch, rng, &stats);
    // Temperature step on -log_alpha (log pi + target entropy): its gradient is H - target.
    n_.g_log_alpha[0] = stats.entropy - n_.target_entropy;
    n_.adam_alpha.Step(n_.log_alpha, n_.g_log_alpha);
    stats.model_loss = algorithm_->Learn(batch_, n_);
    n_.Twin([&](int i) { n_.target_critic(i).PolyakUpdate(n_.critic(i), c_.polyak); });
    return stats;
  }

  // Save only reads the parts; one list serves both directions.
  Status Save(const std::string& dir) const override { return SaveAgentState(dir, const_cast<SacAgent*>(this)->Parts()); }
  Status Load(const std::string& dir) override { return LoadAgentState(dir, Parts()); }

  Status SaveReplay(const std::string& path) const override { return replay_.Save(path); }
  Status LoadReplay(const std::string& path) override { return replay_.Load(path); }

  double FlopsPerUpdate() const override {
    const double macs = losses_->MacsPerSample(n_) + algorithm_->LearnMacsPerSample();
    return 2.0 * macs * c_.batch_size;
  }

 private:
  AgentParts Parts() {
    return {&n_.actor,      &n_.q1,      &n_.q2,      &n_.q1_target,  &n_.q2_target, algorithm_->model(),
            &n_.adam_actor, &n_.adam_q1, &n_.adam_q2, &n_.adam_alpha, algorithm_->model_adam(), &n_.log_alpha};
  }
  // The replay slot of a view (agent_algorithm.hpp): augmented states, or original states /
  // n-delayed augmented states.
  const Matrix& Seen(View view, bool next) const {
    if (view == View::kAugmented) return next ? batch_.next_actor_state : batch_.actor_state;
    return next ? batch_.next_critic_state : batch_.critic_state;
  }

  AgentConfig c_;
  std::unique_ptr<SacLosses> losses_;
  std::unique_ptr<AgentAlgorithm> algorithm_;
  View actor_view_, critic_view_;
  ReplayMemory replay_;
  ReplayMemory::Batch batch_;
  SacNetworks n_;
  Matrix act_in_;
};

}  // namespace

std::unique_ptr<Agent> MakeSacAgent(const AgentConfig& config, std::unique_ptr<SacLosses> losses,
                                    std::unique_ptr<AgentAlgorithm> algorithm, Rng& rng) {
  return std::make_unique<SacAgent>(config, std::move(losses), std::move(algorithm), rng);
}

}  // namespace bpql::deep
