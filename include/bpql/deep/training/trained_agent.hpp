// A trained agent read back from a run folder (config.json and checkpoint/), for acting and
// evaluating outside a training run: `bpql eval` and the Python package's load_agent.
#pragma once

#include <memory>
#include <string>
#include <vector>

#include "bpql/deep/agents/agent.hpp"
#include "bpql/deep/envs/env.hpp"
#include "bpql/deep/training/trainer.hpp"
#include "bpql/support/random.hpp"
#include "bpql/support/status.hpp"

namespace bpql::deep {

class ActionCodec;
class TemporaryBuffer;

/// Which of a run folder's checkpoints to read: the latest (checkpoint/, the default), the
/// best (checkpoints/best/: the first evaluation with the highest mean return), or the one of
/// the evaluation at `step` (the latest's, or a kept checkpoints/step-<S>/).
struct CheckpointChoice {
  enum Kind { kLatest, kBest, kStep } kind = kLatest;
  long step = 0;
};

/// "latest", "best" or a step (digits) as a CheckpointChoice; InvalidArgument naming the text.
[[nodiscard]] Status ParseCheckpointChoice(const std::string& text, CheckpointChoice* choice);

/// The agent of a run folder's checkpoint, with the settings it was trained with.
class TrainedAgent {
 public:
  /// Reads run_dir/config.json (ReadTrainConfigFile: every setting checked, and the task
  /// built, so a task of the caller's own must be given as `environment`, or registered
  /// again first) and the agent saved in run_dir/checkpoint/ at the run's last evaluation (the
  /// last row of eval.csv, whose step checkpoint_step() gives). The agent acts on `threads`
  /// threads (1 or 2); its evaluations build their tasks with `environment` when it is set
  /// (TrainConfig::environment). InvalidArgument naming the file when one is missing, damaged
  /// or of another configuration. A run still going may swap checkpoint/ while it is read:
  /// load from a finished run (or a copy).
  static Status Load(const std::string& run_dir, int threads, std::unique_ptr<TrainedAgent>* out);
  static Status Load(const std::string& run_dir, int threads, const EnvironmentFactory& environment,
                     std::unique_ptr<TrainedAgent>* out);
  /// The same for the checkpoint `choice` names; checkpoint_step() is then its evaluation's
  /// step. InvalidArgument naming the run and the checkpoints it keeps when there is none such.
  static Status Load(const std::string& run_dir, int threads, const EnvironmentFactory& environment,
                     const CheckpointChoice& choice, std::unique_ptr<TrainedAgent>* out);
  ~TrainedAgent();

  const TrainConfig& config() const { return config_; }
  /// The step of the evaluation at which the checkpoint was saved.
  long checkpoint_step() const { return checkpoint_step_; }
  /// The task's observation length, action length (1 for a discrete task: the index) and
  /// total delay d, and the augmented state's length in the task's coordinates:
  /// observation_dim + d * action_dim.
  int observation_dim() const { return observation_dim_; }
  int action_dim() const { return action_dim_; }
  int delay() const { return delay_; }
  int augmented_dim() const { return observation_dim_ + delay_ * action_dim_; }
  bool discrete() const;
  const Agent& agent() const { return *agent_; }

  /// The action for the augmented state s̄ = (y_{j-d}, c_{j-d}, ..., c_{j-1}) given in the
  /// task's coordinates (the latest observation, then the d pending actions, oldest first, as
  /// the Python package's DelayedEnv reports it; a discrete action as its index), written into
  /// `action` (action_dim() values, the task's coordinates). deterministic: the policy's mean
  /// action, as evaluations use; otherwise a sample drawn from `rng`. InvalidArgument naming
  /// the entry when a value is not finite, a continuous action lies outside the task's bounds
  /// or a discrete one is not an index of the task.
  [[nodiscard]] Status Act(const double* augmented_state, bool deterministic, Rng& rng, double* action);

  /// The seed with which the run's evaluations reset the task for episode `episode` (0, 1,
  /// ...): an episode reset with it and acted on with Act (deterministic) gives that
  /// episode's evaluation return when the run starts episodes with no-ops.
  std::uint64_t evaluation_seed(long episode) const;

  /// The training run's evaluation protocol (same task, delays, start actions and evaluation
  /// seeds) over `episodes` episodes with the policy's mean action: with episodes equal to
  /// config().eval_episodes it gives exactly the returns of the checkpoint's eval.csv row.
  /// InvalidArgument for episodes < 1; NonFinite when the task's state turns non-finite.
  [[nodiscard]] Status Evaluate(int episodes, EvalPoint* point);

 private:
  TrainedAgent() = default;
  TrainConfig config_;
  long checkpoint_step_ = 0;
  int observation_dim_ = 0, action_dim_ = 0, delay_ = 0;
  std::unique_ptr<Environment> probe_;  // the task's spaces
  std::unique_ptr<ActionCodec> codec_;
  std::unique_ptr<Agent> agent_;
  std::unique_ptr<TemporaryBuffer> buffer_;
  std::vector<float> start_actions_, unit_action_;
};

/// What `bpql eval` reports: the checkpoint's evaluation and the file that holds it.
struct CheckpointEvaluation {
  int episodes = 0;
  EvalPoint point;
  std::string path;  // RUN_DIR/eval-<step>.json
};

/// `bpql eval`'s work, shared by the command line and the Python package, so that a run on a
/// Gymnasium task (which only Python makes again) is evaluated and written the same way:
/// evaluates `agent` over `episodes` episodes (0: the run's eval_episodes; Evaluate) and
/// writes RUN_DIR/eval-<step>.json (bpql-eval/1) atomically, the output checked to be
/// writable before the evaluation starts. The errors of Evaluate and of the file's writing.
[[nodiscard]] Status EvaluateCheckpointToFile(TrainedAgent& agent, int episodes, CheckpointEvaluation* result);

/// `bpql eval`'s one-line report of `result` (no newline).
std::string CheckpointEvaluationReport(const TrainedAgent& agent, const CheckpointEvaluation& result);

}  // namespace bpql::deep
