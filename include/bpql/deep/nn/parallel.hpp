// Two-way parallelism for the matrix products of the MLP: each product (and each twin critic)
// is cut in two parts, run on the library's parallel runtime (bpql/support/parallel.hpp): a worker
// takes one part while the calling thread does the other, and whichever thread is running
// takes a part the other has not started, so a descheduled worker never stalls an update.
//
// There is no process-wide setting: each caller passes the thread count it was configured
// with (an agent's AgentConfig::threads, handed to its networks, optimisers and replay memory).
// Results are deterministic for a given count, but may differ in the last bits between counts
// (the halves are blocked differently from the whole product).
#pragma once

#include <atomic>

namespace bpql::deep {

/// One polite iteration of a spin-wait (x86 `pause`: lets the core's other work and the
/// memory system breathe); a no-op elsewhere.
inline void CpuRelax() {
#if defined(__x86_64__) || defined(__i386__)
  __builtin_ia32_pause();
#endif
}

/// The threads a product may use now when its owner was given `threads`: 2 when `threads` is
/// 2 or more and the calling thread is not already running a part (nested parts, such as the
/// products of a twin critic, run on that thread alone), else 1. A caller that splits work
/// decides it with this before the parts start.
int UsableThreads(int threads);

/// A non-owning, non-allocating reference to a callable taking the part index.
struct PartFunction {
  void* object;
  void (*call)(void*, int);
};

/// Runs part(0) and part(1), on two threads when UsableThreads(threads) is 2, and returns when
/// both are done. On one thread part(1) runs first, so part(0) may wait for progress made by
/// part(1) (with WaitUntilAtMost), never the reverse.
void RunInTwoParts(int threads, PartFunction part);

/// Waits until value <= target: a short spin, then a blocking wait. The thread that lowers
/// `value` must call value.notify_all() after each store.
void WaitUntilAtMost(const std::atomic<int>& value, int target);

/// Convenience overload for any callable `f(int)`; allocation-free.
template <typename F>
void RunInTwoParts(int threads, F& f) {
  RunInTwoParts(threads, PartFunction{&f, [](void* o, int i) { (*static_cast<F*>(o))(i); }});
}

}  // namespace bpql::deep
