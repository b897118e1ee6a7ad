// Internal: the SAC machinery every agent shares (the paper's Appendix D): the actor, the twin
// critics and their targets, Adam for each, the temperature, the replay memory, and the update
// loop (sample, SAC step, temperature step, the algorithm's own learning, Polyak update).
// What depends on the action space (the networks' output layers, acting, the losses) is a
// SacLosses: continuous_sac.hpp (sampled, tanh-squashed Gaussian) or discrete_sac.hpp (exact
// expectations over K actions). What depends on the algorithm is an AgentAlgorithm
// (agent_algorithm.hpp).
#pragma once

#include <memory>

#include "bpql/deep/agents/agent.hpp"
#include "bpql/deep/nn/mlp.hpp"
#include "bpql/deep/nn/parallel.hpp"

namespace bpql::deep {

class AgentAlgorithm;  // agent_algorithm.hpp

/// The networks and optimiser states of SAC, and the settings the losses need.
struct SacNetworks {
  Mlp actor, q1, q2, q1_target, q2_target;
  Adam adam_actor, adam_q1, adam_q2, adam_alpha;
  Vector g_actor, g_q1, g_q2, log_alpha, g_log_alpha;
  float target_entropy = 0.0f;
  int threads = 1;

  // Twin critic i (0 or 1) and what belongs to it.
  Mlp& critic(int i) { return i == 0 ? q1 : q2; }
  Mlp& target_critic(int i) { return i == 0 ? q1_target : q2_target; }
  Vector& critic_grad(int i) { return i == 0 ? g_q1 : g_q2; }
  Adam& critic_adam(int i) { return i == 0 ? adam_q1 : adam_q2; }
  /// Runs f(0) and f(1), on two threads when `threads` is 2 (each whole: the twins are
  /// independent, so the result is the same as on one).
  template <typename F>
  void Twin(F&& f) const {
    auto part = [&f](int i) { f(i); };
    RunInTwoParts(threads, part);
  }
};

/// One minibatch as the algorithm's views see it (references into ReplayMemory::Batch).
struct SacBatch {
  const Matrix& actor_state;
  const Matrix& next_actor_state;
  const Matrix& critic_state;
  const Matrix& next_critic_state;
  const Matrix& action;
  const RowVector& reward;
  const RowVector& not_terminated;
};

/// The part of SAC that depends on the action space.
class SacLosses {
 public:
  virtual ~SacLosses() = default;
  /// Layer sizes of the actor for an input of `actor_dim` values.
  virtual std::vector<int> ActorSizes(const AgentConfig& config, int actor_dim) const = 0;
  /// Layer sizes of each critic for a state of `critic_dim` values.
  virtual std::vector<int> CriticSizes(const AgentConfig& config, int critic_dim) const = 0;
  /// The target entropy when config.target_entropy is NaN.
  virtual float DefaultTargetEntropy(const AgentConfig& config) const = 0;
  /// Allocates the scratch of acting and of updates on batches of config.batch_size.
  virtual void Prepare(const AgentConfig& config, int critic_dim, const SacNetworks& networks) = 0;
  /// Writes the action (act_dim values) the actor chooses for `input` (one column).
  virtual void Act(SacNetworks& networks, const Matrix& input, bool deterministic, Rng& rng, float* action) = 0;
  /// The soft target, the critic step and the actor step on `batch`, with the temperature
  /// stats->alpha; fills stats->critic_loss, actor_loss and entropy (-mean log pi, which the
  /// temperature step drives towards the target). Allocation-free.
  virtual void Step(SacNetworks& networks, const SacBatch& batch, Rng& rng, UpdateStats* stats) = 0;
  /// Multiply-adds per sample of Step.
  virtual double MacsPerSample(const SacNetworks& networks) const = 0;
};

/// The agent for `config` (already checked by MakeAgent) made of `losses` and `algorithm`.
std::unique_ptr<Agent> MakeSacAgent(const AgentConfig& config, std::unique_ptr<SacLosses> losses,
                                    std::unique_ptr<AgentAlgorithm> algorithm, Rng& rng);

}  // namespace bpql::deep
