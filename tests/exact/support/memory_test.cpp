// MemoryEstimate::Check, FormatBytes and SaturatedBytes (include/bpql/support/memory.hpp).
#include "bpql/support/memory.hpp"

#include <gtest/gtest.h>
#include <sys/resource.h>
#include <sys/wait.h>
#include <unistd.h>

#include <filesystem>
#include <fstream>

#include "exact/support/memory_limits.hpp"

#include <cmath>
#include <cstdint>
#include <limits>
#include <string>

namespace bpql {
namespace {

constexpr std::uint64_t kMax = std::numeric_limits<std::uint64_t>::max();
constexpr std::uint64_t kGiB = std::uint64_t{1} << 30;

TEST(MemoryTest, FormatBytesSwitchesUnitAtEachPowerOf1024) {
  // Below 1024 the count is exact bytes; from 1024 on a binary unit is used.
  EXPECT_EQ(FormatBytes(0), "0 B");
  EXPECT_EQ(FormatBytes(1), "1 B");
  EXPECT_EQ(FormatBytes(1023), "1023 B");
  EXPECT_EQ(FormatBytes(1024), "1.0 KiB");
  EXPECT_EQ(FormatBytes(1024 * 1024 - 1), "1024.0 KiB");  // just below the MiB boundary
  EXPECT_EQ(FormatBytes(1024 * 1024), "1.0 MiB");
  EXPECT_EQ(FormatBytes(kGiB - 1), "1024.0 MiB");
  EXPECT_EQ(FormatBytes(kGiB), "1.00 GiB");
  EXPECT_EQ(FormatBytes(kGiB + kGiB / 2), "1.50 GiB");
}

TEST(MemoryTest, FormatBytesOfHugeCountsStaysInGiBWithoutWrapping) {
  // The largest count is 2^64 - 1 bytes = 2^34 GiB (to two decimals): no overflow, no sign.
  EXPECT_EQ(FormatBytes(kMax), "17179869184.00 GiB");
  EXPECT_EQ(FormatBytes(kMax / 2 + 1), "8589934592.00 GiB");
  EXPECT_EQ(FormatBytes(kMax).find('-'), std::string::npos);
}

TEST(MemoryTest, SaturatedBytesClampsNegativeNanAndHugeValues) {
  // Nothing below zero (or NaN) wraps into a huge count; huge and infinite values saturate.
  EXPECT_EQ(SaturatedBytes(0.0), 0u);
  EXPECT_EQ(SaturatedBytes(-0.0), 0u);
  EXPECT_EQ(SaturatedBytes(-1.0), 0u);
  EXPECT_EQ(SaturatedBytes(-1e300), 0u);
  EXPECT_EQ(SaturatedBytes(-INFINITY), 0u);
  EXPECT_EQ(SaturatedBytes(std::nan("")), 0u);
  EXPECT_EQ(SaturatedBytes(INFINITY), kMax);
  EXPECT_EQ(SaturatedBytes(1e300), kMax);
  EXPECT_EQ(SaturatedBytes(0x1.0p64), kMax);   // 2^64: one past the largest count
  EXPECT_EQ(SaturatedBytes(0x1.0p70), kMax);
}

TEST(MemoryTest, SaturatedBytesKeepsRepresentableCountsExactly) {
  // Whole numbers that a std::uint64_t holds (and a double represents) come back unchanged.
  EXPECT_EQ(SaturatedBytes(1.0), 1u);
  EXPECT_EQ(SaturatedBytes(1024.0), 1024u);
  EXPECT_EQ(SaturatedBytes(static_cast<double>(kGiB) * 24), kGiB * 24);
  EXPECT_EQ(SaturatedBytes(0x1.0p53), std::uint64_t{1} << 53);
  EXPECT_EQ(SaturatedBytes(0x1.0p63), std::uint64_t{1} << 63);
  EXPECT_EQ(SaturatedBytes(1e19), std::uint64_t{10000000000000000000u});
  // A fractional estimate is never rounded down to zero bytes.
  EXPECT_GE(SaturatedBytes(0.5), 0u);
  EXPECT_LE(SaturatedBytes(0.5), 1u);
  EXPECT_GE(SaturatedBytes(1000.25), 1000u);
  EXPECT_LE(SaturatedBytes(1000.25), 1001u);
}

TEST(MemoryTest, SaturatedBytesKeepsCountsJustBelowTwoTo64) {
  // The header's clamp is "to what a std::uint64_t holds": 1.8e19 < 2^64 - 1 is held (it saturated
  // from 1.8e19 until this test found it).
  EXPECT_EQ(SaturatedBytes(1.8e19), std::uint64_t{18000000000000000000u});
  EXPECT_EQ(SaturatedBytes(0x1.fffffffffffffp63), std::uint64_t{18446744073709549568u});
}

TEST(MemoryTest, CheckRefusesAboveTheLimitWithTheEstimateInTheMessage) {
  // bytes > limit: ResourceExhausted, naming the estimate, its breakdown and the limit.
  MemoryEstimate e;
  e.bytes = 3 * kGiB / 2;
  e.breakdown = "belief 1.0 GiB + chain 0.5 GiB";
  const Status st = e.Check(kGiB);
  EXPECT_EQ(st.code(), StatusCode::kResourceExhausted);
  EXPECT_NE(st.message().find(FormatBytes(e.bytes)), std::string::npos) << st.message();
  EXPECT_NE(st.message().find(e.breakdown), std::string::npos) << st.message();
  EXPECT_NE(st.message().find(FormatBytes(kGiB)), std::string::npos) << st.message();
  // One byte over is refused too.
  e.bytes = kGiB + 1;
  EXPECT_EQ(e.Check(kGiB).code(), StatusCode::kResourceExhausted);
  // A saturated estimate is refused by any finite limit.
  e.bytes = SaturatedBytes(1e30);
  EXPECT_EQ(e.Check(kMax - 1).code(), StatusCode::kResourceExhausted);
}

TEST(MemoryTest, CheckAcceptsUpToAndIncludingTheLimit) {
  // Only what exceeds the limit is refused.
  MemoryEstimate e;
  e.bytes = kGiB;
  EXPECT_TRUE(e.Check(kGiB).ok());
  EXPECT_TRUE(e.Check(kGiB + 1).ok());
  e.bytes = 0;
  EXPECT_TRUE(e.Check(1).ok());
  e.bytes = kMax;
  EXPECT_TRUE(e.Check(kMax).ok());
}

TEST(MemoryTest, LimitZeroMeansTheAvailableMemory) {
  // With limit 0 the machine's MemAvailable is the limit (when it is known).
  const std::uint64_t available = AvailableMemoryBytes();
  MemoryEstimate e;
  e.bytes = 1;
  EXPECT_TRUE(e.Check(0).ok());
  e.bytes = kMax;
  const Status st = e.Check(0);
  if (available == 0) {
    EXPECT_TRUE(st.ok());  // unknown: nothing to check against
  } else {
    EXPECT_EQ(st.code(), StatusCode::kResourceExhausted);
    EXPECT_NE(st.message().find(FormatBytes(kMax)), std::string::npos) << st.message();
  }
}

}  // namespace
}  // namespace bpql

