// VDPO (Wu et al., NeurIPS 2024, "Variational Delayed Policy Optimization"), as this toolkit
// builds it on the agent seam (docs/vdpo.md). With the total delay d:
//
//   s̄_m = (y_{m-d}, c_{m-d}, ..., c_{m-1})   the augmented state: the delayed actor's input
//   y_m                                     the true (undelayed) state, known in hindsight in
//                                           Algorithm 1's tuple, as BPQL's critic uses it
//
// Step one, TD learning on the delay-free problem: the SAC networks are SAC on true states,
// the reference actor pi_ref(. | y) and the twin critics Q_i(y, c), trained on the tuples
// (y_m, c_m, r_m, y_{m+1}) with
//
//   y = r_m + gamma (1 - done) (min_i Q_i^tar(y_{m+1}, c') - alpha log pi_ref(c' | y_{m+1})),
//       c' ~ pi_ref(. | y_{m+1}),
//   L_Q = 0.5 sum_i (Q_i(y_m, c_m) - y)^2,   L_ref = E_{c ~ pi_ref(. | y_m)} [alpha log pi_ref(c | y_m) - min_i Q_i(y_m, c)],
//
// and the temperature tuned on pi_ref's entropy, as in SAC. Step two, behaviour cloning: the
// delayed actor pi(. | s̄) (its own network, "model.bin" in the checkpoint) is fitted to the
// reference on the same minibatch, right after the reference's step:
//
//   L_bc = E_m [ KL( pi(. | s̄_m) || pi_ref(. | y_m) ) ]   (pi_ref held fixed),
//
// the behaviour-cloning step of the paper's variational formulation as its code computes it
// (the true y_m from the replay, where the paper writes a belief of y_m given s̄_m), with the
// belief folded into the network: over a minibatch it is a draw of E[KL(pi(. | s̄) ||
// pi_ref(. | y)) | s̄], whose minimiser is the normalised geometric mean
// exp(E[log pi_ref(. | y) | s̄]) of the reference over the belief (docs/vdpo.md, section 2). Continuous: the KL of two tanh-squashed Gaussians, which equals
// that of the Gaussians before the squashing, in closed form; discrete: the exact sum over the
// K actions (BehaviourCloningLoss, vdpo.hpp). Only the delayed actor acts, in training and in
// evaluation; the reference never does (the delayed environment gives it no y_j to act on).
#include "agents/vdpo.hpp"

#include <cmath>

#include "agents/agent_algorithm.hpp"
#include "agents/discrete_sac.hpp"
#include "agents/policy_head.hpp"
#include "agents/sac_core.hpp"
#include "bpql/deep/agents/policy.hpp"

namespace bpql::deep {

float BehaviourCloningLoss(bool discrete, const Matrix& delayed_out, const Matrix& reference_out, Matrix* d_delayed_out,
                           Matrix scratch[4]) {
  const Eigen::Index batch = delayed_out.cols();
  const float inv_b = 1.0f / static_cast<float>(batch);
  double loss = 0.0;
  if (discrete) {
    Matrix &p = scratch[0], &log_p = scratch[1], &q = scratch[2], &log_q = scratch[3];
    for (Matrix* m : {&p, &log_p, &q, &log_q}) m->resize(delayed_out.rows(), batch);  // no-op at the same size
    Softmax(delayed_out, &p, &log_p);
    Softmax(reference_out, &q, &log_q);
    for (Eigen::Index b = 0; b < batch; ++b) {
      // g = log p - log q; KL = sum_k p_k g_k; d KL / d z_k = p_k (g_k - KL) (the log p part
      // adds sum_k p_k d log p_k = 0).
      float kl = 0.0f;
      for (Eigen::Index k = 0; k < p.rows(); ++k) kl += p(k, b) * (log_p(k, b) - log_q(k, b));
      loss += kl;
      for (Eigen::Index k = 0; k < p.rows(); ++k)
        (*d_delayed_out)(k, b) = p(k, b) * ((log_p(k, b) - log_q(k, b)) - kl) * inv_b;
    }
  } else {
    const Eigen::Index a_dim = delayed_out.rows() / 2;
    for (Eigen::Index b = 0; b < batch; ++b) {
      for (Eigen::Index i = 0; i < a_dim; ++i) {
        const float raw = delayed_out(a_dim + i, b);
        const float l_d = std::min(std::max(raw, kLogStdMin), kLogStdMax);
        const float l_r = std::min(std::max(reference_out(a_dim + i, b), kLogStdMin), kLogStdMax);
        const float diff = delayed_out(i, b) - reference_out(i, b);
        const float inv_var_r = std::exp(-2.0f * l_r);
        const float ratio = std::exp(2.0f * (l_d - l_r));  // sigma_d^2 / sigma_r^2
        loss += (l_r - l_d) + 0.5f * ratio + 0.5f * diff * diff * inv_var_r - 0.5f;
        (*d_delayed_out)(i, b) = diff * inv_var_r * inv_b;
        const bool clamped = raw < kLogStdMin || raw > kLogStdMax;
        (*d_delayed_out)(a_dim + i, b) = clamped ? 0.0f : (ratio - 1.0f) * inv_b;
      }
    }
  }
  return static_cast<float>(loss) * inv_b;
}

namespace {

class Vdpo final : public AgentAlgorithm {
 public:
  // The SAC networks are the delay-free reference: actor and critics on true states.
  View actor_view() const override { return View::kState; }
  View critic_view() const override { return View::kState; }

