// What an interrupted training run says (issue 29): Ctrl-C or a kill ended it, and how to go on.
#pragma once

#include <string>

namespace bpql::cli {

/// From now until the process ends, SIGINT and SIGTERM print one line on stderr saying that
/// `bpql train --resume RUN_DIR` continues the run (a run folder is resumable at any moment),
/// then end the process as the signal would have (its default action: status 128 + N in a
/// shell), so nothing of the run's files changes from what a plain kill leaves.
void SayHowToResumeOnInterrupt(const std::string& run_dir);

}  // namespace bpql::cli
