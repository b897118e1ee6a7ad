// Constant delays around any Environment, the agent-side temporary buffer of Algorithm 1, and
// the replay memory of expanded transition tuples.
//
// Time. Write c_0, c_1, ... for the actions in the order the environment applies them and
// y_0, y_1, ... for the true states, y_{m+1} = f(y_m, c_m), r_m = R(y_m, c_m). With an
// observation delay d_o and an action delay d_a, the total delay is d = d_o + d_a, and the
// first d actions c_0..c_{d-1} are no-ops: d_a of them sit in the action pipe when the episode
// starts, d_o of them are taken blind while no observation has arrived yet (Algorithm 1,
// lines 4-10). DelayedEnvironment::Reset performs those blind steps and returns y_0; from then
// on, the agent's k-th call Step(c_{d+k}) returns (y_{k+1}, r_k, terminated_k, truncated_k):
// the feedback of the transition d steps behind the action just chosen. The agent therefore
// always knows the augmented state  s̄_j = (y_{j-d}, c_{j-d}, ..., c_{j-1})  when it chooses
// c_j, whatever the split between observation and action delay (they are equivalent for the
// agent, Katsikopoulos and Engelbrecht 2003; paper equations (6) and (38)).
//
// Episode end. A termination or time-limit truncation of the true environment at transition m
// reaches the agent with the feedback of m, d steps later; the wrapper stops stepping the
// true environment at once and only delivers what is still in the pipe. This holds also when
// the end falls inside the blind no-op steps of Reset: the agent then sees the remaining
// feedback, ending with the flagged transition, and the temporary buffer stores no tuple whose
// augmented state would reach before y_0. (The official code keeps stepping after the end and
// ends the episode at the agent's own step count; see docs/deep.md.)
#pragma once

#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include "bpql/deep/envs/env.hpp"
#include "bpql/deep/nn/mlp.hpp"

namespace bpql::deep {

/// Feedback that reaches the agent after one of its steps.
struct DelayedFeedback {
  const double* observation = nullptr;  // y_{k+1}, observation_dim values (valid until next call)
  double reward = 0.0;                  // r_k
  bool terminated = false;
  bool truncated = false;
  /// The agent's episode is over: this feedback carries the true episode's end.
  bool done() const { return terminated || truncated; }
};

/// An environment seen through constant observation and action delays.
class DelayedEnvironment {
 public:
  /// Wraps `inner` (not owned; must outlive this) with delays >= 0.
  DelayedEnvironment(Environment* inner, int observation_delay, int action_delay);

  int observation_delay() const { return obs_delay_; }
  int action_delay() const { return act_delay_; }
  int delay() const { return obs_delay_ + act_delay_; }
  Environment& inner() { return *inner_; }

  /// Starts an episode: resets the true environment with `seed`, queues d_a no-ops in the
  /// action pipe, takes the d_o blind no-op steps, and returns y_0 (valid until next call).
  /// With `start_actions` (d * action_dim values) the first d actions c_0..c_{d-1} are those
  /// instead of no-ops (Algorithm 1 allows random ones: a task like CartPole falls during d
  /// steps of a constant push).
  const double* Reset(std::uint64_t seed, const double* start_actions = nullptr);
  /// Sends the agent's next action (action_dim values) and returns the feedback that arrives.
  /// Precondition: the previous feedback was not done().
  DelayedFeedback Step(const double* action);
  /// Steps the true environment took in this episode (blind no-ops included).
  int inner_steps() const { return inner_steps_; }
  /// Sum of the true environment's rewards so far in this episode (delivered or not).
  double true_return() const { return true_return_; }

 private:
  void Apply(const double* agent_action);

  Environment* inner_;
  int obs_delay_, act_delay_, obs_dim_, act_dim_;
  std::vector<double> noop_, applied_;
  std::vector<double> action_pipe_;  // ring of d_a actions waiting to be applied
  int action_head_ = 0;
  // Ring of up to d_o + 1 feedback packets waiting to be delivered (observation, reward, flags).
  std::vector<double> packet_obs_, packet_reward_;
  std::vector<char> packet_terminated_, packet_truncated_;
  int packet_head_ = 0, packet_count_ = 0, packet_slots_ = 1;
  std::vector<double> delivered_obs_;
  bool inner_done_ = false;
  int inner_steps_ = 0;
  double true_return_ = 0.0;
};

/// One expanded transition tuple of Algorithm 1 (line 21), as views into TemporaryBuffer:
/// (s̄_m, y_m, c_m, r_m, s̄_{m+1}, y_{m+1}) with s̄_m = (y_{m-d}, c_{m-d}, ..., c_{m-1}).
struct ExpandedTransition {
  const float* augmented_state = nullptr;       // s̄_m: obs_dim + d * act_dim values
  const float* state = nullptr;                 // y_m
  const float* action = nullptr;                // c_m
  float reward = 0.0f;                          // r_m
  const float* next_augmented_state = nullptr;  // s̄_{m+1}
  const float* next_state = nullptr;            // y_{m+1}
  bool terminated = false;                      // y_{m+1} is terminal: no bootstrap
};

/// The temporary buffer B of Algorithm 1: the last observed states and the recent actions,
/// from which it forms the current augmented state and, once enough history exists, the
/// expanded tuple of each newly observed transition. Actions here are in the agent's units
/// (normalised to [-1, 1] for continuous tasks; the index for discrete ones).
class TemporaryBuffer {
 public:
  TemporaryBuffer(int obs_dim, int act_dim, int delay);
  int augmented_dim() const { return obs_dim_ + delay_ * act_dim_; }
  int delay() const { return delay_; }

