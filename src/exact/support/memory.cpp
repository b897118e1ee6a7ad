#include "bpql/support/memory.hpp"

#include <fmt/format.h>

#include <sys/resource.h>

#include <cerrno>
#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <tuple>

#include "support/memory_limits.hpp"

namespace bpql {

std::string FormatBytes(std::uint64_t bytes) {
  const double b = static_cast<double>(bytes);
  if (b >= 1024.0 * 1024 * 1024) return fmt::format("{:.2f} GiB", b / (1024.0 * 1024 * 1024));
  if (b >= 1024.0 * 1024) return fmt::format("{:.1f} MiB", b / (1024.0 * 1024));
  if (b >= 1024.0) return fmt::format("{:.1f} KiB", b / 1024.0);
  return fmt::format("{} B", bytes);
}

namespace {

// The first whitespace-separated number of a file ("max" and unreadable files: not a number).
bool ReadNumber(const std::string& path, std::uint64_t* value) {
  std::ifstream in(path);
  std::string word;
  if (!(in >> word) || word.empty() || word.find_first_not_of("0123456789") != std::string::npos) return false;
  errno = 0;
  const unsigned long long v = std::strtoull(word.c_str(), nullptr, 10);
  if (errno != 0) return false;
  *value = v;
  return true;
}

// The value in kB of `key` ("VmSize:") in a /proc status-style file, in bytes.
bool ReadKilobytes(const std::string& path, const std::string& key, std::uint64_t* bytes) {
  std::ifstream in(path);
  std::string line;
  while (std::getline(in, line)) {
    if (line.rfind(key, 0) != 0) continue;
    std::istringstream fields(line.substr(key.size()));
    std::uint64_t kb = 0;
    if (!(fields >> kb)) return false;
    *bytes = kb * 1024;
    return true;
  }
  return false;
}

void Consider(MemoryRoom* room, std::uint64_t bytes, const std::string& source) {
  if (room->bytes == 0 || bytes < room->bytes) *room = MemoryRoom{bytes, source};
}

// The room under the memory limits of a cgroup folder and every ancestor up to `root`.
void ConsiderCgroup(MemoryRoom* room, const std::filesystem::path& root, const std::string& group, const char* limit_file,
                    const char* usage_file, const char* source) {
  for (std::filesystem::path rel = std::filesystem::path(group).relative_path();; rel = rel.parent_path()) {
    const std::filesystem::path dir = root / rel;
    std::uint64_t limit = 0, usage = 0;
    // v1 writes "no limit" as a page-rounded 2^63 - 1; anything past 2^62 is no limit.
    if (ReadNumber((dir / limit_file).string(), &limit) && limit < (std::uint64_t{1} << 62)) {
      ReadNumber((dir / usage_file).string(), &usage);
      Consider(room, limit > usage ? limit - usage : 0, source);
    }
    if (rel.empty()) break;
  }
}

}  // namespace

MemoryRoom AvailableMemoryFrom(const MemorySources& sources) {
  MemoryRoom room;
  {
    std::ifstream meminfo(sources.meminfo);
    std::string key, unit;
    std::uint64_t value = 0;
    while (meminfo >> key >> value) {
      std::getline(meminfo, unit);
      if (key == "MemAvailable:") {
        Consider(&room, value * 1024, "MemAvailable");
        break;
      }
    }
  }
  std::ifstream cgroups(sources.self_cgroup);
  std::string line;
  while (std::getline(cgroups, line)) {
    // "hierarchy:controllers:path": v2 is "0::/path", v1 names "memory" among its controllers.
    const std::size_t a = line.find(':'), b = a == std::string::npos ? a : line.find(':', a + 1);
    if (b == std::string::npos) continue;
    const std::string controllers = line.substr(a + 1, b - a - 1), group = line.substr(b + 1);
    const std::filesystem::path root(sources.cgroup_root);
    if (line.compare(0, a, "0") == 0 && controllers.empty()) {
      ConsiderCgroup(&room, root, group, "memory.max", "memory.current", "cgroup memory.max");
      ConsiderCgroup(&room, root / "unified", group, "memory.max", "memory.current", "cgroup memory.max");
    } else if (("," + controllers + ",").find(",memory,") != std::string::npos) {
      ConsiderCgroup(&room, root / "memory", group, "memory.limit_in_bytes", "memory.usage_in_bytes",
                     "cgroup memory.limit_in_bytes");
    }
  }
  if (sources.read_rlimits) {
    for (const auto& [resource, key, source] : {std::tuple{RLIMIT_AS, "VmSize:", "ulimit -v"},
                                                std::tuple{RLIMIT_DATA, "VmData:", "ulimit -d"}}) {
      struct rlimit limit {};
      std::uint64_t used = 0;
      if (::getrlimit(resource, &limit) != 0 || limit.rlim_cur == RLIM_INFINITY) continue;
      ReadKilobytes(sources.self_status, key, &used);
      const auto cap = static_cast<std::uint64_t>(limit.rlim_cur);
      Consider(&room, cap > used ? cap - used : 0, source);
    }
  }
  return room;
}

std::uint64_t AvailableMemoryBytes() { return AvailableMemoryFrom(MemorySources{}).bytes; }

Status MemoryEstimate::Check(std::uint64_t limit_bytes) const {
  std::string source;
  if (limit_bytes == 0) {
    const MemoryRoom room = AvailableMemoryFrom(MemorySources{});
    limit_bytes = room.bytes;
    source = " (" + room.source + ")";
  }
  if (limit_bytes != 0 && bytes > limit_bytes)
    return Status::ResourceExhausted(fmt::format("request needs about {} ({}) but only {} is available{}",
                                                 FormatBytes(bytes), breakdown, FormatBytes(limit_bytes), source));
  return Status::Ok();
}

std::uint64_t SaturatedBytes(double bytes) {
  if (!(bytes > 0.0)) return 0;
  if (bytes >= 0x1p64) return UINT64_MAX;  // 2^64: every double below it is a whole number that fits
  return static_cast<std::uint64_t>(std::ceil(bytes));
}

}  // namespace bpql
