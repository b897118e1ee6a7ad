// The training protocol in four parts: the set-up (task, agent, generators), the run folder
// (train_folder.cpp: made fresh or brought back to its resume point), the loop over agent
// steps (act, learn, log, evaluate, take resume points) and the evaluation (evaluation.cpp).
#include "bpql/deep/training/trainer.hpp"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <type_traits>
#include <utility>

#include <unistd.h>

#include <fmt/format.h>

#include "bpql/deep/agents/delayed_environment.hpp"
#include "bpql/deep/agents/random_delay.hpp"
#include "bpql/deep/agents/registry.hpp"
#include "bpql/deep/agents/temporary_buffer.hpp"
#include "bpql/deep/io/run_folder.hpp"
#include "bpql/deep/nn/parallel.hpp"
#include "bpql/deep/training/run_files.hpp"
#include "bpql/deep/training/run_info.hpp"
#include "training/evaluation.hpp"
#include "training/loop_state.hpp"
#include "training/progress_clock.hpp"
#include "training/train_folder.hpp"

namespace bpql::deep {

Status MakeRunEnvironment(const TrainConfig& config, double actuator_noise, std::uint64_t noise_seed,
                          std::unique_ptr<Environment>* env) {
  return MakeEnvironment(config.env, config.model_file, config.environment, actuator_noise, noise_seed, env);
}

namespace {

// What the loop acts on: the delayed training task, the agent and its action vectors.
struct TrainingTask {
  std::unique_ptr<Environment> env;
  ActuatorNoise* noisy = nullptr;  // the task's actuator noise, whose generator a resume point holds
  std::unique_ptr<DelayedEnvironment> delayed;       // constant delays
  std::unique_ptr<RandomDelayEnvironment> random;    // random observation delays (then `delayed` is null)
  std::unique_ptr<ActionCodec> codec;
  int obs_dim = 0, a_dim = 0, d = 0;
  std::unique_ptr<Agent> agent;
};

// The set-up: the task (its own seed), the agent initialised from the run's seed, and the
// loop's generators (a fresh run's state at step 0).
Status SetUpTraining(const TrainConfig& config, TrainingTask* task, LoopState* state) {
  BPQL_RETURN_IF_ERROR(MakeRunEnvironment(config, config.actuator_noise, config.seed ^ 0x4015e, &task->env));
  task->noisy = dynamic_cast<ActuatorNoise*>(task->env.get());
  if (config.obs_delay_dist.empty()) {
    task->delayed = std::make_unique<DelayedEnvironment>(task->env.get(), config.obs_delay, config.action_delay);
    task->d = task->delayed->delay();
  } else {
    DelayDistribution dist;
    BPQL_RETURN_IF_ERROR(ParseDelayDistribution(config.obs_delay_dist, &dist));
    task->random = std::make_unique<RandomDelayEnvironment>(task->env.get(), std::move(dist), config.action_delay);
    task->d = task->random->delay();
  }
  task->codec = std::make_unique<ActionCodec>(*task->env);
  task->obs_dim = task->env->observation_dim();
  task->a_dim = task->codec->width();
  const AgentConfig ac = AgentConfigFor(config, *task->env, *task->codec);
  Rng init_rng(config.seed);
  BPQL_RETURN_IF_ERROR(MakeAgent(ac, init_rng, &task->agent));
  *state = LoopState();
  state->act_rng = Rng(config.seed ^ 0xac7);
  state->update_rng = Rng(config.seed ^ 0x0bda7e);
  // The noise generator as it is before the first episode's start (whose no-op steps draw
  // from it): a resume point restores it and starts the episode again.
  if (task->noisy != nullptr) state->noise_rng = task->noisy->noise_rng().state();
  if (task->random != nullptr) state->out_of_order = 0;
  return Status::Ok();
}

// An evaluation after `step` agent steps with the agent's mean action: recorded in `state`
// and, with the checkpoint, in the run folder. A non-finite return stops the run.
Status Evaluate(const TrainConfig& config, long step, Agent& agent, TrainFolder& folder, LoopState& state) {
  EvalPoint p;
  Rng eval_rng(0);
  BPQL_RETURN_IF_ERROR(RunEvaluation(
      config, step, [&](const TemporaryBuffer& b, float* a) { agent.Act(b, true, eval_rng, a); }, &p));
  if (FaultPoison("nan-eval")) p.mean = std::nan("");
  for (const auto& [name, value] : {std::pair<const char*, double>{"mean", p.mean}, {"std", p.std}, {"min", p.min}, {"max", p.max}})
    if (!std::isfinite(value))
      return Status::NonFinite(fmt::format("step {}: the evaluation's {} return is {}; the run stops here, its last "
                                           "checkpoint and resume point are the last good ones", step, name, value));
  bool best = true;  // above every earlier evaluation's mean (the first argmax is kept)
  for (const EvalPoint& e : state.evals) best = best && p.mean > e.mean;
  state.evals.push_back(p);
  state.last_eval = p.mean;
  return folder.SaveEvaluation(agent, p, best);
}

// config.update_every gradient steps, their diagnostics summed into `state`. A diverged
// update stops the run before anything of it is written.
Status Update(const TrainConfig& config, long step, Agent& agent, LoopState& state) {
  for (int k = 0; k < config.update_every; ++k) {
    UpdateStats u = agent.Update(state.update_rng);
    if (FaultPoison("nan-loss")) u.critic_loss = std::nanf("");
    for (const auto& [name, value] : {std::pair<const char*, float>{"critic loss", u.critic_loss},
                                      {"actor loss", u.actor_loss}, {"temperature", u.alpha},
                                      {"entropy", u.entropy}, {"model loss", u.model_loss}})
      if (!std::isfinite(value))
        return Status::NonFinite(fmt::format("step {}: the {} of update {} is {}; the run stops here, its last "
                                             "checkpoint and resume point are the last good ones",
                                             step, name, state.updates + 1, value));
    state.sum.critic_loss += u.critic_loss;
    state.sum.actor_loss += u.actor_loss;
    state.sum.alpha += u.alpha;
    state.sum.entropy += u.entropy;
    state.sum.model_loss += u.model_loss;
    ++state.stat_count;
    ++state.updates;
  }
  return Status::Ok();
}

// The progress line on stderr, with the elapsed time and the time left at the current rate.
// On a terminal it is one line rewritten about once a second; otherwise (a log file, a pipe, a
// notebook's captured stream) a plain line every 10 seconds, so that a log holds lines and not
// carriage returns. Both show the last step.
class ProgressLine {
 public:
  ProgressLine(const TrainConfig& config, int delay, long first_step)
      : config_(config),
        delay_(delay),
        first_step_(first_step),
        terminal_(isatty(fileno(stderr)) == 1),
        start_(std::chrono::steady_clock::now()),
        last_(start_) {}
  void Show(long step, double last_eval) {
    const auto now = std::chrono::steady_clock::now();
    if (now - last_ < ProgressInterval(terminal_) && step != config_.steps) return;
    last_ = now;
    const double secs = std::chrono::duration<double>(now - start_).count();
    const double rate = static_cast<double>(step - first_step_ + 1) / std::max(secs, 1e-9);
    const std::string line = fmt::format(
        "[{} {} d={}] step {}/{} ({:3.0f}%)  {:.0f} steps/s  elapsed {}  eta {}  last eval {}",
        AlgorithmName(config_.agent.algorithm), config_.env, delay_, step, config_.steps,
        100.0 * static_cast<double>(step) / static_cast<double>(config_.steps), rate, Clock(secs),
        Clock(static_cast<double>(config_.steps - step) / std::max(rate, 1e-9)),
        std::isnan(last_eval) ? std::string("-") : fmt::format("{:.1f}", last_eval));
    if (terminal_)
      std::fprintf(stderr, "\r%s   %s", line.c_str(), step == config_.steps ? "\n" : "");
    else
      std::fprintf(stderr, "%s\n", line.c_str());
  }

