// A constant-delay MDP (CDMDP) simulator: the true MDP run behind an observation delay d_o
// and an action delay d_a, with the temporary buffer and the transition tuple of the
// paper's Algorithm 1.
//
// Clock. Agent step t is also the environment's step t: during it the environment applies
// the action u_t to its hidden state x_t, earns r_t = R(x_t, u_t) and moves to x_{t+1}.
//  - Action delay d_a: the action a_t the agent chooses at step t is applied d_a steps
//    later, u_{t+d_a} = a_t (the paper's Figure 8). u_0 .. u_{d_a-1} are already in the
//    pipeline when an episode starts.
//  - Observation delay d_o: x_{t+1} and r_t reach the agent d_o steps late, at the end of
//    step t + d_o (the paper's Figure 1). During steps 0 .. d_o-1 the agent has seen nothing
//    and acts blindly.
// The d = d_o + d_a actions that are applied before the agent's first informed choice are
// "filler" actions: uniformly random or a fixed 'No-Op' action (Algorithm 1, lines 4-10).
//
// Augmented state. For τ >= 0 the agent's augmented state is
//   s̄_τ = (x_τ, u_τ, ..., u_{τ+d-1})        (indices of the contract, delay d = d_o + d_a)
// It becomes known at step t = τ + d_o (x_τ has arrived; u_{τ+d-1} was chosen at t - 1),
// the agent then chooses a_t = u_{τ+d}, which acts on the hidden state x_{τ+d}. So s̄_τ is
// equation (6) for d_o = d and equation (38) for d_a = d, and the augmented MDP of the
// whole CDMDP is the contract's augmented MDP of delay d, whatever the split.
//
// Tuple. At the end of step t = τ + d + d_o, x_{τ+d+1} has been observed and the
// simulator emits Algorithm 1's tuple (for d_o = d: (s̄_{t-d}, s_{t-d}, a_{t-d}, r_{t-d},
// s̄_{t+1-d}, s_{t+1-d}) in the paper's time):
//   (s̄_τ, x_{τ+d}, u_{τ+d}, R(x_{τ+d}, u_{τ+d}), s̄_{τ+1}, x_{τ+d+1}).
// The first tuple of an episode therefore comes out at the end of step d + d_o (the
// paper's "t > 2d" when d_o = d), and nothing is emitted for the filler actions.
#pragma once

#include <cstdint>
#include <vector>

#include "bpql/delay/augmented.hpp"
#include "bpql/mdp/mdp.hpp"
#include "bpql/support/random.hpp"
#include "bpql/support/status.hpp"

namespace bpql {

struct SimulatorOptions {
  int observation_delay = 0;  // d_o >= 0
  int action_delay = 0;       // d_a >= 0
  /// Episode length in steps; 0 means one continuing, never-reset stream. The horizon is a
  /// time limit, not a terminal state: the tuples carry no 'done' flag to stop bootstrapping.
  std::int64_t horizon = 0;
  /// Filler actions: -1 draws each uniformly, otherwise this 'No-Op' action.
  int filler_action = -1;
  std::uint64_t seed = 0;
  /// Keep the episode's hidden trajectory (x_t, u_t, r_t) for inspection (tests, debugging).
  /// Its memory grows with the episode, so leave it off in continuing runs.
  bool record_history = false;

