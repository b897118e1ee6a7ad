// The exit status of a command, from its outcome: what `bpql` and the Python package's hand-off
// of `bpql eval` / `bpql train --resume` (python -m bpql._command_line) both exit with.
#pragma once

#include "bpql/support/status.hpp"

namespace bpql {

/// 0 success; 2 bad input or a request refused up front (InvalidArgument, ResourceExhausted);
/// 3 a non-finite result; 1 any other failure while running (Cancelled included).
inline int CommandExitStatus(const Status& status) {
  switch (status.code()) {
    case StatusCode::kOk: return 0;
    case StatusCode::kInvalidArgument:
    case StatusCode::kResourceExhausted: return 2;
    case StatusCode::kNonFinite: return 3;
    case StatusCode::kNotConverged:
    case StatusCode::kNumericalError:
    case StatusCode::kIoError:
    case StatusCode::kCancelled: return 1;
  }
  return 1;
}

}  // namespace bpql
