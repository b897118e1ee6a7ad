// The training protocol: an agent interacting with a delayed environment, random warm-up
// actions, one gradient step per environment step, periodic evaluation with the mean action,
// and a run folder with the configuration, the evaluation curve, the losses and checkpoints.
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include "bpql/deep/agents/agent.hpp"
#include "bpql/deep/envs/env.hpp"
#include "bpql/deep/training/train_config.hpp"

namespace bpql::deep {

/// One evaluation: returns of eval_episodes episodes after `step` agent steps.
struct EvalPoint {
  long step = 0;
  double mean = 0, std = 0, min = 0, max = 0;
};

struct TrainResult {
  std::vector<EvalPoint> evals;
  long updates = 0;
  double seconds = 0.0;           // of this launch (a resume: since the resume started)
  double steps_per_second = 0.0;  // this launch's steps over `seconds`
  double wall_time_s = 0.0;       // the run's wall time, counted across resumes (run_summary.json)
  /// With random delays (obs_delay_dist): packets of the run's training episodes that arrived
  /// after a packet of larger index (run_summary.json's out_of_order_arrivals); else -1.
  long out_of_order_arrivals = -1;
  std::string repairs;  // ResumeTraining: what it found half done by a kill and repaired, a line each
};

/// Checks `config` for values Train cannot run with, before anything is allocated from them:
/// every field against the range of its row in the options table (train_options.hpp, in the
/// table's order: every number finite and in its documented range), then the checks across
/// fields (train_options.cpp): the environment buildable, no size that
/// would overflow an int index (network shapes, augmented state, batch x width), the batch
/// no larger than the replay memory, and the memory estimate of the whole run
/// (EstimateTrainMemory) within config.memory_limit_bytes (ResourceExhausted, with the
/// estimate and its breakdown). Otherwise InvalidArgument; the message names the option, e.g.
/// "--lr: inf is not a finite positive number". ParseTrainConfig calls it, so config.json and
/// --resume are held to the same rules as the command line.
Status ValidateTrainConfig(const TrainConfig& config);

/// Runs the protocol above. Writes the run folder when config.run_dir is not empty, creating
/// it: config.json, run_info.json (this launch's provenance), eval.csv, losses.csv,
/// episodes.csv (a row per training episode), checkpoint/, resume/, and at the end
/// run_summary.json (run_info.hpp). The folder survives a kill at any instant (see
/// run_folder.hpp): config.json, run_info.json and the CSV headers are written atomically,
/// CSV rows are appended whole, checkpoint/ (at each
/// evaluation) and resume/ (a first one at step 0, then at the first episode boundary after
/// each evaluation) are staged aside and swapped in whole, every binary file has a checksum.
/// Refusals (InvalidArgument): run_dir already holds a run and config.overwrite is false
/// (with overwrite, its run files are removed first); another process holds run_dir's lock
/// (DIR/.lock, held for the whole run). A non-finite loss, evaluation or parameter stops the
/// run with NonFinite naming the step and the quantity, before anything of it is written, so
/// the last checkpoint and resume point are good ones. A write failure (e.g. a full disk) is
/// IoError naming the file; the previous resume point stays whole.
Status Train(const TrainConfig& config, TrainResult* result);

/// Continues the run in `run_dir` (written by Train) from its latest resume point up to
/// `steps` agent steps in total (0: the steps in its config.json; other settings always come
/// from config.json and must match those the resume point recorded). Resume points are taken
/// at step 0 and at the first episode boundary after each evaluation (run_dir/resume/); the
/// steps after it are run again, deterministically (the generators of actions, updates and
/// actuator noise included), so the run folder ends up byte-identical to that of an
/// uninterrupted run of the same length (but for the times and command lines, which only
/// run_info.json, run_summary.json and the wall-time columns of losses.csv and episodes.csv
/// hold; the wall time goes on from the resume point's). Takes the folder's lock, then repairs what a kill
/// left half done (result->repairs says what; also printed when `progress`; a run killed
/// after writing config.json but before its first resume point starts again), then rewrites
/// eval.csv, losses.csv, episodes.csv and config.json atomically back to the resume point (a
/// row cut by a kill is dropped), removes run_summary.json and appends this launch to
/// run_info.json. A run folder of an earlier build (losses.csv without the wall-time columns,
/// no episodes.csv) resumes in its own format. A damaged, truncated or non-finite resume file, or missing CSV rows,
/// is refused with InvalidArgument naming the file. Runs on one thread (the ResumeOptions
/// form below takes the thread count, which config.json does not store).
Status ResumeTraining(const std::string& run_dir, long steps, bool progress, TrainResult* result);

/// What a resumed run takes from its caller rather than from its config.json.
struct ResumeOptions {
  long steps = 0;                       // agent steps in total (0: config.json's)
  bool progress = false;                // the progress line (TrainConfig::progress)
  bool tensorboard = true;              // TrainConfig::tensorboard
  double resume_every_seconds = 300;    // TrainConfig::resume_every_seconds
  int threads = 1;                      // AgentConfig::threads
  std::uint64_t memory_limit_bytes = 0; // TrainConfig::memory_limit_bytes
  std::vector<std::string> command_line; // TrainConfig::command_line (of the resume)
  EnvironmentFactory environment;        // TrainConfig::environment (the run's own task, if any)
  std::function<bool()> interrupted;     // TrainConfig::interrupted
  StepProgress* step_progress = nullptr; // TrainConfig::step_progress
};

/// ResumeTraining as above, with the settings config.json does not store from `options`.
Status ResumeTraining(const std::string& run_dir, const ResumeOptions& options, TrainResult* result);

/// Returns of a uniformly random policy in the same delayed task and on the same evaluation
/// episodes as Train's evaluations (the baseline a learner must beat).
Status EvaluateRandomPolicy(const TrainConfig& config, EvalPoint* point);

}  // namespace bpql::deep
