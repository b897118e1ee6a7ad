// A training run's folder (trainer.hpp describes it): config.json, run_info.json, eval.csv,
// losses.csv, episodes.csv, checkpoint/, resume/ and run_summary.json, made for a fresh run, brought back to its resume point for a
// resumed one, and written as the loop goes on. Every write is atomic or a whole appended
// row; folders are staged aside and swapped in whole (bpql/deep/io/run_folder.hpp).
#pragma once

#include <string>
#include <utility>

#include "bpql/deep/agents/agent.hpp"
#include "bpql/deep/envs/env.hpp"
#include "bpql/deep/io/run_folder.hpp"
#include "bpql/deep/training/run_info.hpp"
#include "bpql/deep/training/trainer.hpp"
#include "loop_state.hpp"  // beside this header (tests include it as deep/training/...)

namespace bpql::deep {

class TrainFolder {
 public:
  /// A folder for config.run_dir; an empty run_dir gives a run without files, for which
  /// every call below does nothing.
  explicit TrainFolder(const TrainConfig& config);
  TrainFolder(const TrainFolder&) = delete;
  TrainFolder& operator=(const TrainFolder&) = delete;

  bool has_files() const { return files_; }

  /// A fresh run: creates the folder, takes its lock, refuses a folder that holds a run
  /// unless config.overwrite (then removes its run files), and writes config.json,
  /// run_info.json (with `launch` alone) and the CSV headers. InvalidArgument for a refusal,
  /// IoError naming the file for a write.
  [[nodiscard]] Status Create(const RunLaunch& launch);

  /// A resumed run (the caller holds the folder's lock): repairs what a kill left half done
  /// (a line per repair into *repairs, printed too when config.progress), then either starts
  /// again (no resume point yet: *restart is true, the CSV headers and config.json are
  /// written again and `state` stays as it is) or loads the resume point: `state` as a whole,
  /// the agent and its replay memory, the actuator noise's generator into `noisy` (when the
  /// task has one), and eval.csv, losses.csv, episodes.csv, config.json and the TensorBoard
  /// event file (its records up to the resume point's step; a fresh one when there is none)
  /// rewritten atomically up to it. Then run_summary.json is removed and `launch` (its from_step set
  /// here) appended to run_info.json. The wall time at the resume point (clock_start()) is
  /// episodes.csv's at the episode that ended there. A folder of an earlier build (losses.csv
  /// without the wall-time columns, no episodes.csv) keeps its format; its clock starts at the
  /// resume point (clock_from_step()). Refused (InvalidArgument naming the file): damaged or
  /// mismatched resume files, missing CSV rows, a losses.csv with wall-time columns but no
  /// episodes.csv (or the reverse), a run_info.json that does not read, config.steps before
  /// the resume point.
  [[nodiscard]] Status Restore(Agent& agent, ActuatorNoise* noisy, LoopState* state, std::string* repairs, bool* restart,
                               RunLaunch launch);

  /// Opens eval.csv, losses.csv, episodes.csv and (config.tensorboard) the TensorBoard event
  /// file for appending (after Create or Restore).
  [[nodiscard]] Status OpenCsvs();

  /// The run's wall time, in seconds, at the step the loop starts from (0 for a fresh run),
  /// and the step the run's wall time counts from (0 but for a folder of an earlier build).
  double clock_start() const { return clock_start_; }
  long clock_from_step() const { return clock_from_step_; }

  /// A losses.csv row at `state.step`: the means of the diagnostics summed since the last row,
  /// then the run's wall time `wall_time_s` and steps per second since the clock's start.
  [[nodiscard]] Status AppendLosses(const LoopState& state, double wall_time_s);

  /// An episodes.csv row: the episode that ended at agent step `step`, its true return, its
  /// length in agent steps and the run's wall time then.
  [[nodiscard]] Status AppendEpisode(long step, double true_return, long length, double wall_time_s);

  /// Writes run_summary.json (atomically), at the end of a run.
  [[nodiscard]] Status WriteSummary(const RunSummary& summary);

  /// The checkpoint of an evaluation: the agent staged (a diverged agent refused there), the
  /// eval.csv row appended, then checkpoint/ swapped in whole; and, each staged and swapped in
  /// whole too, checkpoints/step-<S>/ when config.checkpoint_every divides the step (the
  /// oldest removed beyond config.keep), checkpoints/best/ when `best` and config.keep_best.
  [[nodiscard]] Status SaveEvaluation(const Agent& agent, const EvalPoint& point, bool best);

  /// A resume point at `state.step` (an episode boundary): the CSVs synced, the agent, its
  /// replay memory and the loop state staged in resume.tmp/, then swapped in as resume/.
  [[nodiscard]] Status SaveResumePoint(const Agent& agent, const LoopState& state);

 private:
  Status WriteHeadersAndConfig() const;
  // The event file brought back to its records up to `step`.
  [[nodiscard]] Status RestoreEvents(long step) const;
  // checkpoints/ brought back to the resume point `point` at `step`.
  [[nodiscard]] Status RestoreKeptCheckpoints(const std::string& point, long step) const;

  const TrainConfig& config_;
  bool files_;
  std::string dir_, eval_path_, loss_path_, episode_path_, config_path_, info_path_, summary_path_, checkpoint_tmp_,
      resume_tmp_, events_path_;
  // The TensorBoard events, appended beside the CSV rows (config.tensorboard), in step order.
  [[nodiscard]] Status AppendEvents(long step, const std::vector<std::pair<std::string, double>>& scalars);
  bool wall_columns_ = true;  // losses.csv has the wall-time columns and episodes.csv is written
  double clock_start_ = 0.0;
  long clock_from_step_ = 0;
  RunFolderLock lock_;  // a fresh run's (a resumed run's is held by ResumeTraining)
  CsvAppender eval_csv_, loss_csv_, episode_csv_, events_;
};

/// The steps S of the run folder's checkpoints/step-<S>/ folders, ascending.
std::vector<long> KeptCheckpointSteps(const std::string& dir);

/// The settings that must not change between a run and its resumption (all but the length).
nlohmann::json FixedSettings(const TrainConfig& config);

/// Whether the settings a resume point recorded (`recorded`, FixedSettings of its run) are
/// those of `config`, compared by value: read as config.json is read, so that a resume point
/// of an older build (floats written as their double expansion, 0.9900000095367432; no
/// actor_lr, critic_lr, alpha_lr or target_entropy) still resumes.
bool SameFixedSettings(const nlohmann::json& recorded, const TrainConfig& config);

}  // namespace bpql::deep
