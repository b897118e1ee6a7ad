// Memory estimates made before allocation, and the limit they are checked against.
#pragma once

#include <cstdint>
#include <string>

#include "bpql/support/status.hpp"

namespace bpql {

/// Bytes that a request needs, estimated before allocation; `Check` refuses what exceeds
/// `limit_bytes` (0: AvailableMemoryBytes, and the message says which limit that was) with the
/// estimate in the message.
struct MemoryEstimate {
  std::uint64_t bytes = 0;
  std::string breakdown;
  [[nodiscard]] Status Check(std::uint64_t limit_bytes) const;
};
/// The memory this process may still take, or 0 if unknown: the least of the machine's
/// MemAvailable, the room under its cgroup's memory limit and every ancestor's (v2 memory.max,
/// v1 memory.limit_in_bytes, as Slurm and containers set them) and under RLIMIT_AS and
/// RLIMIT_DATA (`ulimit -v`, `ulimit -d`). Check names the one that binds.
std::uint64_t AvailableMemoryBytes();
std::string FormatBytes(std::uint64_t bytes);
/// `bytes` as a double, clamped to what a std::uint64_t holds (estimates are computed in
/// double so that absurd sizes saturate instead of wrapping around).
std::uint64_t SaturatedBytes(double bytes);

}  // namespace bpql
