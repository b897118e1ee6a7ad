// Private: the verify engines' timer.
#pragma once

#include <chrono>

namespace bpql {

/// Seconds from `since` to now on the steady clock (phase and total times of a verification).
inline double Seconds(std::chrono::steady_clock::time_point since) {
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - since).count();
}

}  // namespace bpql
