#include "bpql/deep/agents/temporary_buffer.hpp"

#include <vector>

#include <gtest/gtest.h>

namespace bpql::deep {
namespace {

// Observation y_m = (m, -m) and action c_k = (k + 0.5): every value says where it came from.
std::vector<double> Y(int m) { return {static_cast<double>(m), -static_cast<double>(m)}; }
float C(int k) { return static_cast<float>(k) + 0.5f; }

// With d = 2, after Reset (y_0 and the no-ops c_0, c_1) the j-th Push records c_j and
// y_{j+1-d}; the augmented state is s̄_j = (y_{j-d}, c_{j-d}, c_{j-1}) and a tuple for m = j - d
// is formed from m >= d on: (s̄_m, y_m, c_m, r_m, s̄_{m+1}, y_{m+1}).
TEST(TemporaryBufferTest, AugmentedStatesAndTuplesFollowAlgorithmOne) {
  const int d = 2;
  TemporaryBuffer buffer(2, 1, d);
  EXPECT_EQ(buffer.augmented_dim(), 4);
  EXPECT_EQ(buffer.delay(), d);
  const float start[2] = {C(0), C(1)};
  const std::vector<double> y0 = Y(0);
  buffer.ResetWithStartActions(y0.data(), start);
  // s̄_2 = (y_0, c_0, c_1).
  EXPECT_EQ(buffer.augmented_state()[0], 0.0f);
  EXPECT_EQ(*buffer.pending_action(0), C(0));
  EXPECT_EQ(*buffer.pending_action(1), C(1));
  for (int j = d; j < 8; ++j) {
    const float c = C(j);
    const std::vector<double> y = Y(j + 1 - d);
    const bool stored = buffer.Push(&c, y.data(), 100.0 + (j - d), false);
    const int m = j - d;
    EXPECT_EQ(stored, m >= d) << "j " << j;
    // The current augmented state is now s̄_{j+1} = (y_{j+1-d}, c_{j+1-d}, c_j).
    EXPECT_EQ(buffer.latest_state()[0], static_cast<float>(j + 1 - d));
    EXPECT_EQ(buffer.latest_state()[1], -static_cast<float>(j + 1 - d));
    EXPECT_EQ(*buffer.pending_action(0), C(j + 1 - d));
    EXPECT_EQ(*buffer.pending_action(1), C(j));
    if (!stored) continue;
    const ExpandedTransition& t = buffer.transition();
    EXPECT_EQ(t.state[0], static_cast<float>(m));
    EXPECT_EQ(t.next_state[0], static_cast<float>(m + 1));
    EXPECT_EQ(t.action[0], C(m));
    EXPECT_EQ(t.reward, static_cast<float>(100 + m));
    EXPECT_FALSE(t.terminated);
    // s̄_m = (y_{m-d}, c_{m-d}, c_{m-1}) and s̄_{m+1} = (y_{m+1-d}, c_{m+1-d}, c_m).
    EXPECT_EQ(t.augmented_state[0], static_cast<float>(m - d));
    EXPECT_EQ(t.augmented_state[2], C(m - d));
    EXPECT_EQ(t.augmented_state[3], C(m - 1));
    EXPECT_EQ(t.next_augmented_state[0], static_cast<float>(m + 1 - d));
    EXPECT_EQ(t.next_augmented_state[2], C(m + 1 - d));
    EXPECT_EQ(t.next_augmented_state[3], C(m));
  }
}

// Without a delay the augmented state is the state, and every push forms a tuple whose
// terminal flag is the feedback's.
TEST(TemporaryBufferTest, ZeroDelayStoresEveryTransition) {
  TemporaryBuffer buffer(2, 1, 0);
  EXPECT_EQ(buffer.augmented_dim(), 2);
  const std::vector<double> y0 = Y(0), y1 = Y(1);
  buffer.Reset(y0.data(), nullptr);
  const float c = C(0);
  ASSERT_TRUE(buffer.Push(&c, y1.data(), 7.0, true));
  const ExpandedTransition& t = buffer.transition();
  EXPECT_EQ(t.augmented_state[0], 0.0f);
  EXPECT_EQ(t.state[0], 0.0f);
  EXPECT_EQ(t.next_state[0], 1.0f);
  EXPECT_EQ(t.next_augmented_state[1], -1.0f);
  EXPECT_EQ(t.action[0], C(0));
  EXPECT_EQ(t.reward, 7.0f);
  EXPECT_TRUE(t.terminated);
}

// Reset with a no-op fills the d pending actions with it.
TEST(TemporaryBufferTest, ResetQueuesTheNoOpAction) {
  TemporaryBuffer buffer(2, 2, 3);
  const std::vector<double> y0 = Y(4);
  const float noop[2] = {0.25f, -0.75f};
  buffer.Reset(y0.data(), noop);
  EXPECT_EQ(buffer.latest_state()[0], 4.0f);
  for (int i = 0; i < 3; ++i) {
    EXPECT_EQ(buffer.pending_action(i)[0], 0.25f);
    EXPECT_EQ(buffer.pending_action(i)[1], -0.75f);
  }
}

}  // namespace
}  // namespace bpql::deep
