// Environments for the deep trainer: an interface that every task (built-in or MuJoCo, see
// mujoco_env.hpp) implements, and three classic-control tasks that follow Gymnasium's definitions of
// dynamics, reward, termination and time limit: Pendulum-v1, MountainCarContinuous-v0 and
// CartPole-v1.
//
// Observations and actions are doubles. A continuous action is a vector within
// [ActionLow, ActionHigh]; a discrete action is one value holding the action index (0, 1, ...).
#pragma once

#include <cstdint>
#include <functional>
#include <memory>
#include <string>
#include <vector>

#include "bpql/support/random.hpp"
#include "bpql/support/status.hpp"

namespace bpql::deep {

/// The random stream of Reset(seed), the same for every environment: each reset draws from
/// its own stream (Gymnasium-style reset(seed) reproducibility).
Rng ResetRng(std::uint64_t seed);

/// What one environment step reports besides the next observation.
struct StepResult {
  double reward = 0.0;
  bool terminated = false;  // reached a terminal state of the MDP (no bootstrapping)
  bool truncated = false;   // stopped by the time limit (bootstrapping still valid)
};

/// A reinforcement-learning task with Gymnasium's reset/step protocol.
class Environment {
 public:
  virtual ~Environment() = default;
  /// Short name, e.g. "pendulum".
  virtual std::string name() const = 0;
  virtual int observation_dim() const = 0;
  /// Continuous: the action vector's length. Discrete: 1 (the index).
  virtual int action_dim() const = 0;
  virtual bool discrete() const { return false; }
  /// Number of discrete actions (0 for continuous tasks).
  virtual int num_actions() const { return 0; }
  /// Bounds of each continuous action component (empty for discrete tasks).
  virtual const std::vector<double>& action_low() const = 0;
  virtual const std::vector<double>& action_high() const = 0;
  /// The action used for "no-op" steps of a delayed start (zero force where possible).
  virtual std::vector<double> NoOpAction() const = 0;
  /// Steps after which an episode is truncated.
  virtual int max_episode_steps() const = 0;

  /// Starts an episode drawn from `seed` (the same seed gives the same start) and writes the
  /// first observation into obs (observation_dim values).
  virtual void Reset(std::uint64_t seed, double* obs) = 0;
  /// Applies `action` (action_dim values, clipped to the bounds as Gymnasium does), writes the
  /// next observation. The time-limit truncation is reported on the max_episode_steps-th step.
  /// Precondition: Reset was called and the episode has not ended.
  virtual StepResult Step(const double* action, double* obs) = 0;
  /// Ok while the simulation is sound. A task whose state can become non-finite (a MuJoCo
  /// model that turns unstable) ends the episode (terminated) on the step where it happens and
  /// reports here, until the next Reset, a NonFinite status naming the model and the step;
  /// a trainer checks it at the end of each episode instead of learning from garbage.
  virtual Status Health() const { return Status::Ok(); }
};

/// Pendulum-v1: swing up and balance; obs (cos th, sin th, th_dot); torque in [-2, 2];
/// reward -(th^2 + 0.1 th_dot^2 + 0.001 u^2) with th normalised to [-pi, pi); 200 steps.
class Pendulum final : public Environment {
 public:
  std::string name() const override { return "pendulum"; }
  int observation_dim() const override { return 3; }
  int action_dim() const override { return 1; }
  const std::vector<double>& action_low() const override { return low_; }
  const std::vector<double>& action_high() const override { return high_; }
  std::vector<double> NoOpAction() const override { return {0.0}; }
  int max_episode_steps() const override { return 200; }
  void Reset(std::uint64_t seed, double* obs) override;
  StepResult Step(const double* action, double* obs) override;
  /// Hidden state (angle, angular velocity) for tests.
  double theta() const { return theta_; }
  double theta_dot() const { return theta_dot_; }

 private:
  void Observe(double* obs) const;
  std::vector<double> low_{-2.0}, high_{2.0};
  double theta_ = 0.0, theta_dot_ = 0.0;
  int steps_ = 0;
};

/// MountainCarContinuous-v0: obs (position, velocity); force in [-1, 1]; reward 100 on
/// reaching position >= 0.45 (terminal) minus 0.1 u^2 per step; 999 steps.
class MountainCarContinuous final : public Environment {
 public:
  std::string name() const override { return "mountaincar"; }
  int observation_dim() const override { return 2; }
  int action_dim() const override { return 1; }
  const std::vector<double>& action_low() const override { return low_; }
  const std::vector<double>& action_high() const override { return high_; }
  std::vector<double> NoOpAction() const override { return {0.0}; }
  int max_episode_steps() const override { return 999; }
  void Reset(std::uint64_t seed, double* obs) override;
  StepResult Step(const double* action, double* obs) override;

