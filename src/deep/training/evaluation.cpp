#include "training/evaluation.hpp"

#include <algorithm>
#include <cmath>

#include <fmt/format.h>


namespace bpql::deep {

namespace {

constexpr std::uint64_t kEvalSeedOffset = 0x00e7a1000000ULL;

}  // namespace

ActionCodec::ActionCodec(const Environment& env)
    : discrete_(env.discrete()),
      width_(env.discrete() ? env.num_actions() : env.action_dim()),
      scaling_(ActionScaling::FromBounds(env.action_low(), env.action_high())),
      low_(env.action_low()),
      high_(env.action_high()),
      noop_(env.NoOpAction()),
      clipped_(low_.size()) {}

void ActionCodec::ToEnv(const float* agent, double* env) const {
  if (!discrete_) {
    scaling_.ToEnv(agent, env);
    return;
  }
  int best = 0;
  for (int i = 1; i < width_; ++i)
    if (agent[i] > agent[best]) best = i;
  env[0] = best;
}

Status ActionCodec::FromEnv(const double* env, float* agent) const {
  if (!discrete_) {
    for (int i = 0; i < width_; ++i) {
      if (!std::isfinite(env[i])) return Status::InvalidArgument(fmt::format("action component {} is {}", i, env[i]));
      clipped_[i] = std::clamp(env[i], low_[i], high_[i]);
    }
    scaling_.ToUnit(clipped_.data(), agent);
    return Status::Ok();
  }
  if (!(env[0] >= 0 && env[0] < width_ && env[0] == static_cast<double>(static_cast<int>(env[0]))))
    return Status::InvalidArgument(fmt::format("action {} is not one of 0..{}", env[0], width_ - 1));
  for (int i = 0; i < width_; ++i) agent[i] = i == static_cast<int>(env[0]) ? 1.0f : 0.0f;
  return Status::Ok();
}

void ActionCodec::NoOp(float* agent) const {
  if (!discrete_) {
    scaling_.ToUnit(noop_.data(), agent);
    return;
  }
  for (int i = 0; i < width_; ++i) agent[i] = i == static_cast<int>(noop_[0]) ? 1.0f : 0.0f;
}

void ActionCodec::Random(Rng& rng, float* agent) const {
  if (!discrete_) {
    for (int i = 0; i < width_; ++i) agent[i] = static_cast<float>(rng.Uniform(-1.0, 1.0));
    return;
  }
  const int pick = static_cast<int>(rng.UniformInt(static_cast<std::uint64_t>(width_)));
  for (int i = 0; i < width_; ++i) agent[i] = i == pick ? 1.0f : 0.0f;
}

AgentConfig AgentConfigFor(const TrainConfig& config, const Environment& env, const ActionCodec& codec) {
  AgentConfig ac = config.agent;
  ac.obs_dim = env.observation_dim();
  ac.act_dim = codec.width();
  ac.delay = ObservationDelay(config) + config.action_delay;
  ac.discrete = codec.discrete();
  ac.log_scale_sum = codec.log_scale_sum();
  return ac;
}

std::uint64_t EpisodeSeed(std::uint64_t seed, long episode) { return seed * 1000003ULL + static_cast<std::uint64_t>(episode); }

EpisodeStarter::EpisodeStarter(const ActionCodec& codec, int delay, int env_action_dim, bool random)
    : codec_(codec),
      delay_(delay),
      env_dim_(env_action_dim),
      random_(random),
      agent_(static_cast<std::size_t>(std::max(1, delay * codec.width()))),
      env_(static_cast<std::size_t>(std::max(1, delay * env_action_dim))) {}

const double* EpisodeStarter::DrawStartActions(std::uint64_t seed) {
  if (!random_ || delay_ == 0) return nullptr;
  Rng rng(seed ^ 0x57a47ULL);
  for (int k = 0; k < delay_; ++k) {
    float* a = agent_.data() + k * codec_.width();
    codec_.Random(rng, a);
    codec_.ToEnv(a, env_.data() + k * env_dim_);
  }
  return env_.data();
}

std::uint64_t EvaluationEpisodeSeed(const TrainConfig& config, long episode) {
  return EpisodeSeed(config.seed + kEvalSeedOffset, episode);
}

EvalPoint Summarise(long step, const std::vector<double>& returns) {
  EvalPoint p;
  p.step = step;
  double sum = 0.0;
  for (double r : returns) sum += r;
  p.mean = sum / static_cast<double>(returns.size());
  double ss = 0.0;
  for (double r : returns) ss += (r - p.mean) * (r - p.mean);
  p.std = std::sqrt(ss / static_cast<double>(returns.size()));
  p.min = *std::min_element(returns.begin(), returns.end());
  p.max = *std::max_element(returns.begin(), returns.end());
  return p;
}

Status RunEvaluation(const TrainConfig& config, long step, const ActionChooser& choose, EvalPoint* point) {
  std::unique_ptr<Environment> env;
  BPQL_RETURN_IF_ERROR(MakeRunEnvironment(config, config.actuator_noise, config.seed + kEvalSeedOffset, &env));
  // With random delays, the constant delay D: what the agent sees is the same (the reduction,
  // random_delay.hpp), and the evaluation's returns with it.
  DelayedEnvironment delayed(env.get(), ObservationDelay(config), config.action_delay);
  const ActionCodec codec(*env);
  const int d = delayed.delay(), a_dim = codec.width();
  TemporaryBuffer buffer(env->observation_dim(), a_dim, d);
  std::vector<float> noop(static_cast<std::size_t>(a_dim)), action(noop.size());
  std::vector<double> env_action(static_cast<std::size_t>(env->action_dim()));
  codec.NoOp(noop.data());
  EpisodeStarter starter(codec, d, env->action_dim(), config.random_start_actions);
  std::vector<double> returns;
  for (int e = 0; e < config.eval_episodes; ++e) {
    starter.Start(EvaluationEpisodeSeed(config, e), delayed, buffer, noop.data());
    DelayedFeedback f;
    do {
      choose(buffer, action.data());
      codec.ToEnv(action.data(), env_action.data());
      f = delayed.Step(env_action.data());
      if (Status h = f.done() ? env->Health() : Status::Ok(); !h.ok())
        return Status::NonFinite(fmt::format("evaluation at step {}: {}", step, h.message()));
      buffer.Push(action.data(), f.observation, f.reward, f.terminated);
    } while (!f.done());
    returns.push_back(delayed.true_return());
  }
  *point = Summarise(step, returns);
  return Status::Ok();
}

Status EvaluateRandomPolicy(const TrainConfig& config, EvalPoint* point) {
  BPQL_RETURN_IF_ERROR(ValidateTrainConfig(config));
  Rng rng(config.seed ^ 0xa11ce);
  std::unique_ptr<Environment> probe;
  BPQL_RETURN_IF_ERROR(MakeRunEnvironment(config, 0.0, 0, &probe));
  const ActionCodec codec(*probe);
  return RunEvaluation(
      config, 0, [&](const TemporaryBuffer&, float* action) { codec.Random(rng, action); }, point);
}

}  // namespace bpql::deep
