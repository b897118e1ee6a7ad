#include "bpql/deep/envs/env.hpp"

#include <algorithm>
#include <cmath>
#include <map>
#include <mutex>
#include <numbers>

#include "bpql/deep/envs/mujoco_env.hpp"

namespace bpql::deep {

// Each reset draws from its own stream: Gymnasium-style reset(seed) reproducibility.
Rng ResetRng(std::uint64_t seed) { return Rng(seed ^ 0x5eedba5e0000ULL); }

// ---- Pendulum-v1 ----------------------------------------------------------------------
void Pendulum::Observe(double* obs) const {
  obs[0] = std::cos(theta_);
  obs[1] = std::sin(theta_);
  obs[2] = theta_dot_;
}

void Pendulum::Reset(std::uint64_t seed, double* obs) {
  Rng rng = ResetRng(seed);
  theta_ = rng.Uniform(-std::numbers::pi, std::numbers::pi);
  theta_dot_ = rng.Uniform(-1.0, 1.0);
  steps_ = 0;
  Observe(obs);
}

StepResult Pendulum::Step(const double* action, double* obs) {
  constexpr double g = 10.0, m = 1.0, l = 1.0, dt = 0.05, max_speed = 8.0;
  const double u = std::clamp(action[0], -2.0, 2.0);
  const double angle = std::fmod(theta_ + std::numbers::pi, 2.0 * std::numbers::pi);
  const double normalised = (angle < 0 ? angle + 2.0 * std::numbers::pi : angle) - std::numbers::pi;
  const double cost = normalised * normalised + 0.1 * theta_dot_ * theta_dot_ + 0.001 * u * u;
  double new_theta_dot = theta_dot_ + (3.0 * g / (2.0 * l) * std::sin(theta_) + 3.0 / (m * l * l) * u) * dt;
  new_theta_dot = std::clamp(new_theta_dot, -max_speed, max_speed);
  theta_ += new_theta_dot * dt;
  theta_dot_ = new_theta_dot;
  ++steps_;
  Observe(obs);
  return {-cost, false, steps_ >= max_episode_steps()};
}

// ---- MountainCarContinuous-v0 --------------------------------------------------------
void MountainCarContinuous::Reset(std::uint64_t seed, double* obs) {
  Rng rng = ResetRng(seed);
  position_ = rng.Uniform(-0.6, -0.4);
  velocity_ = 0.0;
  steps_ = 0;
  obs[0] = position_;
  obs[1] = velocity_;
}

StepResult MountainCarContinuous::Step(const double* action, double* obs) {
  constexpr double min_position = -1.2, max_position = 0.6, max_speed = 0.07;
  constexpr double goal_position = 0.45, goal_velocity = 0.0, power = 0.0015;
  const double force = std::clamp(action[0], -1.0, 1.0);
  velocity_ += force * power - 0.0025 * std::cos(3.0 * position_);
  velocity_ = std::clamp(velocity_, -max_speed, max_speed);
  position_ += velocity_;
  position_ = std::clamp(position_, min_position, max_position);
  if (position_ == min_position && velocity_ < 0) velocity_ = 0.0;
  const bool terminated = position_ >= goal_position && velocity_ >= goal_velocity;
  double reward = terminated ? 100.0 : 0.0;
  reward -= 0.1 * action[0] * action[0];  // Gymnasium charges the unclipped action
  ++steps_;
  obs[0] = position_;
  obs[1] = velocity_;
  return {reward, terminated, steps_ >= max_episode_steps()};  // TimeLimit: independent of terminated
}

// ---- CartPole-v1 ---------------------------------------------------------------------
void CartPole::Reset(std::uint64_t seed, double* obs) {
  Rng rng = ResetRng(seed);
  for (double& v : state_) v = rng.Uniform(-0.05, 0.05);
  steps_ = 0;
  std::copy(state_, state_ + 4, obs);
}

StepResult CartPole::Step(const double* action, double* obs) {
  constexpr double gravity = 9.8, masscart = 1.0, masspole = 0.1, total_mass = masspole + masscart;
  constexpr double length = 0.5, polemass_length = masspole * length, force_mag = 10.0, tau = 0.02;
  double& x = state_[0];
  double& x_dot = state_[1];
  double& theta = state_[2];
  double& theta_dot = state_[3];
  const double force = action[0] >= 0.5 ? force_mag : -force_mag;
  const double costheta = std::cos(theta), sintheta = std::sin(theta);
  const double temp = (force + polemass_length * theta_dot * theta_dot * sintheta) / total_mass;
  const double thetaacc = (gravity * sintheta - costheta * temp) /
                          (length * (4.0 / 3.0 - masspole * costheta * costheta / total_mass));
  const double xacc = temp - polemass_length * thetaacc * costheta / total_mass;
  x += tau * x_dot;  // explicit Euler, Gymnasium's default kinematics integrator
  x_dot += tau * xacc;
  theta += tau * theta_dot;
  theta_dot += tau * thetaacc;
  ++steps_;
  std::copy(state_, state_ + 4, obs);
  const bool terminated = x < -kXThreshold || x > kXThreshold || theta < -kThetaThreshold || theta > kThetaThreshold;
  return {1.0, terminated, steps_ >= max_episode_steps()};
}

// ---- Actuator noise ------------------------------------------------------------------
ActuatorNoise::ActuatorNoise(std::unique_ptr<Environment> inner, double sigma, std::uint64_t seed)
    : inner_(std::move(inner)), sigma_(sigma), rng_(seed), noisy_(static_cast<std::size_t>(inner_->action_dim())) {}

void ActuatorNoise::Reset(std::uint64_t seed, double* obs) { inner_->Reset(seed, obs); }

StepResult ActuatorNoise::Step(const double* action, double* obs) {
  for (std::size_t i = 0; i < noisy_.size(); ++i) noisy_[i] = action[i] + sigma_ * rng_.Normal();
  return inner_->Step(noisy_.data(), obs);
}

namespace {

std::vector<std::string> BuiltInEnvironmentNames() {
  std::vector<std::string> names = {"pendulum", "mountaincar", "cartpole"};
  for (const std::string& n : MujocoTaskNames()) names.push_back(n);
  return names;
}

// The registered tasks. A function-local static: registration may happen during static
// initialisation of another translation unit.
struct EnvironmentRegistry {
  std::mutex mutex;
  std::map<std::string, EnvironmentFactory> factories;
};
EnvironmentRegistry& Registry() {
  static EnvironmentRegistry registry;
  return registry;
}

EnvironmentFactory FindRegistered(const std::string& name) {
  EnvironmentRegistry& r = Registry();
  std::lock_guard<std::mutex> lock(r.mutex);
  auto it = r.factories.find(name);
  return it == r.factories.end() ? EnvironmentFactory() : it->second;
}

}  // namespace

std::vector<std::string> EnvironmentNames() {
  std::vector<std::string> names = BuiltInEnvironmentNames();
  EnvironmentRegistry& r = Registry();
  std::lock_guard<std::mutex> lock(r.mutex);
  for (const auto& [name, factory] : r.factories) names.push_back(name);
  return names;
}

Status RegisterEnvironment(const std::string& name, EnvironmentFactory factory) {
  const bool printable = !name.empty() && name.size() <= 100 && std::all_of(name.begin(), name.end(), [](char c) {
    return (c >= 'a' && c <= 'z') || (c >= 'A' && c <= 'Z') || (c >= '0' && c <= '9') || c == '.' || c == '_' ||
           c == ':' || c == '-';
  });
  if (!printable)
    return Status::InvalidArgument("an environment's name is 1 to 100 letters, digits and \"._:-\"; '" +
                                   name.substr(0, 100) + "' is not");
  const std::vector<std::string> built_in = BuiltInEnvironmentNames();
  if (std::find(built_in.begin(), built_in.end(), name) != built_in.end())
    return Status::InvalidArgument("'" + name + "' is a built-in environment; a registered one needs another name");
  if (!factory) return Status::InvalidArgument("the factory of environment '" + name + "' is empty");
  EnvironmentRegistry& r = Registry();
  std::lock_guard<std::mutex> lock(r.mutex);
  r.factories[name] = std::move(factory);
  return Status::Ok();
}

void UnregisterEnvironment(const std::string& name) {
  EnvironmentFactory removed;  // destroyed after the lock is released: it may take other locks
  EnvironmentRegistry& r = Registry();
  std::lock_guard<std::mutex> lock(r.mutex);
  auto it = r.factories.find(name);
  if (it == r.factories.end()) return;
  removed = std::move(it->second);
  r.factories.erase(it);
}

Status MakeEnvironment(const std::string& name, double actuator_noise, std::uint64_t noise_seed,
                       std::unique_ptr<Environment>* env) {
  return MakeEnvironment(name, "", actuator_noise, noise_seed, env);
}

Status MakeEnvironment(const std::string& name, const std::string& model_file, double actuator_noise,
                       std::uint64_t noise_seed, std::unique_ptr<Environment>* env) {
  return MakeEnvironment(name, model_file, EnvironmentFactory(), actuator_noise, noise_seed, env);
}

Status MakeEnvironment(const std::string& name, const std::string& model_file, const EnvironmentFactory& factory,
                       double actuator_noise, std::uint64_t noise_seed, std::unique_ptr<Environment>* env) {
  std::unique_ptr<Environment> made;
  MujocoTask task;
  const bool mujoco = !factory && ParseMujocoTask(name, &task);
  if (!model_file.empty() && !mujoco)
    return Status::InvalidArgument("a model file applies to the MuJoCo tasks only, not to '" + name + "'");
  if (factory) {
    BPQL_RETURN_IF_ERROR(factory(&made));
    if (made == nullptr) return Status::InvalidArgument("the factory of environment '" + name + "' made nothing");
  } else if (name == "pendulum")
    made = std::make_unique<Pendulum>();
  else if (name == "mountaincar")
    made = std::make_unique<MountainCarContinuous>();
  else if (name == "cartpole")
    made = std::make_unique<CartPole>();
  else if (mujoco) {
    std::unique_ptr<MujocoEnvironment> m;
    BPQL_RETURN_IF_ERROR(MujocoEnvironment::Create(task, model_file, &m));
    made = std::move(m);
  } else if (EnvironmentFactory registered = FindRegistered(name)) {
    BPQL_RETURN_IF_ERROR(registered(&made));
    if (made == nullptr) return Status::InvalidArgument("the factory of environment '" + name + "' made nothing");
  } else if (name.rfind("python:", 0) == 0) {
    // A run of bpql.train on a Python environment (Gymnasium's tasks included): recorded so,
    // and made again only where its Python is.
    return Status::InvalidArgument("'" + name + "' is a Python environment (bpql.train's): only Python makes it again: "
                                   "bpql.load_agent(RUN, env=...).evaluate(), bpql.resume(RUN, env=...)");
  } else {
    std::string all;
    for (const std::string& n : EnvironmentNames()) all += (all.empty() ? "" : ", ") + n;
    return Status::InvalidArgument("unknown environment '" + name + "' (" + all + ")");
  }
  if (actuator_noise < 0) return Status::InvalidArgument("actuator noise must be >= 0");
  if (actuator_noise > 0) {
    if (made->discrete()) return Status::InvalidArgument("actuator noise needs a continuous task, not '" + name + "'");
    made = std::make_unique<ActuatorNoise>(std::move(made), actuator_noise, noise_seed);
  }
  *env = std::move(made);
  return Status::Ok();
}

}  // namespace bpql::deep