 private:
  std::vector<double> low_{-1.0}, high_{1.0};
  double position_ = 0.0, velocity_ = 0.0;
  int steps_ = 0;
};

/// CartPole-v1: obs (x, x_dot, theta, theta_dot); actions 0 (push left) and 1 (push right);
/// reward 1 per step; terminates when |x| > 2.4 or |theta| > 12 degrees; 500 steps.
/// Its no-op action is 0 (the task has none; a delayed start pushes left).
class CartPole final : public Environment {
 public:
  std::string name() const override { return "cartpole"; }
  int observation_dim() const override { return 4; }
  int action_dim() const override { return 1; }
  bool discrete() const override { return true; }
  int num_actions() const override { return 2; }
  const std::vector<double>& action_low() const override { return empty_; }
  const std::vector<double>& action_high() const override { return empty_; }
  std::vector<double> NoOpAction() const override { return {0.0}; }
  int max_episode_steps() const override { return 500; }
  void Reset(std::uint64_t seed, double* obs) override;
  StepResult Step(const double* action, double* obs) override;
  static constexpr double kThetaThreshold = 12.0 * 2.0 * 3.14159265358979323846 / 360.0;
  static constexpr double kXThreshold = 2.4;

 private:
  std::vector<double> empty_;
  double state_[4] = {0, 0, 0, 0};
  int steps_ = 0;
};

/// Adds N(0, sigma^2) noise to every continuous action component before the inner
/// environment clips it (the stochastic actuator of the paper's Section 5.2).
class ActuatorNoise final : public Environment {
 public:
  /// Takes ownership of `inner` (a continuous task); `sigma` >= 0.
  ActuatorNoise(std::unique_ptr<Environment> inner, double sigma, std::uint64_t seed);
  std::string name() const override { return inner_->name(); }
  Status Health() const override { return inner_->Health(); }
  int observation_dim() const override { return inner_->observation_dim(); }
  int action_dim() const override { return inner_->action_dim(); }
  const std::vector<double>& action_low() const override { return inner_->action_low(); }
  const std::vector<double>& action_high() const override { return inner_->action_high(); }
  std::vector<double> NoOpAction() const override { return inner_->NoOpAction(); }
  int max_episode_steps() const override { return inner_->max_episode_steps(); }
  void Reset(std::uint64_t seed, double* obs) override;
  StepResult Step(const double* action, double* obs) override;
  /// The noise generator, so that a training run can save its state in a resume point and
  /// continue the same noise after a restart.
  Rng& noise_rng() { return rng_; }

 private:
  std::unique_ptr<Environment> inner_;
  double sigma_;
  Rng rng_;
  std::vector<double> noisy_;
};

/// Names accepted by MakeEnvironment: the built-in tasks, then the registered ones (sorted).
std::vector<std::string> EnvironmentNames();

/// Makes a fresh instance of a task that is not built in (RegisterEnvironment).
using EnvironmentFactory = std::function<Status(std::unique_ptr<Environment>* env)>;

/// Registers `factory` as the maker of the task called `name`, so that MakeEnvironment, and
/// with it Train, ResumeTraining and the evaluations, builds it like a built-in task (each
/// call a fresh instance: a run makes one for validation, one for training and one per
/// evaluation). This is how the Python package trains on a Python environment. `name` is 1 to
/// 100 characters of letters, digits and "._:-", and not a built-in name; registering a name
/// again replaces its factory. Thread-safe; the factory runs on the thread that calls
/// MakeEnvironment, outside the registry's lock. InvalidArgument naming the name otherwise.
[[nodiscard]] Status RegisterEnvironment(const std::string& name, EnvironmentFactory factory);

/// Removes the registration of `name` (nothing when there is none). Runs already holding
/// an instance keep it.
void UnregisterEnvironment(const std::string& name);

/// Builds the task called `name` ("pendulum", "mountaincar", "cartpole", a MuJoCo task:
/// "InvertedPendulum", "HalfCheetah", "Hopper", "Walker2d", "Swimmer", "Reacher", or a
/// registered one: RegisterEnvironment), wrapped in
/// ActuatorNoise when actuator_noise > 0 (continuous tasks only). Fails with a message
/// naming the task when it is unknown or the noise does not apply.
Status MakeEnvironment(const std::string& name, double actuator_noise, std::uint64_t noise_seed,
                       std::unique_ptr<Environment>* env);
/// The same, with the MuJoCo task's model loaded from the MJCF file `model_file` (empty: the
/// project's built-in model; non-empty for a non-MuJoCo task is an error).
Status MakeEnvironment(const std::string& name, const std::string& model_file, double actuator_noise,
                       std::uint64_t noise_seed, std::unique_ptr<Environment>* env);
/// The same, with the task made by `factory` when it is set (a task of the caller's own, which
/// travels with one run instead of being registered by name for the whole process; `name` is
/// then only used in messages), by name otherwise. ActuatorNoise is applied either way.
Status MakeEnvironment(const std::string& name, const std::string& model_file, const EnvironmentFactory& factory,
                       double actuator_noise, std::uint64_t noise_seed, std::unique_ptr<Environment>* env);

}  // namespace bpql::deep
