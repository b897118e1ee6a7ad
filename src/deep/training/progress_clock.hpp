// How the progress lines of a run (trainer.cpp) and of an experiment over seeds
// (multi_seed.cpp) show times, and how often they show themselves.
#pragma once

#include <algorithm>
#include <chrono>
#include <string>

#include <fmt/format.h>

namespace bpql::deep {

/// Seconds as m:ss, or h:mm:ss from an hour on.
inline std::string ProgressClock(double seconds) {
  const long s = static_cast<long>(std::min(std::max(seconds, 0.0), 1e9) + 0.5);
  return s >= 3600 ? fmt::format("{}:{:02}:{:02}", s / 3600, s / 60 % 60, s % 60) : fmt::format("{}:{:02}", s / 60, s % 60);
}

/// A line rewritten about once a second on a terminal; elsewhere (a log file, a pipe, a
/// notebook's captured stream) a plain line every 10 seconds, so that a log holds lines and
/// not carriage returns.
inline std::chrono::seconds ProgressInterval(bool terminal) { return std::chrono::seconds(terminal ? 1 : 10); }

}  // namespace bpql::deep
