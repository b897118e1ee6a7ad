#include "bpql/deep/agents/delayed_environment.hpp"

#include <algorithm>

namespace bpql::deep {

DelayedEnvironment::DelayedEnvironment(Environment* inner, int observation_delay, int action_delay)
    : inner_(inner),
      obs_delay_(observation_delay),
      act_delay_(action_delay),
      obs_dim_(inner->observation_dim()),
      act_dim_(inner->action_dim()),
      noop_(inner->NoOpAction()),
      applied_(static_cast<std::size_t>(act_dim_)),
      action_pipe_(static_cast<std::size_t>(action_delay * act_dim_)),
      packet_slots_(observation_delay + 1) {
  packet_obs_.resize(static_cast<std::size_t>(packet_slots_ * obs_dim_));
  packet_reward_.resize(static_cast<std::size_t>(packet_slots_));
  packet_terminated_.resize(static_cast<std::size_t>(packet_slots_));
  packet_truncated_.resize(static_cast<std::size_t>(packet_slots_));
  delivered_obs_.resize(static_cast<std::size_t>(obs_dim_));
}

void DelayedEnvironment::Apply(const double* agent_action) {
  // The action pipe turns the agent's action into the one due now.
  if (act_delay_ == 0) {
    std::copy(agent_action, agent_action + act_dim_, applied_.begin());
  } else {
    double* slot = action_pipe_.data() + action_head_ * act_dim_;
    std::copy(slot, slot + act_dim_, applied_.begin());
    std::copy(agent_action, agent_action + act_dim_, slot);
    action_head_ = (action_head_ + 1) % act_delay_;
  }
  if (inner_done_) return;  // the true episode is over: nothing more to feed back
  const int tail = (packet_head_ + packet_count_) % packet_slots_;
  const StepResult r = inner_->Step(applied_.data(), packet_obs_.data() + tail * obs_dim_);
  packet_reward_[tail] = r.reward;
  packet_terminated_[tail] = r.terminated;
  packet_truncated_[tail] = r.truncated;
  ++packet_count_;
  ++inner_steps_;
  true_return_ += r.reward;
  inner_done_ = r.terminated || r.truncated;
}

const double* DelayedEnvironment::Reset(std::uint64_t seed, const double* start_actions) {
  inner_done_ = false;
  inner_steps_ = 0;
  true_return_ = 0.0;
  action_head_ = 0;
  for (int i = 0; i < act_delay_; ++i) {
    const double* c = start_actions != nullptr ? start_actions + i * act_dim_ : noop_.data();
    std::copy(c, c + act_dim_, action_pipe_.begin() + i * act_dim_);
  }
  packet_head_ = 0;
  packet_count_ = 1;
  inner_->Reset(seed, packet_obs_.data());
  for (int i = 0; i < obs_delay_; ++i)  // blind steps
    Apply(start_actions != nullptr ? start_actions + (act_delay_ + i) * act_dim_ : noop_.data());
  // Deliver y_0.
  std::copy(packet_obs_.begin(), packet_obs_.begin() + obs_dim_, delivered_obs_.begin());
  packet_head_ = (packet_head_ + 1) % packet_slots_;
  --packet_count_;
  return delivered_obs_.data();
}

DelayedFeedback DelayedEnvironment::Step(const double* action) {
  Apply(action);
  DelayedFeedback f;
  // packet_count_ > 0 holds while the agent's episode runs: each step adds one packet until
  // the true episode ends, and that last packet carries the done flag.
  const int h = packet_head_;
  std::copy(packet_obs_.begin() + h * obs_dim_, packet_obs_.begin() + (h + 1) * obs_dim_, delivered_obs_.begin());
  f.observation = delivered_obs_.data();
  f.reward = packet_reward_[h];
  f.terminated = packet_terminated_[h] != 0;
  f.truncated = packet_truncated_[h] != 0;
  packet_head_ = (packet_head_ + 1) % packet_slots_;
  --packet_count_;
  return f;
}

}  // namespace bpql::deep
