#include "bpql/deep/agents/replay_memory.hpp"

#include <unistd.h>

#include <cstdio>
#include <fstream>
#include <iterator>
#include <string>
#include <vector>

#include <gtest/gtest.h>

namespace bpql::deep {
namespace {

TEST(ReplayMemoryTest, RingOverwritesOldestAndSamplesStoredEntries) {
  ReplayMemory memory(2, 1, 1, 4);
  for (int i = 0; i < 6; ++i) {
    const float s[2] = {static_cast<float>(i), static_cast<float>(-i)};
    const float q = static_cast<float>(10 * i), a = static_cast<float>(i) + 0.5f;
    const float ns[2] = {static_cast<float>(i + 1), 0.0f};
    const float nq = q + 10.0f;
    memory.Add(s, &q, &a, static_cast<float>(i), i == 5, ns, &nq);
  }
  EXPECT_EQ(memory.size(), 4);
  ReplayMemory::Batch batch;
  memory.MakeBatch(64, &batch);
  Rng rng(1);
  memory.Sample(rng, &batch);
  std::vector<int> seen(6, 0);
  for (int b = 0; b < 64; ++b) {
    const int i = static_cast<int>(batch.actor_state(0, b));
    ASSERT_GE(i, 2);  // entries 0 and 1 were overwritten
    ++seen[i];
    EXPECT_EQ(batch.actor_state(1, b), -static_cast<float>(i));
    EXPECT_EQ(batch.critic_state(0, b), 10.0f * static_cast<float>(i));
    EXPECT_EQ(batch.next_critic_state(0, b), 10.0f * static_cast<float>(i) + 10.0f);
    EXPECT_EQ(batch.action(0, b), static_cast<float>(i) + 0.5f);
    EXPECT_EQ(batch.reward[b], static_cast<float>(i));
    EXPECT_EQ(batch.not_terminated[b], i == 5 ? 0.0f : 1.0f);
    EXPECT_EQ(batch.next_actor_state(0, b), static_cast<float>(i + 1));
  }
  for (int i = 2; i < 6; ++i) EXPECT_GT(seen[i], 0);
}


// The replay memory's file round-trips exactly and is refused, naming it, when damaged.
TEST(ReplayMemoryTest, SaveLoadRoundTripsAndDamageIsRefused) {
  ReplayMemory memory(2, 1, 1, 8);
  for (int i = 0; i < 5; ++i) {
    const float a[2] = {static_cast<float>(i), 1.0f}, c[1] = {0.5f * static_cast<float>(i)}, act[1] = {-0.25f};
    memory.Add(a, c, act, static_cast<float>(i), i == 4, a, c);
  }
  const std::string path = ::testing::TempDir() + "replay_test_" + std::to_string(::getpid()) + ".bin";
  ASSERT_TRUE(memory.Save(path).ok());
  ReplayMemory loaded(2, 1, 1, 8);
  ASSERT_TRUE(loaded.Load(path).ok());
  EXPECT_EQ(loaded.size(), 5);
  ReplayMemory::Batch x, y;
  memory.MakeBatch(16, &x);
  loaded.MakeBatch(16, &y);
  Rng r1(3), r2(3);
  memory.Sample(r1, &x);
  loaded.Sample(r2, &y);
  EXPECT_EQ((x.actor_state - y.actor_state).norm(), 0.0f);
  EXPECT_EQ((x.reward - y.reward).norm(), 0.0f);
  std::string bytes;
  {
    std::ifstream in(path, std::ios::binary);
    bytes.assign(std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>());
  }
  bytes[70] ^= 1;
  std::ofstream(path, std::ios::binary | std::ios::trunc) << bytes;
  const Status s = loaded.Load(path);
  EXPECT_NE(s.message().find(path + ": checksum mismatch"), std::string::npos) << s.message();
  ReplayMemory other(3, 1, 1, 8);  // another shape
  bytes[70] ^= 1;
  std::ofstream(path, std::ios::binary | std::ios::trunc) << bytes;
  EXPECT_NE(other.Load(path).message().find("do not match"), std::string::npos);
  std::remove(path.c_str());
}

// With two threads the copies are split between the threads; the entries drawn and the batch
// are the same as on one, bit for bit, and the generator ends in the same state.
TEST(ReplayMemoryTest, TwoThreadSamplingDrawsTheSameBatch) {
  ReplayMemory one(7, 3, 2, 300), two(7, 3, 2, 300);
  two.set_threads(2);
  EXPECT_EQ(one.threads(), 1);
  EXPECT_EQ(two.threads(), 2);
  Rng data(4);
  std::vector<float> a(7), c(3), act(2), na(7), nc(3);
  for (int i = 0; i < 250; ++i) {
    for (auto* v : {&a, &c, &act, &na, &nc})
      for (float& x : *v) x = static_cast<float>(data.Normal());
    for (ReplayMemory* m : {&one, &two}) m->Add(a.data(), c.data(), act.data(), static_cast<float>(i), i % 9 == 0, na.data(), nc.data());
  }
  ReplayMemory::Batch x, y;
  one.MakeBatch(256, &x);
  two.MakeBatch(256, &y);
  Rng r1(11), r2(11);
  for (int k = 0; k < 3; ++k) {
    one.Sample(r1, &x);
    two.Sample(r2, &y);
    EXPECT_EQ(x.drawn, y.drawn);
    EXPECT_EQ(x.actor_state, y.actor_state);
    EXPECT_EQ(x.critic_state, y.critic_state);
    EXPECT_EQ(x.action, y.action);
    EXPECT_EQ(x.next_actor_state, y.next_actor_state);
    EXPECT_EQ(x.next_critic_state, y.next_critic_state);
    EXPECT_EQ(x.reward, y.reward);
    EXPECT_EQ(x.not_terminated, y.not_terminated);
  }
  EXPECT_EQ(r1.UniformInt(1000000), r2.UniformInt(1000000));
  // Counts above 2 mean 2, below 1 mean 1.
  two.set_threads(8);
  EXPECT_EQ(two.threads(), 2);
  two.set_threads(0);
  EXPECT_EQ(two.threads(), 1);
}

// A slot of dimension 0 stores nothing and needs no pointer.
TEST(ReplayMemoryTest, ASlotOfDimensionZeroTakesNullPointers) {
  ReplayMemory memory(0, 2, 1, 4);
  const float s[2] = {1.0f, 2.0f}, ns[2] = {3.0f, 4.0f}, a = 0.5f;
  memory.Add(nullptr, s, &a, 1.0f, false, nullptr, ns);
  ReplayMemory::Batch batch;
  memory.MakeBatch(3, &batch);
  EXPECT_EQ(batch.actor_state.rows(), 0);
  Rng rng(2);
  memory.Sample(rng, &batch);
  for (int b = 0; b < 3; ++b) {
    EXPECT_EQ(batch.critic_state(1, b), 2.0f);
    EXPECT_EQ(batch.next_critic_state(0, b), 3.0f);
  }
}

}  // namespace
}  // namespace bpql::deep
