#include "bpql/deep/nn/parallel.hpp"

#include <atomic>

#include "bpql/support/parallel.hpp"

namespace bpql::deep {

namespace {

// True on a thread while it runs a part: nested parts (a twin critic's products) then run on
// that thread alone.
thread_local bool t_inside_part = false;

}  // namespace

int UsableThreads(int threads) { return t_inside_part || threads < 2 ? 1 : 2; }

void RunInTwoParts(int threads, PartFunction part) {
  // Chunk 0 is part 1 and chunk 1 is part 0: one thread alone runs part 1 first (the order
  // the callers rely on, see Mlp::Backward), and with two, whichever thread is running takes
  // the part the other has not started (bpql/support/parallel.hpp).
  auto run = [part](std::int64_t chunk, int) {
    const bool was_inside = t_inside_part;
    t_inside_part = true;
    part.call(part.object, chunk == 0 ? 1 : 0);
    t_inside_part = was_inside;
  };
  if (t_inside_part) {
    run(0, 0);
    run(1, 0);
    return;
  }
  ParallelFor(2, threads >= 2 ? 2 : 1, run);
}

void WaitUntilAtMost(const std::atomic<int>& value, int target) {
  // Brief spin (the other part publishes every few microseconds), then block: the thread
  // that will publish may be waiting for this very core.
  for (int i = 0; i < 256; ++i) {
    if (value.load(std::memory_order_acquire) <= target) return;
    CpuRelax();
  }
  for (int v = value.load(std::memory_order_acquire); v > target; v = value.load(std::memory_order_acquire))
    value.wait(v, std::memory_order_acquire);
}

}  // namespace bpql::deep
