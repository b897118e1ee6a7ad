#include "bpql/support/memory.hpp"

#include <fmt/format.h>

#include <cmath>
#include <fstream>

namespace bpql {

std::string FormatBytes(std::uint64_t bytes) {
  const double b = static_cast<double>(bytes);
  if (b >= 1024.0 * 1024 * 1024) return fmt::format("{:.2f} GiB", b / (1024.0 * 1024 * 1024));
  if (b >= 1024.0 * 1024) return fmt::format("{:.1f} MiB", b / (1024.0 * 1024));
  if (b >= 1024.0) return fmt::format("{:.1f} KiB", b / 1024.0);
  return fmt::format("{} B", bytes);
}

std::uint64_t AvailableMemoryBytes() {
  std::ifstream meminfo("/proc/meminfo");
  std::string key;
  std::uint64_t value;
  std::string unit;
  while (meminfo >> key >> value) {
    std::getline(meminfo, unit);
    if (key == "MemAvailable:") return value * 1024;
  }
  return 0;
}

Status MemoryEstimate::Check(std::uint64_t limit_bytes) const {
  if (limit_bytes == 0) limit_bytes = AvailableMemoryBytes();
  if (limit_bytes != 0 && bytes > limit_bytes)
    return Status::ResourceExhausted(fmt::format("request needs about {} ({}) but only {} is available",
                                                 FormatBytes(bytes), breakdown, FormatBytes(limit_bytes)));
  return Status::Ok();
}

std::uint64_t SaturatedBytes(double bytes) {
  if (!(bytes > 0.0)) return 0;
  if (bytes >= 0x1p64) return UINT64_MAX;  // 2^64: every double below it is a whole number that fits
  return static_cast<std::uint64_t>(std::ceil(bytes));
}

}  // namespace bpql