 private:
  static std::string Clock(double seconds) { return ProgressClock(seconds); }
  const TrainConfig& config_;
  int delay_;
  long first_step_;
  bool terminal_;
  std::chrono::steady_clock::time_point start_, last_;
};

// The run's wall time: seconds since this launch started, plus the run's wall time at the
// point it started from (0 for a fresh run; a resume point's, from episodes.csv).
class WallClock {
 public:
  explicit WallClock(std::chrono::steady_clock::time_point start) : start_(start) {}
  void set_offset(double seconds) { offset_ = seconds; }
  double launch_seconds() const { return std::chrono::duration<double>(std::chrono::steady_clock::now() - start_).count(); }
  double operator()() const { return offset_ + launch_seconds(); }

 private:
  std::chrono::steady_clock::time_point start_;
  double offset_ = 0.0;
};

// The loop from state.step + 1 to config.steps, then the final evaluation (unless the last
// step had one). `state` is the loop's whole state: what a resume point saves. `delayed` is
// the task's DelayedEnvironment or RandomDelayEnvironment; with the latter, *out_of_order
// ends as the run's count of packets that arrived out of order (the current episode's too).
template <typename Delayed>
Status RunLoop(const TrainConfig& config, TrainingTask& task, Delayed& delayed, TrainFolder& folder, LoopState& state,
               const WallClock& clock, long* out_of_order) {
  Agent& agent = *task.agent;
  const ActionCodec& codec = *task.codec;
  const int obs_dim = task.obs_dim;
  TemporaryBuffer buffer(obs_dim, task.a_dim, task.d);
  std::vector<float> noop(static_cast<std::size_t>(task.a_dim)), action(noop.size());
  std::vector<float> observed(static_cast<std::size_t>(obs_dim)), next_observed(observed.size());
  std::vector<double> env_action(static_cast<std::size_t>(task.env->action_dim()));
  codec.NoOp(noop.data());
  EpisodeStarter starter(codec, task.d, task.env->action_dim(), config.random_start_actions);
  starter.Start(EpisodeSeed(config.seed, state.episode), delayed, buffer, noop.data());

  const long first_step = state.step + 1;
  ProgressLine progress(config, task.d, first_step);
  bool resume_point_due = false;
  auto last_resume_point = std::chrono::steady_clock::now();
  long episode_start = state.step;  // the loop starts at an episode's start (step 0 or a resume point)
  if (config.step_progress != nullptr) {
    config.step_progress->step.store(state.step, std::memory_order_relaxed);
    config.step_progress->start.store(state.step, std::memory_order_relaxed);
  }
  for (long step = first_step; step <= config.steps; ++step) {
    if (config.interrupted && config.interrupted())
      return Status::Cancelled(fmt::format("interrupted before step {}", step));
    state.step = step;
    if (config.step_progress != nullptr) config.step_progress->step.store(step, std::memory_order_relaxed);
    if (step <= config.warmup_steps) {
      codec.Random(state.act_rng, action.data());
    } else {
      agent.Act(buffer, false, state.act_rng, action.data());
    }
    std::copy(buffer.latest_state(), buffer.latest_state() + obs_dim, observed.begin());
    codec.ToEnv(action.data(), env_action.data());
    const DelayedFeedback f = delayed.Step(env_action.data());
    if (Status h = f.done() ? task.env->Health() : Status::Ok(); !h.ok())  // before the agent learns from it
      return Status::NonFinite(fmt::format("step {}: {}", step, h.message()));
    for (int i = 0; i < obs_dim; ++i) next_observed[i] = static_cast<float>(f.observation[i]);
    const bool formed = buffer.Push(action.data(), f.observation, f.reward, f.terminated);
    AgentStep s;
    s.observed_state = observed.data();
    s.action = action.data();
    s.reward = static_cast<float>(f.reward);
    s.next_observed_state = next_observed.data();
    s.terminated = f.terminated;
    s.tuple = formed ? &buffer.transition() : nullptr;
    agent.Observe(s);
    const bool episode_ended = f.done();
    const double episode_return = delayed.true_return();
    if (episode_ended) {
      state.returns_in_log += episode_return;
      ++state.episodes_in_log;
      ++state.episode;
      if (task.noisy != nullptr) state.noise_rng = task.noisy->noise_rng().state();
      if constexpr (std::is_same_v<Delayed, RandomDelayEnvironment>)
        state.out_of_order = state.out_of_order.value_or(0) + delayed.episode_out_of_order();
      starter.Start(EpisodeSeed(config.seed, state.episode), delayed, buffer, noop.data());
    }

    if (step >= config.update_after && step % config.update_every == 0 && agent.replay_size() > 0)
      BPQL_RETURN_IF_ERROR(Update(config, step, agent, state));
    if (episode_ended) {  // after the step's updates: nothing of a step that diverged is written
      BPQL_RETURN_IF_ERROR(folder.AppendEpisode(step, episode_return, step - episode_start, clock()));
      episode_start = step;
    }
    if (step % config.log_every == 0) {
      BPQL_RETURN_IF_ERROR(folder.AppendLosses(state, clock()));
      state.sum = UpdateStats();
      state.stat_count = 0;
      state.episodes_in_log = 0;
      state.returns_in_log = 0.0;
    }
    if (config.eval_every > 0 && step % config.eval_every == 0) {
      BPQL_RETURN_IF_ERROR(Evaluate(config, step, agent, folder, state));
      resume_point_due = folder.has_files();
    }
    // A resume point at the first episode boundary after an evaluation, or once
    // resume_every_seconds have passed since the last one (not at the very end: there the
    // final evaluation follows and a resume re-runs from the previous point). Where resume
    // points fall changes nothing of the run: a resume from any of them continues it exactly.
    if (episode_ended && step < config.steps && folder.has_files()) {
      const auto now = std::chrono::steady_clock::now();
      const bool time_due = config.resume_every_seconds > 0 &&
                            std::chrono::duration<double>(now - last_resume_point).count() >= config.resume_every_seconds;
      if (resume_point_due || time_due) {
        BPQL_RETURN_IF_ERROR(folder.SaveResumePoint(agent, state));
        resume_point_due = false;
        last_resume_point = now;
      }
    }
    if (config.progress) progress.Show(step, state.last_eval);
  }
  if constexpr (std::is_same_v<Delayed, RandomDelayEnvironment>)
    *out_of_order = state.out_of_order.value_or(0) + delayed.episode_out_of_order();
  if (config.eval_every == 0 || config.steps % config.eval_every != 0)
    BPQL_RETURN_IF_ERROR(Evaluate(config, config.steps, agent, folder, state));
  return Status::Ok();
}

// The whole run, started fresh or from a resume point (`held`: the run folder's lock, already
// held, when resuming).
Status RunTraining(const TrainConfig& config, RunFolderLock* held, TrainResult* result) {
  const bool resume = held != nullptr;
  WallClock clock(std::chrono::steady_clock::now());
  RunLaunch launch;
  launch.kind = resume ? "resume" : "start";
  launch.command_line = config.command_line;
  launch.version = BuildVersion();
  launch.commit = BuildCommit();
  launch.start_time = UtcTimestamp(std::chrono::system_clock::now());
  launch.threads = config.agent.threads;
  launch.steps = config.steps;
  BPQL_RETURN_IF_ERROR(ValidateTrainConfig(config));
  ConfigureAllocator();
  *result = TrainResult();
  TrainingTask task;
  LoopState state;
  BPQL_RETURN_IF_ERROR(SetUpTraining(config, &task, &state));

  TrainFolder folder(config);
  bool restart = false;  // resuming a run that has no resume point yet
  if (resume && folder.has_files()) {
    BPQL_RETURN_IF_ERROR(folder.Restore(*task.agent, task.noisy, &state, &result->repairs, &restart, launch));
  } else {
    BPQL_RETURN_IF_ERROR(folder.Create(launch));
  }
  clock.set_offset(folder.clock_start());
  BPQL_RETURN_IF_ERROR(folder.OpenCsvs());
  // A fresh run's first resume point, at step 0: a run killed before its first evaluation
  // resumes too.
  if (!resume || restart) BPQL_RETURN_IF_ERROR(folder.SaveResumePoint(*task.agent, state));

  const long first_step = state.step + 1;
  const auto start = std::chrono::steady_clock::now();
  long out_of_order = -1;
  const Status run = task.random != nullptr ? RunLoop(config, task, *task.random, folder, state, clock, &out_of_order)
                                            : RunLoop(config, task, *task.delayed, folder, state, clock, &out_of_order);
  result->evals = state.evals;
  result->updates = state.updates;
  BPQL_RETURN_IF_ERROR(run);
  result->seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  result->steps_per_second = static_cast<double>(config.steps - first_step + 1) / std::max(result->seconds, 1e-9);
  result->wall_time_s = clock();
  result->out_of_order_arrivals = out_of_order;
  RunSummary summary = SummarizeRun(state.evals, config.steps, state.updates, state.episode, result->wall_time_s,
                                    folder.clock_from_step());
  summary.out_of_order_arrivals = out_of_order;
  return folder.WriteSummary(summary);
}

}  // namespace

Status Train(const TrainConfig& config, TrainResult* result) { return RunTraining(config, nullptr, result); }

Status ResumeTraining(const std::string& run_dir, const ResumeOptions& options, TrainResult* result) {
  std::error_code ec;
  if (!std::filesystem::is_directory(run_dir, ec)) return Status::InvalidArgument(run_dir + ": not a run folder (no such folder)");
  // Locked before anything is read, so a run still writing the folder is never repaired
  // or read half way.
  RunFolderLock lock;
  BPQL_RETURN_IF_ERROR(lock.Acquire(run_dir));
  TrainConfig config;
  config.environment = options.environment;  // before reading: the file's check builds the task
  BPQL_RETURN_IF_ERROR(ReadTrainConfigFile((std::filesystem::path(run_dir) / "config.json").string(), &config));
  if (options.steps > 0) config.steps = options.steps;
  config.run_dir = run_dir;
  config.progress = options.progress;
  config.agent.threads = options.threads;
  config.memory_limit_bytes = options.memory_limit_bytes;
  config.command_line = options.command_line;
  config.interrupted = options.interrupted;
  config.step_progress = options.step_progress;
  config.tensorboard = options.tensorboard;
  config.resume_every_seconds = options.resume_every_seconds;
  return RunTraining(config, &lock, result);
}

Status ResumeTraining(const std::string& run_dir, long steps, bool progress, TrainResult* result) {
  ResumeOptions options;
  options.steps = steps;
  options.progress = progress;
  return ResumeTraining(run_dir, options, result);
}

}  // namespace bpql::deep
