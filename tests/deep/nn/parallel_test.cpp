// The two-part split of the MLP's products (parallel.cpp): the thread count is the caller's
// argument, nested parts run on their thread alone, and one thread runs part 1 first.
#include "bpql/deep/nn/parallel.hpp"

#include <atomic>
#include <vector>

#include <gtest/gtest.h>

#include "bpql/support/parallel.hpp"

namespace bpql::deep {
namespace {

TEST(MlpPartsTest, UsableThreadsFollowTheArgumentOutsideParts) {
  EXPECT_EQ(UsableThreads(1), 1);
  EXPECT_EQ(UsableThreads(2), 2);
  EXPECT_EQ(UsableThreads(8), 2);
  EXPECT_EQ(UsableThreads(0), 1);
}

// On one thread part 1 runs before part 0, each exactly once, and nothing is handed to the
// parallel runtime's team.
TEST(MlpPartsTest, OneThreadRunsPartOneFirst) {
  std::vector<int> order;
  auto part = [&](int p) { order.push_back(p); };
  ResetParallelCounters();
  RunInTwoParts(1, part);
  EXPECT_EQ(order, (std::vector<int>{1, 0}));
  EXPECT_EQ(GetParallelCounters().loops, 0);
}

// With two threads both parts run once, and part 0 may wait for part 1's progress.
TEST(MlpPartsTest, TwoThreadsRunBothPartsAndPartZeroMayWaitForPartOne) {
  for (int repeat = 0; repeat < 20; ++repeat) {
    std::atomic<int> runs[2] = {0, 0};
    std::atomic<int> progress{3};
    int seen_by_zero = -1;
    auto part = [&](int p) {
      ++runs[p];
      if (p == 1) {
        for (int v = 2; v >= 0; --v) {
          progress.store(v, std::memory_order_release);
          progress.notify_all();
        }
      } else {
        WaitUntilAtMost(progress, 0);
        seen_by_zero = progress.load();
      }
    };
    ResetParallelCounters();
    RunInTwoParts(2, part);
    EXPECT_EQ(runs[0].load(), 1);
    EXPECT_EQ(runs[1].load(), 1);
    EXPECT_EQ(seen_by_zero, 0);
    EXPECT_EQ(GetParallelCounters().loops, 1);
  }
}

// Inside a part a nested split runs on the same thread alone, whatever it asks for.
TEST(MlpPartsTest, NestedPartsRunOnTheirThreadAlone) {
  std::atomic<int> nested_usable[2] = {0, 0};
  std::vector<int> inner_order[2];
  auto outer = [&](int p) {
    nested_usable[p] = UsableThreads(2);
    auto inner = [&](int q) { inner_order[p].push_back(q); };
    RunInTwoParts(2, inner);
  };
  RunInTwoParts(2, outer);
  for (int p = 0; p < 2; ++p) {
    EXPECT_EQ(nested_usable[p].load(), 1);
    EXPECT_EQ(inner_order[p], (std::vector<int>{1, 0}));
  }
  EXPECT_EQ(UsableThreads(2), 2);  // back outside: the caller's argument again
}

}  // namespace
}  // namespace bpql::deep
