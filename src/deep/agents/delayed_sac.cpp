// Delayed-SAC, the model-based baseline of Derman et al.: the actor and the critic see true
// states and are trained on the true transitions (y_m, c_m, r_m, y_{m+1}) like SAC, and a
// learned forward model (an MLP of the state change, 0.5 ||model(y, c) - (y' - y)||^2 on the same
// minibatch) lets the agent act on the state predicted d steps ahead: rolled from the last
// observed state y_{j-d} through the pending actions c_{j-d}, ..., c_{j-1}.
#include <cmath>

#include "agents/agent_algorithm.hpp"

namespace bpql::deep {

namespace {

class DelayedSac final : public AgentAlgorithm {
 public:
  View actor_view() const override { return View::kState; }
  View critic_view() const override { return View::kState; }

  void Init(const AgentConfig& c, Rng& rng) override {
    c_ = c;
    model_ = Mlp(Mlp::LayerSizes(c.obs_dim + c.act_dim, c.model_hidden, c.obs_dim));
    model_.InitOrthogonal(rng, std::sqrt(2.0f), 0.1f);
    model_.set_threads(c.threads);
    adam_model_ = Adam(model_.num_params(), c.lr);
    adam_model_.set_threads(c.threads);
    g_model_ = Vector::Zero(model_.num_params());
    model_cache_ = model_.MakeCache(c.batch_size);
    model_one_ = model_.MakeCache(1);
    model_in_ = Matrix::Zero(c.obs_dim + c.act_dim, c.batch_size);
    model_d_ = Matrix::Zero(c.obs_dim, c.batch_size);
    predict_in_ = Matrix::Zero(c.obs_dim + c.act_dim, 1);
  }

  void ActorInput(const TemporaryBuffer& buffer, Matrix* input) override {
    const int n = c_.obs_dim;
    // Roll the forward model through the pending actions c_{j-d}, ..., c_{j-1}.
    predict_in_.col(0).head(n) = Eigen::Map<const Vector>(buffer.latest_state(), n);
    for (int i = 0; i < c_.delay; ++i) {
      predict_in_.col(0).tail(c_.act_dim) = Eigen::Map<const Vector>(buffer.pending_action(i), c_.act_dim);
      model_.Forward(predict_in_, model_one_);
      predict_in_.col(0).head(n) += model_one_.output().col(0);
    }
    input->col(0) = predict_in_.col(0).head(n);
  }

  // One step of the forward model on 0.5 ||model(y, c) - (y' - y)||^2 over true transitions.
  float Learn(const ReplayMemory::Batch& batch, const SacNetworks&) override {
    const int n = c_.obs_dim;
    const float inv_b = 1.0f / static_cast<float>(c_.batch_size);
    model_in_.topRows(n) = batch.critic_state;
    model_in_.bottomRows(c_.act_dim) = batch.action;
    model_.Forward(model_in_, model_cache_);
    model_d_ = (model_cache_.output() - (batch.next_critic_state - batch.critic_state)) * inv_b;
    const float loss = 0.5f * model_d_.squaredNorm() * static_cast<float>(c_.batch_size);
    model_.Backward(model_cache_, model_d_, &g_model_, nullptr);
    adam_model_.Step(model_.params(), g_model_);
    return loss;
  }

  Mlp* model() override { return &model_; }
  Adam* model_adam() override { return &adam_model_; }
  // Init's model, its two caches, and model_in_, model_d_ and predict_in_.
  AddedMemory Added(const AgentConfig& c) const override {
    AddedMemory added;
    added.network = Mlp::LayerSizes(c.obs_dim + c.act_dim, c.model_hidden, c.obs_dim);
    added.model_hidden = true;
    added.batch_caches = {added.network};
    added.single_caches = {added.network};
    added.floats_per_column = static_cast<std::uint64_t>(2 * c.obs_dim + c.act_dim);
    added.floats = added.floats_per_column;
    return added;
  }
  // Forward, and backward without the input gradient.
  double LearnMacsPerSample() const override {
    const double mm = static_cast<double>(model_.MacsPerSample());
    return 3 * mm - static_cast<double>(model_.sizes()[0]) * model_.sizes()[1];
  }

 private:
  AgentConfig c_;
  Mlp model_;
  Adam adam_model_;
  Vector g_model_;
  MlpCache model_cache_, model_one_;
  Matrix model_in_, model_d_, predict_in_;
};

}  // namespace

std::unique_ptr<AgentAlgorithm> MakeDelayedSacAlgorithm() { return std::make_unique<DelayedSac>(); }

}  // namespace bpql::deep
