// Internal: the agent seam. Every agent is the same SAC machinery (sac_core.hpp) for
// continuous or discrete actions; what makes it BPQL, Augmented SAC, Delayed-SAC, Normal SAC
// or SAC is stated once, in its own file (bpql.cpp, augmented_sac.cpp, delayed_sac.cpp,
// normal_sac.cpp, sac.cpp), as an AgentAlgorithm: which state the actor and the critic see
// (and so what the targets are computed on), what the replay memory stores, what the actor
// acts on, and what it learns beyond SAC. registry.cpp maps Algorithm to these files
// (ad_sac.cpp too: AD-SAC's critic on the auxiliary n-delayed augmented state; vdpo.cpp:
// VDPO's delayed actor, which acts, cloned from the SAC actor on true states).
#pragma once

#include <cstdint>
#include <memory>
#include <vector>

#include "bpql/deep/agents/agent.hpp"
#include "bpql/deep/agents/replay_memory.hpp"
#include "bpql/deep/nn/mlp.hpp"

namespace bpql::deep {

/// A state a network sees: the augmented state s̄ = (y_{m-d}, c_{m-d}, ..., c_{m-1})
/// (obs_dim + d * act_dim values), an original state y (obs_dim values), or the n-delayed
/// augmented state (y_{m-n}, c_{m-n}, ..., c_{m-1}) of the auxiliary delay n =
/// config.aux_delay (obs_dim + n * act_dim values; ad-sac's critic).
enum class View { kAugmented, kState, kAuxAugmented };

/// The number of values of `view` under `config`.
int ViewDim(View view, const AgentConfig& config);

struct SacNetworks;  // sac_core.hpp

/// The algorithm-specific part of an agent. The replay memory has two slots: augmented
/// states (its "actor" slot, used when either view is kAugmented, or when ReplayDims asks
/// for it: VDPO's delayed actor) and original states or n-delayed augmented states (its
/// "critic" slot, used when either view is kState or kAuxAugmented; no algorithm has one
/// view of each of these two); each network reads the slot of its view,
/// in the update and in the soft target y = r + gamma (1 - done) (min_i Q_i^tar(next critic
/// view, a') - alpha log pi(a' | next actor view)), a' ~ pi(. | next actor view).
class AgentAlgorithm {
 public:
  virtual ~AgentAlgorithm() = default;
  /// The state the actor sees: when acting (see ActorInput), in the target and in its loss.
  virtual View actor_view() const = 0;
  /// The state the twin critics and their targets see.
  virtual View critic_view() const = 0;
  /// What this algorithm alone requires of `config` (the general checks are MakeAgent's), the
  /// one statement of its rules (CheckAlgorithmConfig); InvalidArgument with a message naming
  /// bpql train's options when it does not hold. Default: no auxiliary delay.
  virtual Status Check(const AgentConfig& config) const;
  /// Builds what the algorithm adds to the SAC networks; called after those are initialised,
  /// so its draws from `rng` follow theirs. Default: nothing.
  virtual void Init(const AgentConfig& config, Rng& rng);
  /// Stores what the agent learns from into `replay` (made with ReplayDims). Default:
  /// Algorithm 1's tuple when one was formed, its augmented states and/or original states as
  /// the views need them.
  virtual void Observe(const AgentStep& step, ReplayMemory* replay) const;
  /// Writes the actor's input when acting (ViewDim(actor_view()) x 1) from the temporary
  /// buffer. Default: the current augmented state, or the latest observed state y_{j-d}.
  virtual void ActorInput(const TemporaryBuffer& buffer, Matrix* input);
  /// Acting with a network of the algorithm's own instead of the SAC actor: writes the
  /// action (act_dim values, unit coordinates or one-hot) for the temporary buffer's state and
  /// returns true, or returns false (the default) to let the SAC actor act on ActorInput.
  /// Allocation-free (VDPO: its delayed actor acts).
  virtual bool Act(const TemporaryBuffer& buffer, bool deterministic, Rng& rng, float* action);
  /// Learning beyond SAC on the update's minibatch (all of it: both replay slots), after the
  /// temperature step and before the target update, with the SAC networks `sac` as they are
  /// after this update's steps (read only); returns UpdateStats::model_loss. Default: nothing,
  /// 0. Allocation-free.
  virtual float Learn(const ReplayMemory::Batch& batch, const SacNetworks& sac);
  /// The network and optimiser it adds to the checkpoint (agent_state.hpp), or null.
  virtual Mlp* model();
  virtual Adam* model_adam();
  /// Multiply-adds per sample of Learn.
  virtual double LearnMacsPerSample() const;

  /// The replay memory's slot dimensions for these views: {augmented slot, original slot}.
  struct Slots {
    int augmented = 0, state = 0;
  };
  /// Default: from the views (above). An algorithm that reads both slots whatever its views
  /// (VDPO: augmented states for its own actor) overrides it, and Observe with it.
  virtual Slots ReplayDims(const AgentConfig& config) const;

  /// What the algorithm allocates beyond the SAC agent, for the memory estimate of a run made
  /// before anything is allocated (train_memory.cpp): stated here, beside the allocations.
  struct AddedMemory {
    std::vector<int> network;                 // layer sizes of the network it adds; empty: none
    bool model_hidden = false;                // its sizes come from --model-hidden (else --hidden)
    std::vector<std::vector<int>> batch_caches, single_caches;  // MlpCaches of batch_size columns, of one
    std::uint64_t floats_per_column = 0;  // other buffers: floats per minibatch column
    std::uint64_t floats = 0;             // and floats once
  };
  /// Default: nothing. Called with the run's dimensions filled in (obs_dim, act_dim, delay)
  /// and the sizes already checked to fit an int index.
  virtual AddedMemory Added(const AgentConfig& config) const;
};

/// The registry's part for `algorithm` (registry.cpp), or null when it has none.
std::unique_ptr<AgentAlgorithm> MakeAgentAlgorithm(Algorithm algorithm);

}  // namespace bpql::deep
