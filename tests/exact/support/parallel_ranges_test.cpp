// The range helper behind the operator trees and the elementwise passes: every index of
// [0, total) visited exactly once, in ranges that depend on the arguments only.
#include "exact/support/parallel_ranges.hpp"

#include <gtest/gtest.h>

#include <atomic>
#include <mutex>
#include <set>
#include <utility>
#include <vector>

namespace bpql {
namespace {

std::set<std::pair<std::int64_t, std::int64_t>> Ranges(std::int64_t total, std::int64_t min_chunk, int threads) {
  std::mutex lock;
  std::set<std::pair<std::int64_t, std::int64_t>> ranges;
  ForRanges(total, min_chunk, threads, [&](std::int64_t begin, std::int64_t end) {
    std::lock_guard<std::mutex> hold(lock);
    ranges.insert({begin, end});
  });
  return ranges;
}

TEST(ParallelRangesTest, EveryIndexOnceInContiguousRanges) {
  for (std::int64_t total : {0, 1, 2, 7, 64, 1000, 65537}) {
    for (std::int64_t min_chunk : {1, 3, 1 << 14}) {
      for (int threads : {1, 2, 4, 7}) {
        SCOPED_TRACE(::testing::Message() << total << " items, min " << min_chunk << ", " << threads << " threads");
        std::vector<std::atomic<int>> visits(static_cast<std::size_t>(total));
        ForRanges(total, min_chunk, threads, [&](std::int64_t begin, std::int64_t end) {
          for (std::int64_t i = begin; i < end; ++i) visits[static_cast<std::size_t>(i)]++;
        });
        for (std::int64_t i = 0; i < total; ++i) ASSERT_EQ(visits[static_cast<std::size_t>(i)].load(), 1) << i;
        // The ranges tile [0, total) and there are ChunkCount of them, the same on every run.
        const auto ranges = Ranges(total, min_chunk, threads);
        EXPECT_EQ(static_cast<std::int64_t>(ranges.size()), ChunkCount(total, min_chunk, threads));
        std::int64_t next = 0;
        for (const auto& [begin, end] : ranges) {
          EXPECT_EQ(begin, next);
          EXPECT_LE(begin, end);
          next = end;
        }
        EXPECT_EQ(next, total);
        EXPECT_EQ(Ranges(total, min_chunk, threads), ranges);
      }
    }
  }
}

TEST(ParallelRangesTest, ElementwisePassesStayWholeBelowFourMinimumRanges) {
  for (std::int64_t size : {std::int64_t{0}, std::int64_t{100}, 4 * kElementwiseMinRange}) {
    int calls = 0;
    ElementwiseFor(size, [&](std::int64_t begin, std::int64_t end) {
      ++calls;
      EXPECT_EQ(begin, 0);
      EXPECT_EQ(end, size);
    });
    EXPECT_EQ(calls, 1) << size;
  }
  const std::int64_t size = 10 * kElementwiseMinRange + 3;
  std::vector<double> x(static_cast<std::size_t>(size), 1.0);
  ElementwiseFor(size, [&](std::int64_t begin, std::int64_t end) {
    EXPECT_GE(end - begin, kElementwiseMinRange);
    for (std::int64_t i = begin; i < end; ++i) x[static_cast<std::size_t>(i)] *= 2.0;
  });
  for (double v : x) ASSERT_EQ(v, 2.0);
}

}  // namespace
}  // namespace bpql
