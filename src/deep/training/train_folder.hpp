// A training run's folder (trainer.hpp describes it): config.json, eval.csv, losses.csv,
// checkpoint/ and resume/, made for a fresh run, brought back to its resume point for a
// resumed one, and written as the loop goes on. Every write is atomic or a whole appended
// row; folders are staged aside and swapped in whole (bpql/deep/io/run_folder.hpp).
#pragma once

#include <string>

#include "bpql/deep/agents/agent.hpp"
#include "bpql/deep/envs/env.hpp"
#include "bpql/deep/io/run_folder.hpp"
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
  /// unless config.overwrite (then removes its run files), and writes config.json and the
  /// CSV headers. InvalidArgument for a refusal, IoError naming the file for a write.
  [[nodiscard]] Status Create();

  /// A resumed run (the caller holds the folder's lock): repairs what a kill left half done
  /// (a line per repair into *repairs, printed too when config.progress), then either starts
  /// again (no resume point yet: *restart is true, the CSV headers and config.json are
  /// written again and `state` stays as it is) or loads the resume point: `state` as a whole,
  /// the agent and its replay memory, the actuator noise's generator into `noisy` (when the
  /// task has one), and eval.csv, losses.csv and config.json rewritten atomically up to it.
  /// Refused (InvalidArgument naming the file): damaged or mismatched resume files, missing
  /// CSV rows, config.steps before the resume point.
  [[nodiscard]] Status Restore(Agent& agent, ActuatorNoise* noisy, LoopState* state, std::string* repairs, bool* restart);

  /// Opens eval.csv and losses.csv for appending (after Create or Restore).
  [[nodiscard]] Status OpenCsvs();

  /// A losses.csv row at `state.step`: the means of the diagnostics summed since the last row.
  [[nodiscard]] Status AppendLosses(const LoopState& state);

  /// The checkpoint of an evaluation: the agent staged (a diverged agent refused there), the
  /// eval.csv row appended, then checkpoint/ swapped in whole.
  [[nodiscard]] Status SaveEvaluation(const Agent& agent, const EvalPoint& point);

  /// A resume point at `state.step` (an episode boundary): the CSVs synced, the agent, its
  /// replay memory and the loop state staged in resume.tmp/, then swapped in as resume/.
  [[nodiscard]] Status SaveResumePoint(const Agent& agent, const LoopState& state);

 private:
  Status WriteHeadersAndConfig() const;

  const TrainConfig& config_;
  bool files_;
  std::string dir_, eval_path_, loss_path_, config_path_, checkpoint_tmp_, resume_tmp_;
  RunFolderLock lock_;  // a fresh run's (a resumed run's is held by ResumeTraining)
  CsvAppender eval_csv_, loss_csv_;
};

/// The settings that must not change between a run and its resumption (all but the length).
nlohmann::json FixedSettings(const TrainConfig& config);

/// Whether the settings a resume point recorded (`recorded`, FixedSettings of its run) are
/// those of `config`, compared by value: read as config.json is read, so that a resume point
/// of an older build (floats written as their double expansion, 0.9900000095367432; no
/// actor_lr, critic_lr, alpha_lr or target_entropy) still resumes.
bool SameFixedSettings(const nlohmann::json& recorded, const TrainConfig& config);

}  // namespace bpql::deep
