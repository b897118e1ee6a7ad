// Where AvailableMemoryBytes reads the limits from (memory.cpp): the kernel's files, or a
// copy of them laid out elsewhere for a test.
#pragma once

#include <cstdint>
#include <string>

namespace bpql {

/// The files and limits that bound the memory a process may still take.
struct MemorySources {
  std::string meminfo = "/proc/meminfo";          // MemAvailable
  std::string self_cgroup = "/proc/self/cgroup";  // which cgroup (v2 "0::/path", v1 "N:memory:/path")
  std::string cgroup_root = "/sys/fs/cgroup";     // v2 memory.max/current; v1 memory/ limit_in_bytes/usage_in_bytes
  std::string self_status = "/proc/self/status";  // VmSize and VmData, against the rlimits
  bool read_rlimits = true;                       // RLIMIT_AS and RLIMIT_DATA of this process
};

/// The room left and what sets it: the least of MemAvailable, the room under every limit of
/// the process's cgroup and its ancestors (v2 and v1), and under RLIMIT_AS and RLIMIT_DATA.
struct MemoryRoom {
  std::uint64_t bytes = 0;  // 0: nothing known
  std::string source;       // "MemAvailable", "cgroup memory.max", "ulimit -v", ...
};
MemoryRoom AvailableMemoryFrom(const MemorySources& sources);

}  // namespace bpql