namespace bpql {
namespace {

namespace fs = std::filesystem;

// A copy of the kernel's files in a scratch folder (memory_limits.hpp's MemorySources).
class MemoryLimitsTest : public ::testing::Test {
 protected:
  void SetUp() override {
    root_ = fs::temp_directory_path() / ("bpql_memory_" + std::to_string(::getpid()));
    fs::remove_all(root_);
    fs::create_directories(root_);
    sources_.meminfo = Put("meminfo", "MemTotal:       25165824 kB\nMemAvailable:   10485760 kB\n");
    sources_.self_cgroup = (root_ / "cgroup").string();
    sources_.cgroup_root = (root_ / "sys").string();
    sources_.read_rlimits = false;
  }
  void TearDown() override { fs::remove_all(root_); }
  std::string Put(const std::string& name, const std::string& text) {
    fs::create_directories((root_ / name).parent_path());
    std::ofstream((root_ / name).string()) << text;
    return (root_ / name).string();
  }
  fs::path root_;
  MemorySources sources_;
};

TEST_F(MemoryLimitsTest, MemAvailableAloneIsTheRoom) {
  Put("cgroup", "0::/\n");
  const MemoryRoom room = AvailableMemoryFrom(sources_);
  EXPECT_EQ(room.bytes, 10 * kGiB);
  EXPECT_EQ(room.source, "MemAvailable");
}

// cgroup v2 (Slurm, systemd, containers): the room under memory.max, in the process's group
// and in every ancestor; "max" is no limit.
TEST_F(MemoryLimitsTest, CgroupV2LimitsOfTheGroupAndItsAncestorsBind) {
  Put("cgroup", "0::/slurm/job7\n");
  Put("sys/slurm/job7/memory.max", std::to_string(4 * kGiB) + "\n");
  Put("sys/slurm/job7/memory.current", std::to_string(kGiB) + "\n");
  MemoryRoom room = AvailableMemoryFrom(sources_);
  EXPECT_EQ(room.bytes, 3 * kGiB);
  EXPECT_EQ(room.source, "cgroup memory.max");
  Put("sys/slurm/memory.max", std::to_string(2 * kGiB) + "\n");
  Put("sys/slurm/memory.current", "0\n");
  EXPECT_EQ(AvailableMemoryFrom(sources_).bytes, 2 * kGiB) << "the ancestor's limit is smaller";
  Put("sys/slurm/memory.max", "max\n");
  Put("sys/slurm/job7/memory.max", "max\n");
  room = AvailableMemoryFrom(sources_);
  EXPECT_EQ(room.bytes, 10 * kGiB);
  EXPECT_EQ(room.source, "MemAvailable");
  // A container's own root (cgroup namespace: "0::/") with a limit.
  Put("cgroup", "0::/\n");
  Put("sys/memory.max", std::to_string(kGiB) + "\n");
  Put("sys/memory.current", std::to_string(kGiB + 1) + "\n");
  EXPECT_EQ(AvailableMemoryFrom(sources_).bytes, 0u) << "over the limit already: no room, not a wrap-around";
}

// cgroup v1 (this machine's kind): memory.limit_in_bytes less usage; the unlimited value
// (2^63 - 4096) is no limit.
TEST_F(MemoryLimitsTest, CgroupV1LimitsBindAndUnlimitedIsNoLimit) {
  Put("cgroup", "9:name=systemd:/\n4:memory:/process_api/abc\n3:cpuset:/\n0::/\n");
  Put("sys/memory/process_api/abc/memory.limit_in_bytes", "9223372036854771712\n");
  Put("sys/memory/process_api/abc/memory.usage_in_bytes", std::to_string(kGiB) + "\n");
  EXPECT_EQ(AvailableMemoryFrom(sources_).source, "MemAvailable");
  Put("sys/memory/process_api/abc/memory.limit_in_bytes", std::to_string(3 * kGiB / 2) + "\n");
  const MemoryRoom room = AvailableMemoryFrom(sources_);
  EXPECT_EQ(room.bytes, kGiB / 2);
  EXPECT_EQ(room.source, "cgroup memory.limit_in_bytes");
}

// RLIMIT_AS (ulimit -v), in a child so that the limit does not stay with the test process:
// the room is the limit less the address space in use, and Check names it.
TEST(MemoryLimitsRlimitTest, UlimitVIsTheRoomAndCheckNamesIt) {
  const pid_t pid = ::fork();
  ASSERT_GE(pid, 0);
  if (pid == 0) {
    std::uint64_t used = 0;
    std::ifstream status("/proc/self/status");
    std::string line;
    while (std::getline(status, line))
      if (line.rfind("VmSize:", 0) == 0) used = std::stoull(line.substr(7)) * 1024;
    rlimit limit{};
    limit.rlim_cur = limit.rlim_max = static_cast<rlim_t>(used + kGiB);
    if (used == 0 || ::setrlimit(RLIMIT_AS, &limit) != 0) _exit(20);
    const std::uint64_t room = AvailableMemoryBytes();
    if (room > kGiB || room < kGiB / 2) _exit(21);  // the limit less what was mapped since
    MemoryEstimate e;
    e.bytes = 2 * kGiB;
    e.breakdown = "test";
    const Status st = e.Check(0);
    _exit(st.code() == StatusCode::kResourceExhausted && st.message().find("(ulimit -v)") != std::string::npos ? 0 : 22);
  }
  int raw = 0;
  ASSERT_EQ(::waitpid(pid, &raw, 0), pid);
  ASSERT_TRUE(WIFEXITED(raw));
  EXPECT_EQ(WEXITSTATUS(raw), 0) << "20: no limit set; 21: the room is not the limit's; 22: Check did not name it";
}

}  // namespace
}  // namespace bpql
