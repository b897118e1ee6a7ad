// The settings of a training run (TrainConfig) and the delay they give the agent, beside the
// table that spells them (train_options.hpp): the command line's options, config.json's keys
// and the ranges of these fields are one table; a new setting is a field here and a row there.
#pragma once

#include <atomic>
#include <cstdint>
#include <functional>
#include <memory>
#include <string>
#include <vector>

#include "bpql/deep/agents/agent.hpp"
#include "bpql/deep/envs/env.hpp"
#include "bpql/support/status.hpp"

namespace bpql::deep {

/// Everything a training run depends on. Same configuration, same results.
/// Where a run says how far it is (TrainConfig::step_progress): written by the run's thread,
/// read by any other. `start` is -1 until the run's loop starts.
struct StepProgress {
  std::atomic<long> start{-1};
  std::atomic<long> step{0};
};

struct TrainConfig {
  std::string env = "pendulum";
  std::string model_file;      // MuJoCo tasks: an MJCF file instead of the built-in model
  int obs_delay = 0;
  int action_delay = 0;
  /// Random observation delays (random_delay.hpp): "uniform:LOW:HIGH" or "probs:p0,...,pD";
  /// empty: the constant --obs-delay. Given, the agent waits for the oldest possible packet
  /// and works with the constant observation delay D (ObservationDelay); obs_delay is then 0
  /// or D.
  std::string obs_delay_dist;
  long steps = 100000;         // agent steps (the blind no-op steps of each reset are extra)
  std::uint64_t seed = 0;
  long warmup_steps = 10000;   // uniformly random actions before the policy acts
  long update_after = 1000;    // no gradient steps before this many agent steps
  int update_every = 50;       // every k steps, k gradient steps (official code: 50)
  long eval_every = 5000;      // evaluate after every this many steps (0: never)
  int eval_episodes = 5;       // episodes per evaluation, mean action (official code: 5)
  long log_every = 1000;       // losses.csv row every this many steps
  double actuator_noise = 0.0; // std of Gaussian actuator noise (continuous tasks)
  bool random_start_actions = false;  // first d actions of an episode random, not no-ops
  AgentConfig agent;           // hyperparameters; dimensions and delay are filled in by Train
  std::string run_dir;         // where to write config.json, eval.csv, losses.csv, checkpoint/
  bool overwrite = false;      // run_dir may hold a run already: its files are removed first
  bool progress = false;       // a progress line on stderr, about once a second
  bool tensorboard = true;     // TensorBoard's event file beside the CSVs (event_file.hpp)
  /// A resume point is saved at the first episode end after each evaluation, and also once
  /// this many seconds have passed since the last one (0: after evaluations only), so that a
  /// kill loses at most about this much work. Not a setting: where resume points fall changes
  /// nothing of the run.
  double resume_every_seconds = 300;
  /// Checkpoints kept besides checkpoint/ (the latest): checkpoints/step-<S>/ at each evaluation
  /// whose step S is a multiple of checkpoint_every (0: none), the latest `keep` of them (0:
  /// all), and checkpoints/best/ at each evaluation whose mean return is above every earlier
  /// one's (keep_best). Recorded in config.json (a resume goes on keeping them), though they
  /// change nothing of the run's results.
  long checkpoint_every = 0;
  long keep = 0;
  bool keep_best = true;
  /// Requests whose memory estimate (train_memory.hpp) is above this are refused before
  /// anything is allocated; 0: the machine's available memory. Not a setting of the run
  /// (config.json does not store it, nor agent.threads, run_dir, overwrite, progress and tensorboard).
  std::uint64_t memory_limit_bytes = 0;
  /// The command line that started the run, word by word, for run_info.json (empty: started
  /// from the library, recorded as null). Not a setting of the run.
  std::vector<std::string> command_line;
  /// Set, it makes this run's task instead of `env` being looked up by name (a task of the
  /// caller's own: bpql.train's Python environment). It belongs to this run alone, so two runs
  /// of tasks that share a name, at once on two threads, each build their own. Not a setting:
  /// config.json records `env`, and a resume or a loaded agent is given the factory again.
  EnvironmentFactory environment;
  /// Set, it is asked before every agent step; true stops the run there with Cancelled (the
  /// run folder as a kill at that instant leaves it: resumable). bpql.train's Ctrl-C. Not a
  /// setting of the run.
  std::function<bool()> interrupted;
  /// Set, the run stores there the step it starts from and, after every agent step, the step
  /// it has reached (relaxed stores; the caller reads them from another thread): the progress
  /// of an experiment over seeds (MultiSeedOptions::progress). Not a setting of the run.
  StepProgress* step_progress = nullptr;
};

/// The run's task: made by config.environment when it is set, by config.env's name otherwise
/// (MakeEnvironment), with the run's model file and the given actuator noise.
Status MakeRunEnvironment(const TrainConfig& config, double actuator_noise, std::uint64_t noise_seed,
                          std::unique_ptr<Environment>* env);

/// The constant observation delay the agent works with: D of config.obs_delay_dist when it
/// is given (the conservative reduction of random delays), config.obs_delay otherwise. The
/// agent's delay is this plus config.action_delay. A distribution that does not parse
/// (ValidateTrainConfig refuses it) gives config.obs_delay.
int ObservationDelay(const TrainConfig& config);

}  // namespace bpql::deep
