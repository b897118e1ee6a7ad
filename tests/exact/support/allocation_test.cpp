// KeepFreedMemoryInHeap: a large array freed and allocated again reuses the touched pages.
#include "bpql/support/allocation.hpp"

#include <gtest/gtest.h>

#include "test_util.hpp"

#include <cstring>
#include <memory>

namespace bpql {
namespace {

using bpql::testing::MinorFaults;

TEST(AllocationTest, FreedLargeArraysAreReusedWithoutNewPageFaults) {
  KeepFreedMemoryInHeap();
  constexpr std::size_t kBytes = 24u << 20;  // one j-vector at d = 10
  auto touch = [] {
    std::unique_ptr<char[]> block(new char[kBytes]);
    std::memset(block.get(), 1, kBytes);
    // The compiler may drop an allocation it can see unused: make the writes observable.
    asm volatile("" : : "r"(block.get()) : "memory");
  };
  touch();  // first touch: faults once per page
  const long before = MinorFaults();
  for (int k = 0; k < 5; ++k) touch();
  // Without the setting each round maps 24 MB afresh: 6,144 faults a round, 30,720 in all.
  EXPECT_LT(MinorFaults() - before, 500);
}

}  // namespace
}  // namespace bpql
