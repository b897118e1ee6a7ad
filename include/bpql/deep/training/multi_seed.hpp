// An experiment: one training configuration run with several seeds, one run folder per seed
// (DIR/seed-<S>, each exactly the run `bpql train --seed S --out DIR/seed-S` with the same
// other settings would write), a record of the experiment (DIR/seeds.json: the seeds and the
// shared settings) and its summary over seeds (DIR/summary.csv, DIR/summary.json).
//
// The seeds run as threads of the calling process, `jobs` at a time. Why threads and not child
// processes: Train keeps no process-wide state that two runs share (the generators, the agent,
// the environment and the run folder are the run's own; the only static state is read-only
// once initialised, but for the tests' fault-injection hook, whose arrivals are counted for the
// whole process: tests that kill an experiment at the n-th arrival run it with one job), and
// the parallel runtime (bpql/support/parallel.hpp) runs a loop on the
// calling thread alone while another thread of the program holds its team, so one run's
// products never wait for another's. Each run has one thread (AgentConfig::threads 1): that is
// what makes `jobs` runs use `jobs` cores. Threads also need no argv to be rebuilt, no
// executable to be found and no exit status to be decoded.
//
// An experiment folder survives a kill like a run folder does: seeds.json and the summary are
// written atomically, each seed's folder is a run folder (run_folder.hpp), and ResumeSeeds
// finishes what a kill left: complete seeds untouched, half-done ones resumed exactly
// (ResumeTraining), missing ones started; the result is byte-identical to an uninterrupted
// experiment. The statistics over seeds are seed_statistics.hpp's.
#pragma once

#include <cstdint>
#include <functional>
#include <span>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "bpql/deep/training/seed_statistics.hpp"
#include "bpql/deep/training/trainer.hpp"
#include "bpql/support/status.hpp"

namespace bpql::deep {

/// Parses a seed list as the command line gives it, "0,1,2,3,4": comma-separated decimal
/// integers in [0, 2^63), at least one, none repeated (order kept). `option` names the option
/// in the message: "--seeds: '1,,2' has an empty entry", "--seeds: '-1' is not an integer
/// >= 0", "--seeds: seed 3 is given twice". InvalidArgument otherwise.
[[nodiscard]] Status ParseSeedList(const std::string& text, const std::string& option, std::vector<std::uint64_t>* seeds);

/// The run folder of `seed` in the experiment folder `dir`: DIR/seed-<seed>.
std::string SeedFolder(const std::string& dir, std::uint64_t seed);

/// True when `dir` holds an experiment (a DIR/seeds.json).
bool IsExperimentFolder(const std::string& dir);

/// What of an experiment `dir` holds: its seeds.json and summary files, and the seed-<n>/
/// folders that hold run files (HoldsRunFiles), comma separated in `*found`; false when none.
/// A single run is refused in such a folder (and an experiment in a run's) without
/// --overwrite, so that `bpql plot` never meets both.
bool HoldsExperiment(const std::string& dir, std::string* found);
/// Removes what HoldsExperiment finds: the experiment's files, and each seed folder's run files
/// and lock, and the seed folder itself when that leaves it empty.
[[nodiscard]] Status RemoveExperiment(const std::string& dir);

/// Reads DIR/seeds.json: the shared settings into `config` (its seed set to the first seed,
/// run_dir to `dir`; the fields config.json does not store are left as they are) and the
/// seeds. InvalidArgument naming the file for anything malformed.
[[nodiscard]] Status ReadExperiment(const std::string& dir, TrainConfig* config, std::vector<std::uint64_t>* seeds);

/// How an experiment runs (what is not a setting of its runs).
struct MultiSeedOptions {
  /// Runs at once, >= 1 (at most the number of seeds is used). More than one needs
  /// config.agent.threads == 1 (the parallel runtime's workers serve one run at a time).
  int jobs = 1;
  /// Called with one line (no end of line) as each seed finishes or is found complete, never
  /// from two threads at once; may be empty. Per-run progress lines are shown only with
  /// jobs == 1 and config.progress (one run at a time: they cannot interleave).
  std::function<void(const std::string&)> report;
  /// One progress line on stderr for the whole experiment: the steps of all pending seeds
  /// together over their total, this launch's rate, the time left at it, and the seeds done
  /// (rewritten about once a second on a terminal, a plain line every 10 seconds otherwise;
  /// the report lines appear between). The runs' own progress lines are then off.
  bool progress = false;
};

/// What became of one seed.
struct SeedOutcome {
  std::uint64_t seed = 0;
  bool was_complete = false;  // found complete (ResumeSeeds) and left untouched
  bool resumed = false;       // continued from its resume point (ResumeSeeds)
  TrainResult result;         // of the run (empty when was_complete)
};

/// Runs `config` once per seed in `seeds` into SeedFolder(config.run_dir, seed), after
/// writing DIR/seeds.json (atomically, first: a kill at any later instant leaves an
/// experiment that ResumeSeeds finishes), then writes the summary. Each seed's run is Train
/// with config.seed = seed and config.run_dir = its folder; memory: the limit (or the
/// machine's available memory) is shared by the `jobs` runs at once, each held to its share.
/// Refused before anything is written (InvalidArgument): an empty or repeated seed list,
/// jobs < 1, jobs > 1 with threads > 1, config.run_dir empty, or a run_dir that already holds
/// an experiment, a run, or seed folders with run files, unless config.overwrite (then those
/// files are removed first); another process holding DIR/.lock (held for the whole
/// experiment). A failing seed does not stop the others; the first failure (in seed order)
/// is returned as "seed S: message" and no summary is written. An exception of a run (such as
/// std::bad_alloc) is rethrown on the calling thread once every run has ended, as a single run
/// would throw it. `outcomes` (if not null) gets one entry per seed, in seed order.
[[nodiscard]] Status TrainSeeds(const TrainConfig& config, const std::vector<std::uint64_t>& seeds,
                                const MultiSeedOptions& options, std::vector<SeedOutcome>* outcomes);

/// Finishes the experiment in `dir`: seeds whose run folder is complete (its eval.csv ends
/// with the evaluation at the experiment's last step, config.json holds the experiment's
/// settings and no staged folder of a save is left) are untouched; seeds with run files are
/// continued by ResumeTraining; seeds without are started by Train. `resume` gives the
/// settings seeds.json does not store: steps (0: seeds.json's; more extends every seed, and
/// seeds.json is rewritten with them), progress, threads and the memory limit. A seed folder
/// whose config.json holds other settings than the experiment's is refused naming it. Then
/// writes the summary (also when every seed was complete). Locks DIR/.lock first. Failures as
/// for TrainSeeds.
[[nodiscard]] Status ResumeSeeds(const std::string& dir, const ResumeOptions& resume, const MultiSeedOptions& options,
                                 std::vector<SeedOutcome>* outcomes);

}  // namespace bpql::deep
