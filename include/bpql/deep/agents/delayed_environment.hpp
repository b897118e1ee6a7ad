// Constant delays around any Environment (the paper's constant-delay MDP, Section 3).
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
#include <vector>

#include "bpql/deep/envs/env.hpp"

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

}  // namespace bpql::deep
