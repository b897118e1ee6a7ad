#include "bpql/delay/simulator.hpp"

#include <fmt/format.h>

namespace bpql {

Status DelayedEnvironment::Create(const FiniteMdp& mdp, const SimulatorOptions& options, DelayedEnvironment* env) {
  if (options.observation_delay < 0 || options.action_delay < 0)
    return Status::InvalidArgument(fmt::format("delays must be >= 0 (observation {}, action {})",
                                               options.observation_delay, options.action_delay));
  if (options.filler_action < -1 || options.filler_action >= mdp.num_actions)
    return Status::InvalidArgument(fmt::format("filler action {} is not -1 (uniform) or an action 0..{}",
                                               options.filler_action, mdp.num_actions - 1));
  if (options.horizon < 0) return Status::InvalidArgument(fmt::format("horizon {} is negative", options.horizon));
  DelayedEnvironment out;
  BPQL_RETURN_IF_ERROR(
      AugmentedSpace::Create(mdp.num_states, mdp.num_actions, options.total_delay(), &out.space_));
  out.mdp_ = &mdp;
  out.options_ = options;
  out.rng_.Seed(options.seed);
  // The oldest entry still needed is τ = t - d - d_o and the newest u_{t+d_a}: a span of
  // 2d + 1 steps at most, so 2d + 4 slots never overwrite a live one.
  out.ring_ = 2 * static_cast<std::int64_t>(options.total_delay()) + 4;
  out.states_.assign(static_cast<std::size_t>(out.ring_), -1);
  out.actions_.assign(static_cast<std::size_t>(out.ring_), -1);
  out.augmented_.assign(static_cast<std::size_t>(out.ring_), -1);
  *env = std::move(out);
  env->Reset();
  return Status::Ok();
}

int DelayedEnvironment::Filler() {
  if (options_.filler_action >= 0) return options_.filler_action;
  return static_cast<int>(rng_.UniformInt(static_cast<std::uint64_t>(mdp_->num_actions)));
}

void DelayedEnvironment::Reset() {
  step_ = 0;
  done_ = false;
  StateAt(0) = rng_.Categorical(mdp_->initial, mdp_->num_states);
  for (int k = 0; k < options_.action_delay; ++k) ActionAt(k) = Filler();
  if (options_.record_history) {
    hist_states_.assign(1, StateAt(0));
    hist_actions_.clear();
    for (int k = 0; k < options_.action_delay; ++k) hist_actions_.push_back(ActionAt(k));
    hist_rewards_.clear();
  }
  // Without observation delay s̄_0 = (x_0, pipeline) is known before the first step.
  if (options_.observation_delay == 0) AugmentedAt(0) = FormAugmentedState(0);
}

std::int64_t DelayedEnvironment::FormAugmentedState(std::int64_t tau) {
  const int d = options_.total_delay();
  std::int64_t window = 0;
  for (int k = 0; k < d; ++k) window = window * mdp_->num_actions + ActionAt(tau + k);
  return space_.Index(StateAt(tau), window);
}

std::int64_t DelayedEnvironment::CurrentAugmentedState() const {
  const std::int64_t tau = step_ - options_.observation_delay;
  return augmented_[static_cast<std::size_t>(tau % ring_)];
}

Status DelayedEnvironment::Step(int action, StepOutcome* outcome) {
  if (done_) return Status::InvalidArgument("Step after the episode's horizon: call Reset first");
  const int d_o = options_.observation_delay, d_a = options_.action_delay, d = options_.total_delay();
  const std::int64_t t = step_;
  StepOutcome out;
  out.step = t;
  out.decided = NeedsDecision();
  if (out.decided) {
    if (action < 0 || action >= mdp_->num_actions)
      return Status::InvalidArgument(fmt::format("action {} is not in 0..{}", action, mdp_->num_actions - 1));
    out.action = action;
    out.observed_before = StateAt(t - d_o);
  } else {
    out.action = Filler();
  }
  ActionAt(t + d_a) = out.action;

  // The hidden environment step: u_t acts on x_t.
  const int x = StateAt(t), u = ActionAt(t);
  const double r = mdp_->rewards(x, u);
  int last_positive = -1;
  const double draw = rng_.Uniform();
  double acc = 0.0;
  int x_next = -1;
  for (SparseRowMatrix::InnerIterator it(mdp_->P(u), x); it; ++it) {
    if (it.value() > 0.0) last_positive = static_cast<int>(it.col());
    acc += it.value();
    if (draw < acc) {
      x_next = static_cast<int>(it.col());
      break;
    }
  }
  if (x_next < 0) x_next = last_positive;  // rounding left the draw above the row's total
  StateAt(t + 1) = x_next;
  if (options_.record_history) {
    hist_states_.push_back(x_next);
    hist_actions_.push_back(out.action);
    hist_rewards_.push_back(r);
  }

  // What reaches the agent at the end of the step: x_{t+1-d_o} and r_{t-d_o}.
  if (t + 1 - d_o >= 0) out.observed_after = StateAt(t + 1 - d_o);
  if (t - d_o >= 0) {
    out.reward_delivered = true;
    out.delivered_reward = mdp_->rewards(StateAt(t - d_o), ActionAt(t - d_o));
  }
  // s̄_{t+1-d_o}, the augmented state of the next step, is complete now.
  if (t + 1 - d_o >= 0) AugmentedAt(t + 1 - d_o) = FormAugmentedState(t + 1 - d_o);

  // Algorithm 1's tuple for τ = t - d - d_o, whose successor state x_{τ+d+1} just arrived.
  const std::int64_t tau = t - d - d_o;
  if (tau >= 0) {
    out.has_transition = true;
    DelayedTransition& tr = out.transition;
    tr.tau = tau;
    tr.augmented_state = AugmentedAt(tau);
    tr.next_augmented_state = AugmentedAt(tau + 1);
    tr.state = StateAt(tau + d);
    tr.action = ActionAt(tau + d);
    tr.reward = mdp_->rewards(tr.state, tr.action);
    tr.next_state = StateAt(tau + d + 1);
  }
  ++step_;
  if (options_.horizon > 0 && step_ >= options_.horizon) {
    done_ = true;
    out.episode_end = true;
  }
  *outcome = out;
  return Status::Ok();
}

Eigen::VectorXd InitialAugmentedLaw(const FiniteMdp& mdp, const AugmentedSpace& space, int filler_action) {
  Eigen::VectorXd law = Eigen::VectorXd::Zero(space.size());
  const std::int64_t windows = space.num_windows();
  std::int64_t no_op_window = 0;
  if (filler_action >= 0)
    for (int k = 0; k < space.delay(); ++k) no_op_window = no_op_window * space.num_actions() + filler_action;
  for (int s = 0; s < space.num_states(); ++s) {
    if (filler_action < 0) {
      for (std::int64_t w = 0; w < windows; ++w) law[space.Index(s, w)] = mdp.initial[s] / static_cast<double>(windows);
    } else {
      law[space.Index(s, no_op_window)] = mdp.initial[s];
    }
  }
  return law;
}

}  // namespace bpql
