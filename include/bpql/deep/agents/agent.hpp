// The agents for delayed continuous control, all on SAC (the paper's Appendix D): a
// tanh-squashed Gaussian actor, twin critics with clipped double Q, target critics with Polyak
// averaging, automatic entropy tuning towards -|A|, and Adam; Table 3's values are the
// defaults. What differs is what the actor and the critic see, stated once per algorithm in
// src/deep/agents/<algorithm>.cpp (docs/agents-seam.md); MakeAgent (registry.hpp) builds them:
//
//   bpql           actor on the augmented state s̄, beta critic Q_beta(s, a) on the original
//                  state s, trained on Algorithm 1's tuples (equations (24)-(25)).
//   augmented-sac  actor and critic on the augmented state (equations (26)-(27)).
//   normal-sac     actor and critic on the latest (delayed) observation as if it were current;
//                  the stored transition pairs it with the action just taken.
//   delayed-sac    actor and critic on true states, trained on true transitions (y_m, c_m,
//                  r_m, y_{m+1}); acts on the state predicted by a learned forward model (an
//                  MLP of the state change) rolled d steps from the last observed state through
//                  the pending actions (the model-based baseline of Derman et al.).
//   sac            plain SAC; the undelayed reference (requires delay 0).
//   ad-sac         AD-SAC (Wu et al., ICML 2024): actor on the augmented state s̄, critic on
//                  the n-delayed augmented state (y_{m-n}, c_{m-n}, ..., c_{m-1}) of the
//                  auxiliary delay n = aux_delay, formed in hindsight from the tuple's buffer;
//                  n = 0 is bpql and n = d augmented-sac (docs/ad-sac.md).
//   vdpo           VDPO (Wu et al., NeurIPS 2024): a delay-free reference (SAC's actor and
//                  critics on the original state, trained on Algorithm 1's tuples) and a
//                  delayed actor on the augmented state, fitted to the reference by behaviour
//                  cloning (KL(pi(.|s̄) || pi_ref(.|s))); only the delayed actor acts
//                  (docs/vdpo.md).
//
// Actions are handled in unit coordinates t in (-1, 1)^A throughout (critic inputs, augmented
// states, replay); the trainer rescales them to the environment's bounds.
//
// Discrete variant (config.discrete, the paper's Appendix F.3): the actor outputs logits of a
// softmax policy over K actions, the critics output K action values of their state, actions
// are one-hot K-vectors (in augmented states too), and the expectations over actions in the
// soft target, the actor loss and the entropy are computed exactly instead of sampled.
#pragma once

#include <limits>
#include <memory>
#include <string>
#include <vector>

#include "bpql/deep/agents/policy.hpp"
#include "bpql/deep/agents/temporary_buffer.hpp"
#include "bpql/deep/nn/mlp.hpp"