  /// Starts an episode with y_0 and the d no-op actions c_0..c_{d-1} (all `noop_action`).
  void Reset(const double* first_observation, const float* noop_action);
  /// Starts an episode with y_0 and the given first actions (d * act_dim values, c_0 first).
  void ResetWithStartActions(const double* first_observation, const float* start_actions);
  /// The current augmented state s̄_j = (y_{j-d}, c_{j-d}, ..., c_{j-1}), oldest action first.
  const float* augmented_state() const { return current_.data(); }
  /// The latest observed state y_{j-d} (the first obs_dim values of augmented_state()).
  const float* latest_state() const { return current_.data(); }
  /// Action c_{j-d+i} of the current augmented state, i in [0, d).
  const float* pending_action(int i) const { return current_.data() + obs_dim_ + i * act_dim_; }

  /// Records the chosen action c_j and the feedback (y_{j+1-d}, r_{j-d}, terminated) that
  /// arrived. Returns true when Algorithm 1 stores a tuple for m = j - d (that is m >= d), then
  /// available from transition() until the next call.
  bool Push(const float* action, const double* observation, double reward, bool terminated);
  const ExpandedTransition& transition() const { return transition_; }

 private:
  const float* StateAt(long m) const { return states_.data() + (m % state_slots_) * obs_dim_; }
  const float* ActionAt(long k) const { return actions_.data() + (k % action_slots_) * act_dim_; }
  void BuildAugmented(long m, float* out) const;  // s̄_m into out

  int obs_dim_, act_dim_, delay_;
  long state_slots_, action_slots_;
  std::vector<float> states_, actions_;  // rings indexed by m and by k
  long num_states_ = 0, num_actions_ = 0;
  std::vector<float> current_, aug_m_, aug_next_;
  ExpandedTransition transition_;
};

/// Preallocated replay memory of transitions (ring; the oldest entries are overwritten).
/// Each entry holds an actor state, a critic state (either may have dimension 0 when an agent
/// does not need it), the action, reward, terminal flag and the next actor/critic states.
class ReplayMemory {
 public:
  ReplayMemory(int actor_state_dim, int critic_state_dim, int act_dim, long capacity);
  long size() const { return size_; }
  long capacity() const { return capacity_; }

  /// Copies one transition in (pointers to the dimensions given at construction; those of
  /// dimension 0 may be null).
  void Add(const float* actor_state, const float* critic_state, const float* action, float reward,
           bool terminated, const float* next_actor_state, const float* next_critic_state);

  /// A minibatch: one column per sample.
  struct Batch {
    Matrix actor_state, critic_state, action, next_actor_state, next_critic_state;
    RowVector reward, not_terminated;
    std::vector<long> drawn;  // the entries the last Sample drew, in column order
  };
  /// Sizes `batch` for `n` samples (allocates; once).
  void MakeBatch(int n, Batch* batch) const;
  /// Fills `batch` (made by MakeBatch) with uniformly drawn entries, with replacement.
  /// Precondition: size() > 0.
  void Sample(Rng& rng, Batch* batch) const;

  /// Writes the stored entries (binary, "BPQLRPL1", with a checksum trailer, atomically) so
  /// that Load restores the memory exactly. The message of a failure names `path`.
  Status Save(const std::string& path) const;
  /// Reads what Save wrote for a memory of the same dimensions and capacity. A damaged,
  /// truncated or mismatched file, or one with a non-finite entry, is refused (InvalidArgument
  /// naming `path`) and leaves the memory empty.
  Status Load(const std::string& path);

 private:
  int actor_dim_, critic_dim_, act_dim_;
  long capacity_, size_ = 0, next_ = 0;
  Matrix actor_, critic_, action_, next_actor_, next_critic_;
  RowVector reward_, not_terminated_;
};

}  // namespace bpql::deep