  // Both slots: augmented states for the delayed actor, true states for the reference.
  Slots ReplayDims(const AgentConfig& c) const override {
    return {ViewDim(View::kAugmented, c), ViewDim(View::kState, c)};
  }

  // Algorithm 1's tuple, whole: (s̄_m, y_m, c_m, r_m, s̄_{m+1}, y_{m+1}, done).
  void Observe(const AgentStep& step, ReplayMemory* replay) const override {
    const ExpandedTransition* t = step.tuple;
    if (t == nullptr) return;
    replay->Add(t->augmented_state, t->state, t->action, t->reward, t->terminated, t->next_augmented_state,
                t->next_state);
  }

  // The delayed actor has the SAC actor's layers and initialisation on the augmented state,
  // and the actor's learning rate; its draws follow the SAC networks'.
  void Init(const AgentConfig& c, Rng& rng) override {
    c_ = c;
    const int out = c.discrete ? c.act_dim : 2 * c.act_dim, aug = ViewDim(View::kAugmented, c);
    delayed_ = Mlp(Mlp::LayerSizes(aug, c.hidden, out));
    delayed_.InitOrthogonal(rng, std::sqrt(2.0f), 0.01f);
    delayed_.set_threads(c.threads);
    adam_ = Adam(delayed_.num_params(), LearningRate(c.actor_lr, c.lr));
    adam_.set_threads(c.threads);
    grad_ = Vector::Zero(delayed_.num_params());
    cache_ = delayed_.MakeCache(c.batch_size);
    one_ = delayed_.MakeCache(1);
    const Mlp reference_shape(Mlp::LayerSizes(c.obs_dim, c.hidden, out));  // the SAC actor's sizes
    reference_cache_ = reference_shape.MakeCache(c.batch_size);
    reference_macs_ = static_cast<double>(reference_shape.MacsPerSample());
    d_out_ = Matrix::Zero(out, c.batch_size);
    for (Matrix& m : scratch_) m = Matrix::Zero(c.act_dim, c.batch_size);
    input_ = Matrix::Zero(aug, 1);
    head_ = PolicyHead(c.act_dim, c.discrete, c.log_scale_sum);
  }

  // The delayed actor acts on the buffer's augmented state as the SAC actor acts (PolicyHead:
  // the same draws, one normal per component or one uniform for the categorical).
  bool Act(const TemporaryBuffer& buffer, bool deterministic, Rng& rng, float* action) override {
    input_.col(0) = Eigen::Map<const Vector>(buffer.augmented_state(), input_.rows());
    delayed_.Forward(input_, one_);
    head_.Act(one_.output(), deterministic, rng, action);
    return true;
  }

  // One step of the delayed actor on L_bc, against the reference as this update left it.
  float Learn(const ReplayMemory::Batch& batch, const SacNetworks& sac) override {
    // The two forward passes are independent: side by side on two threads, each whole.
    sac.Twin([&](int i) {
      if (i == 0) sac.actor.Forward(batch.critic_state, reference_cache_);
      else delayed_.Forward(batch.actor_state, cache_);
    });
    const float loss = BehaviourCloningLoss(c_.discrete, cache_.output(), reference_cache_.output(), &d_out_, scratch_);
    delayed_.Backward(cache_, d_out_, &grad_, nullptr);
    adam_.Step(delayed_.params(), grad_);
    return loss;
  }

  Mlp* model() override { return &delayed_; }
  Adam* model_adam() override { return &adam_; }
  // Init's delayed actor, its two caches and the reference's minibatch cache; d_out_ and the
  // four scratch matrices per column; the acting input and the one-sample buffers once.
  AddedMemory Added(const AgentConfig& c) const override {
    const int out = c.discrete ? c.act_dim : 2 * c.act_dim, aug = ViewDim(View::kAugmented, c);
    AddedMemory added;
    added.network = Mlp::LayerSizes(aug, c.hidden, out);
    added.batch_caches = {added.network, Mlp::LayerSizes(c.obs_dim, c.hidden, out)};
    added.single_caches = {added.network};
    const std::uint64_t a = static_cast<std::uint64_t>(c.act_dim);
    added.floats_per_column = static_cast<std::uint64_t>(out) + 4 * a;
    added.floats = static_cast<std::uint64_t>(aug) + 4 * a + 1;
    return added;
  }
  // The reference's forward pass; the delayed actor's forward and backward (no input gradient).
  double LearnMacsPerSample() const override {
    const double md = static_cast<double>(delayed_.MacsPerSample());
    return reference_macs_ + 3 * md - static_cast<double>(delayed_.sizes()[0]) * delayed_.sizes()[1];
  }

 private:
  AgentConfig c_;
  Mlp delayed_;
  Adam adam_;
  Vector grad_;
  MlpCache cache_, one_, reference_cache_;
  double reference_macs_ = 0.0;
  Matrix d_out_, scratch_[4], input_;
  PolicyHead head_;
};

}  // namespace

std::unique_ptr<AgentAlgorithm> MakeVdpoAlgorithm() { return std::make_unique<Vdpo>(); }

}  // namespace bpql::deep