namespace bpql::deep {

enum class Algorithm { kBpql, kAugmentedSac, kNormalSac, kDelayedSac, kSac, kAdSac, kVdpo };

/// Parses "bpql", "augmented-sac", "normal-sac", "delayed-sac", "sac", "ad-sac" or "vdpo" (the names of the
/// registry, registry.cpp); an unknown name is InvalidArgument listing the known ones.
Status ParseAlgorithm(const std::string& name, Algorithm* algorithm);
/// The registry's name of `algorithm` ("?" for a value that has none).
std::string AlgorithmName(Algorithm algorithm);

/// Hyperparameters; the defaults are the paper's Table 3.
struct AgentConfig {
  Algorithm algorithm = Algorithm::kBpql;
  int obs_dim = 0;
  int act_dim = 0;        // continuous: action components; discrete: number of actions K
  bool discrete = false;  // discrete SAC (Christodoulou 2019): actions are one-hot K-vectors
  int delay = 0;  // total delay d = observation delay + action delay
  /// ad-sac: the auxiliary delay n of its critic's state, 0 <= n <= delay; 0 for every other
  /// algorithm (MakeAgent refuses anything else).
  int aux_delay = 0;
  std::vector<int> hidden = {256, 256};        // actor and critic hidden layers
  std::vector<int> model_hidden = {256, 256};  // delayed-sac forward model
  float gamma = 0.99f;
  float lr = 3e-4f;
  /// Adam learning rates of the actor, the twin critics and the temperature; NaN (the
  /// default) means `lr` (LearningRate below), so that one lr sets all three.
  float actor_lr = std::numeric_limits<float>::quiet_NaN();
  float critic_lr = std::numeric_limits<float>::quiet_NaN();
  float alpha_lr = std::numeric_limits<float>::quiet_NaN();
  float polyak = 0.995f;  // target smoothing coefficient
  int batch_size = 256;
  long replay_capacity = 1000000;
  float initial_alpha = 1.0f;
  /// Target entropy; NaN means -act_dim (continuous) or 0.5 log K (discrete).
  float target_entropy = std::numeric_limits<float>::quiet_NaN();
  /// Sum of log action scales (ActionScaling::LogScaleSum()), for the exact log-prob.
  float log_scale_sum = 0.0f;
  int threads = 1;  // threads of this agent's products and replay sampling: 1 or 2 (parallel.hpp)
};

/// The learning rate an optimiser uses: `specific` (actor_lr, critic_lr, alpha_lr), or the
/// common `lr` where it is NaN.
inline float LearningRate(float specific, float lr) { return specific != specific ? lr : specific; }

/// What one agent step contributes to learning (pointers valid during Observe only).
struct AgentStep {
  const float* observed_state = nullptr;       // y_{j-d}: the latest observation when acting
  const float* action = nullptr;               // c_j, unit coordinates
  float reward = 0.0f;                         // r_{j-d}: the reward that arrived
  const float* next_observed_state = nullptr;  // y_{j+1-d}: the observation that arrived
  bool terminated = false;                     // the arrived transition is terminal
  const ExpandedTransition* tuple = nullptr;   // Algorithm 1's tuple, when one was formed
};

/// Diagnostics of one gradient step.
struct UpdateStats {
  float critic_loss = 0.0f;  // mean over both critics of 0.5 (Q - y)^2
  float actor_loss = 0.0f;   // mean of alpha log pi - min Q
  float alpha = 0.0f;        // temperature used in this step
  float entropy = 0.0f;      // -mean log pi of the fresh actions
  float model_loss = 0.0f;   // delayed-sac: mean squared error of the forward model; vdpo: the
                             // behaviour-cloning loss (mean KL of the delayed actor to the reference)
};

/// The common interface of the agents.
class Agent {
 public:
  virtual ~Agent() = default;
  virtual Algorithm algorithm() const = 0;
  virtual const AgentConfig& config() const = 0;
  /// Chooses the next action (unit coordinates, act_dim values) from the temporary buffer's
  /// current augmented state: a sample of the policy, or its mean when `deterministic`.
  virtual void Act(const TemporaryBuffer& buffer, bool deterministic, Rng& rng, float* action) = 0;
  /// Stores what this agent learns from (see the table at the top).
  virtual void Observe(const AgentStep& step) = 0;
  /// Transitions stored so far.
  virtual long replay_size() const = 0;
  /// One gradient step of critic, actor, temperature (and model), then the target update.
  /// Precondition: replay_size() > 0. Allocation-free.
  virtual UpdateStats Update(Rng& rng) = 0;
  /// Network parameters, optimiser states and temperature into `dir` (must exist).
  virtual Status Save(const std::string& dir) const = 0;
  /// Reads what Save wrote for an agent of the same configuration.
  virtual Status Load(const std::string& dir) = 0;
  /// The replay memory's entries, for resuming a run exactly.
  virtual Status SaveReplay(const std::string& path) const = 0;
  virtual Status LoadReplay(const std::string& path) = 0;
  /// FLOPs of one Update (2 per multiply-add of the matrix products), for benchmarks.
  virtual double FlopsPerUpdate() const = 0;
};

}  // namespace bpql::deep
