// The files of a run folder that are not part of the run's deterministic record (config.json,
// eval.csv, the deterministic columns of losses.csv and episodes.csv, checkpoint/, resume/):
//  - run_info.json, the provenance of each launch of the run (the first one and every
//    resume): command line, version and git commit of the build, start time (UTC), threads;
//  - run_summary.json, the summary of a finished run (final evaluation, mean of the last three,
//    steps, updates, wall time, steps per second).
// They hold what differs from one launch to the next (times, command lines), which is why they
// are files of their own: a resumed run's other files stay byte-identical to an uninterrupted
// run's (docs/train-config.md, "Provenance and wall time").
#pragma once

#include <chrono>
#include <string>
#include <vector>

#include "bpql/deep/training/trainer.hpp"
#include "bpql/support/status.hpp"
#include "bpql/support/version.hpp"

namespace bpql::deep {

/// `time` in UTC, ISO 8601 to the second: "2026-12-17T18:53:38Z".
std::string UtcTimestamp(std::chrono::system_clock::time_point time);

/// One launch of a run: its start (`kind` "start") or a resume ("resume").
struct RunLaunch {
  std::string kind;                       // "start" or "resume"
  std::vector<std::string> command_line;  // as given (empty: not a command; JSON null)
  std::string version, commit;            // BuildVersion(), BuildCommit() of the build that ran it
  std::string start_time;                 // UtcTimestamp of the launch
  int threads = 1;                        // AgentConfig::threads of the launch
  long from_step = 0;                     // the step it started from (0, or its resume point's)
  long steps = 0;                         // the run's length as this launch ran it (--steps)
};

/// Reads DIR/run_info.json (format "bpql-run-info 1": an object with "format" and "launches",
/// one object per launch with the fields of RunLaunch, at least one). An absent, unreadable or
/// malformed file is InvalidArgument naming the file (and the entry).
[[nodiscard]] Status ReadRunInfo(const std::string& path, std::vector<RunLaunch>* launches);

/// Appends `launch` to the launches in `path` (a fresh list when the file is absent, or when
/// `fresh`: a new run's first launch) and replaces the file atomically. An existing file that
/// does not read (ReadRunInfo) is refused with its message, untouched.
[[nodiscard]] Status AppendRunLaunch(const std::string& path, const RunLaunch& launch, bool fresh);

/// What run_summary.json holds: the run's outcome (deterministic) and its times.
struct RunSummary {
  long steps = 0, updates = 0, episodes = 0;
  EvalPoint final_eval;
  double last3_mean = 0;  // mean of the last min(3, n) evaluations' means
  int last3_count = 0;
  double wall_time_s = 0;       // the run's wall time (docs/train-config.md: counted across resumes)
  long wall_time_from_step = 0; // the step its wall time counts from (0 but for runs of an earlier build)
  double steps_per_second = 0;  // (steps - wall_time_from_step) / wall_time_s
  long out_of_order_arrivals = -1;  // random delays: packets that arrived out of order (-1: constant delays, not written)
};

/// The summary of a finished run with evaluations `evals` (at least one).
RunSummary SummarizeRun(const std::vector<EvalPoint>& evals, long steps, long updates, long episodes, double wall_time_s,
                        long wall_time_from_step);

/// Writes `summary` to `path` atomically (format "bpql-run-summary 1"; wall_time_from_step only
/// when it is not 0, out_of_order_arrivals only when it is >= 0).
[[nodiscard]] Status WriteRunSummary(const std::string& path, const RunSummary& summary);

}  // namespace bpql::deep
