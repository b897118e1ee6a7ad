#include "bpql/support/parallel.hpp"

#include <atomic>
#include <chrono>
#include <thread>
#include <vector>

#include <gtest/gtest.h>

namespace bpql {
namespace {

// Every chunk runs exactly once, every slot is below the thread count, and no two chunks run
// at the same time with the same slot: for thread counts up to four times this machine's
// cores, and chunk counts from one to many.
TEST(ParallelTest, EveryChunkRunsOnceAndSlotsAreExclusive) {
  for (int threads : {1, 2, 3, 4, 8}) {
    for (std::int64_t chunks : {1, 2, 3, 17, 1000}) {
      std::vector<std::atomic<int>> runs(static_cast<std::size_t>(chunks));
      std::vector<std::atomic<int>> in_use(static_cast<std::size_t>(threads));
      std::atomic<int> bad_slot{0}, shared_slot{0};
      ParallelFor(chunks, threads, [&](std::int64_t c, int slot) {
        if (slot < 0 || slot >= threads) {
          bad_slot.fetch_add(1);
          return;
        }
        if (in_use[static_cast<std::size_t>(slot)].fetch_add(1) != 0) shared_slot.fetch_add(1);
        runs[static_cast<std::size_t>(c)].fetch_add(1);
        volatile double sink = 0.0;
        for (int k = 0; k < 2000; ++k) sink = sink + k;  // long enough for others to join
        in_use[static_cast<std::size_t>(slot)].fetch_sub(1);
      });
      EXPECT_EQ(bad_slot.load(), 0) << threads << " threads, " << chunks << " chunks";
      EXPECT_EQ(shared_slot.load(), 0) << threads << " threads, " << chunks << " chunks";
      for (std::int64_t c = 0; c < chunks; ++c)
        ASSERT_EQ(runs[static_cast<std::size_t>(c)].load(), 1) << "chunk " << c << " of " << chunks << ", " << threads << " threads";
    }
  }
}

// Two threads really run at once: a chunk that waits for the other chunk to start finishes,
// whichever thread took which (the watchdog only turns a hang into a failure).
TEST(ParallelTest, TwoThreadsRunChunksConcurrently) {
  ResetParallelCounters();  // ends a fall-back, which would run both chunks on one thread
  std::atomic<int> started{0};
  std::atomic<bool> timed_out{false};
  ParallelFor(2, 2, [&](std::int64_t, int) {
    started.fetch_add(1);
    const auto deadline = std::chrono::steady_clock::now() + std::chrono::seconds(60);
    while (started.load() < 2) {
      if (std::chrono::steady_clock::now() > deadline) {
        timed_out = true;
        return;
      }
      std::this_thread::yield();
    }
  });
  EXPECT_FALSE(timed_out.load());
  const ParallelCounters c = GetParallelCounters();
  EXPECT_EQ(c.loops, 1);
  EXPECT_EQ(c.worker_chunks, 1);
  EXPECT_EQ(c.caller_chunks, 1);
}

// A loop started inside a chunk runs on that thread alone (slot 0), and still covers all its
// chunks in order.
TEST(ParallelTest, NestedLoopsRunInlineInOrder) {
  std::vector<std::vector<std::int64_t>> inner_order(8);
  std::atomic<int> bad{0};
  ParallelFor(8, 4, [&](std::int64_t outer, int) {
    const auto id = std::this_thread::get_id();
    ParallelFor(5, 4, [&](std::int64_t inner, int slot) {
      if (slot != 0 || std::this_thread::get_id() != id) bad.fetch_add(1);
      inner_order[static_cast<std::size_t>(outer)].push_back(inner);
    });
  });
  EXPECT_EQ(bad.load(), 0);
  for (const auto& order : inner_order) EXPECT_EQ(order, (std::vector<std::int64_t>{0, 1, 2, 3, 4}));
}

// Two program threads starting loops at once: one gets the team, the other runs its loop
// alone; both loops are complete.
TEST(ParallelTest, ConcurrentCallersBothComplete) {
  constexpr std::int64_t kChunks = 300;
  std::vector<std::atomic<int>> a(kChunks), b(kChunks);
  auto loop = [](std::vector<std::atomic<int>>& runs) {
    for (int rep = 0; rep < 50; ++rep)
      ParallelFor(kChunks, 4, [&](std::int64_t c, int) { runs[static_cast<std::size_t>(c)].fetch_add(1); });
  };
  std::thread other([&] { loop(b); });
  loop(a);
  other.join();
  for (std::int64_t c = 0; c < kChunks; ++c) {
    EXPECT_EQ(a[static_cast<std::size_t>(c)].load(), 50);
    EXPECT_EQ(b[static_cast<std::size_t>(c)].load(), 50);
  }
}

// The counters add up: each chunk of a shared loop is counted once, on a worker or the caller.
TEST(ParallelTest, CountersAccountForEveryChunk) {
  ResetParallelCounters();
  constexpr int kLoops = 200;
  for (int k = 0; k < kLoops; ++k) ParallelFor(6, 3, [](std::int64_t, int) {});
  const ParallelCounters c = GetParallelCounters();
  EXPECT_EQ(c.loops, kLoops);
  EXPECT_EQ(c.worker_chunks + c.caller_chunks + 6 * c.solo_loops, 6 * kLoops);
  EXPECT_LE(c.solo_loops, c.loops);
}

// The fall-back: when the caller keeps waiting for a worker's chunk (here the worker's chunk
// sleeps 3 ms while the caller's is instant, as when the scheduler has taken the worker off its
// core), the team soon runs loops on the caller alone, and the results stay complete.
TEST(ParallelTest, FallsBackToOneThreadWhenHandOffsKeepWaiting) {
  ResetParallelCounters();
  std::atomic<int> runs{0};
  int loops = 0;
  // Until the fall-back has been seen at work (a loaded test machine may need more windows).
  for (; loops < 400; ++loops) {
    if (loops >= 40) {
      const ParallelCounters now = GetParallelCounters();
      if (now.fallbacks >= 1 && now.solo_loops >= 1) break;
    }
    std::atomic<bool> worker_started{false};
    ParallelFor(2, 2, [&](std::int64_t chunk, int slot) {
      runs.fetch_add(1);
      if (slot != 0) {
        worker_started = true;
        std::this_thread::sleep_for(std::chrono::milliseconds(3));
      } else if (chunk == 0) {
        // Give a worker the chance to take chunk 1 (bounded: alone, the caller takes it).
        const auto until = std::chrono::steady_clock::now() + std::chrono::milliseconds(20);
        while (!worker_started.load() && std::chrono::steady_clock::now() < until) std::this_thread::yield();
      }
    });
  }
  const ParallelCounters c = GetParallelCounters();
  EXPECT_EQ(runs.load(), 2 * loops);
  EXPECT_GE(c.fallbacks, 1);
  EXPECT_GE(c.solo_loops, 1);
  EXPECT_GE(c.blocked_waits, 1);
  ResetParallelCounters();  // ends the fall-back for the tests after this one
}

// The speed fall-back: chunks that each take 3x as long while the other runs at the same
// time (two threads sharing one core's worth of time, as beside a second copy of the
// program), so a shared loop is slower than the caller alone although nobody waits long.
// After a solo period has measured the caller alone, the team falls back because of speed,
// and every chunk is still run exactly once per loop.
TEST(ParallelTest, FallsBackToOneThreadWhenSharingIsNoFaster) {
  ResetParallelCounters();
  std::atomic<int> running{0};
  std::atomic<std::int64_t> runs{0};
  auto spin_for = [](std::chrono::microseconds length) {
    const auto until = std::chrono::steady_clock::now() + length;
    while (std::chrono::steady_clock::now() < until) {
    }
  };
  int loops = 0;
  // About 0.15 s on a quiet machine (a 50 ms comparison, a 40 ms probe, a 50 ms comparison).
  // Bounded by 10 s, several re-probes (every 2 s of sharing): on a loaded machine a probe
  // during which the caller lost its core makes sharing look faster until the next one.
  const auto give_up = std::chrono::steady_clock::now() + std::chrono::seconds(10);
  for (; std::chrono::steady_clock::now() < give_up; ++loops) {
    if (GetParallelCounters().speed_fallbacks >= 1) break;
    ParallelFor(2, 2, [&](std::int64_t, int) {
      running.fetch_add(1);
      // 50 steps of 1 us alone or 3 us while the other chunk runs: two concurrent chunks end
      // together (so the caller hardly waits) and the loop takes 1.5x the caller alone.
      for (int step = 0; step < 50; ++step) spin_for(std::chrono::microseconds(running.load() > 1 ? 3 : 1));
      running.fetch_sub(1);
      runs.fetch_add(1);
    });
  }
  const ParallelCounters c = GetParallelCounters();
  EXPECT_EQ(runs.load(), 2 * loops);
  // The comparison needs a solo figure: from a probe, or (on a loaded machine, where the
  // waits trigger may fire first) from the solo period of a waits fall-back.
  EXPECT_GE(c.solo_probes + (c.fallbacks - c.speed_fallbacks), 1);
  EXPECT_GE(c.speed_fallbacks, 1) << c.loops << " loops, " << c.solo_loops << " alone, " << c.fallbacks
                                  << " fall-backs, " << c.blocked_waits << " blocking waits, " << c.solo_probes
                                  << " probes";
  EXPECT_GE(c.fallbacks, c.speed_fallbacks);
  ResetParallelCounters();
}

TEST(ParallelTest, ThreadCountsParseAutoAndBoundedIntegers) {
  int threads = 0;
  ASSERT_TRUE(ParseThreadCount("auto", "--threads", &threads).ok());
  EXPECT_EQ(threads, AutoParallelThreads());
  EXPECT_GE(threads, 1);
  ASSERT_TRUE(ParseThreadCount("1", "--threads", &threads).ok());
  EXPECT_EQ(threads, 1);
  ASSERT_TRUE(ParseThreadCount("64", "--threads", &threads).ok());
  EXPECT_EQ(threads, 64);
  for (const char* bad : {"0", "65", "-1", "2x", "", " 2", "two", "99999999999"}) {
    const Status s = ParseThreadCount(bad, "--threads", &threads);
    EXPECT_FALSE(s.ok()) << "'" << bad << "'";
    EXPECT_NE(s.message().find("--threads"), std::string::npos) << s.message();
  }
}

TEST(ParallelTest, ScopedCountsAreClampedDescribedAndRestored) {
  const int before = ParallelThreads();
  {
    const ScopedParallelThreads scope(0);
    EXPECT_EQ(ParallelThreads(), AutoParallelThreads());
    EXPECT_NE(DescribeParallelThreads().find("auto"), std::string::npos) << DescribeParallelThreads();
  }
  {
    const ScopedParallelThreads scope(-5);
    EXPECT_EQ(ParallelThreads(), 1);
  }
  {
    const ScopedParallelThreads scope(1000);
    EXPECT_EQ(ParallelThreads(), kMaxParallelThreads);
  }
  {
    const ScopedParallelThreads outer(3);
    EXPECT_EQ(ParallelThreads(), 3);
    EXPECT_NE(DescribeParallelThreads().find("3 threads (chosen)"), std::string::npos) << DescribeParallelThreads();
    {
      const ScopedParallelThreads inner(ScopedParallelThreads::kProcessDefault);
      EXPECT_EQ(ParallelThreads(), before) << "kProcessDefault: as if no scope were set";
    }
    EXPECT_EQ(ParallelThreads(), 3) << "the outer scope is back";
  }
  EXPECT_EQ(ParallelThreads(), before);
  EXPECT_GE(AvailableCpus(), 1);
}

// Issue 30: a count is the calling thread's own; there is no process-wide setting two callers
// could race on. Two threads with 1 and 3 threads at once each see theirs, throughout.
TEST(ParallelTest, AScopedCountIsTheCallingThreadsOwn) {
  const int process = ParallelThreads();
  std::atomic<bool> go{false};
  std::atomic<int> wrong{0};
  auto worker = [&](int count) {
    const ScopedParallelThreads scope(count);
    while (!go.load()) std::this_thread::yield();
    for (int k = 0; k < 2000; ++k) {
      if (ParallelThreads() != count) ++wrong;
      // A loop on the team gives the same sum for any count (and runs with this one).
      std::atomic<std::int64_t> sum{0};
      ParallelFor(16, [&](std::int64_t c, int) { sum += c; });
      if (sum.load() != 120) ++wrong;
    }
  };
  std::thread one(worker, 1), three(worker, 3);
  go = true;
  one.join();
  three.join();
  EXPECT_EQ(wrong.load(), 0);
  EXPECT_EQ(ParallelThreads(), process) << "nothing leaked into the process";
}

TEST(ParallelTest, ChunkCountGivesEachThreadSeveralChunksOfAtLeastTheMinimum) {
  EXPECT_EQ(ChunkCount(1000, 10, 1), 1);
  EXPECT_EQ(ChunkCount(5, 10, 4), 1);
  for (int threads : {2, 3, 4, 16}) {
    for (std::int64_t size : {11, 100, 12345, 1 << 22}) {
      const std::int64_t chunks = ChunkCount(size, 10, threads);
      EXPECT_GE(chunks, 1);
      EXPECT_LE(chunks, 8 * threads);
      EXPECT_GE(size / chunks, 10) << size << " items, " << threads << " threads";
    }
  }
}

}  // namespace
}  // namespace bpql