  int total_delay() const { return observation_delay + action_delay; }
};

/// Algorithm 1's transition tuple (s̄_τ, s_τ', a, r, s̄_{τ+1}, s') with s_τ' = x_{τ+d} the
/// hidden state the action acted on.
struct DelayedTransition {
  std::int64_t augmented_state = 0;       // s̄_τ (contract index, delay d)
  int state = 0;                          // x_{τ+d}
  int action = 0;                         // u_{τ+d}, chosen in s̄_τ
  double reward = 0.0;                    // R(x_{τ+d}, u_{τ+d})
  std::int64_t next_augmented_state = 0;  // s̄_{τ+1}
  int next_state = 0;                     // x_{τ+d+1}
  std::int64_t tau = 0;                   // τ, counted from the episode start
};

/// What one step produced, from the agent's side.
struct StepOutcome {
  std::int64_t step = 0;      // t within the episode
  bool decided = false;       // the agent's action was used (t >= d_o); otherwise a filler was
  int action = -1;            // a_t as applied later (the agent's or the filler)
  int observed_before = -1;   // x_{t-d_o}, the newest state the agent had seen when acting; -1 if none
  int observed_after = -1;    // x_{t+1-d_o}, delivered at the end of the step; -1 if none
  bool reward_delivered = false;
  double delivered_reward = 0.0;  // r_{t-d_o}, delivered with x_{t+1-d_o}
  bool has_transition = false;
  DelayedTransition transition;   // valid when has_transition
  bool episode_end = false;       // the horizon was reached; call Reset before the next Step
};

class DelayedEnvironment {
 public:
  DelayedEnvironment() = default;

  /// Validates the options (delays >= 0, filler in range, horizon >= 0, n m^d indexable) and
  /// starts the first episode.
  static Status Create(const FiniteMdp& mdp, const SimulatorOptions& options, DelayedEnvironment* env);

  const AugmentedSpace& space() const { return space_; }
  const SimulatorOptions& options() const { return options_; }

  /// Starts a new episode: x_0 from the MDP's initial law, the pipeline's filler actions.
  /// The random stream continues (the run stays reproducible from the seed).
  void Reset();

  /// True when the agent knows an augmented state now (steps t >= d_o of the episode).
  bool NeedsDecision() const { return step_ >= options_.observation_delay; }
  /// s̄_{t-d_o}, the augmented state the agent acts on at this step; only when NeedsDecision().
  std::int64_t CurrentAugmentedState() const;
  /// Step t within the episode.
  std::int64_t step() const { return step_; }
  bool episode_done() const { return done_; }

  /// Runs one step. When NeedsDecision(), `action` (0 <= action < m) is the agent's a_t;
  /// otherwise it is ignored and a filler is used. Refuses a step past the horizon.
  Status Step(int action, StepOutcome* outcome);

  /// Hidden trajectory of the current episode (only with record_history): x_0..x_t,
  /// u_0..u_{t-1+d_a} (applied or queued), r_0..r_{t-1}.
  const std::vector<int>& history_states() const { return hist_states_; }
  const std::vector<int>& history_actions() const { return hist_actions_; }
  const std::vector<double>& history_rewards() const { return hist_rewards_; }

 private:
  int Filler();
  // Ring buffers indexed by time modulo their length (the paper's temporary buffer).
  int& StateAt(std::int64_t k) { return states_[static_cast<std::size_t>(k % ring_)]; }
  int& ActionAt(std::int64_t k) { return actions_[static_cast<std::size_t>(k % ring_)]; }
  std::int64_t& AugmentedAt(std::int64_t k) { return augmented_[static_cast<std::size_t>(k % ring_)]; }
  std::int64_t FormAugmentedState(std::int64_t tau);

  const FiniteMdp* mdp_ = nullptr;
  SimulatorOptions options_;
  AugmentedSpace space_;
  Rng rng_;
  std::int64_t ring_ = 1;
  std::vector<int> states_, actions_;
  std::vector<std::int64_t> augmented_;
  std::int64_t step_ = 0;
  bool done_ = false;
  std::vector<int> hist_states_, hist_actions_;
  std::vector<double> hist_rewards_;
};

/// The law of the first augmented state s̄_0 = (x_0, u_0..u_{d-1}): the MDP's initial law
/// times the fillers' law (uniform, or all mass on the 'No-Op' window). Length n m^d.
Eigen::VectorXd InitialAugmentedLaw(const FiniteMdp& mdp, const AugmentedSpace& space, int filler_action);

}  // namespace bpql
