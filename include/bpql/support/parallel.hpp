// The library's one parallel runtime: a team of persistent worker threads that share the
// chunks of a loop with the calling thread, built to keep its speed on a machine that is not
// idle (issue 11).
//
// Why not OpenMP: its static splits and its end-of-loop barrier make every thread wait for
// the slowest, and on a loaded machine the slowest is the one the scheduler has just taken
// off its core; its default barrier spins for about a millisecond, keeping that core from the
// very thread it waits for. Here
//   - chunks are claimed one at a time from a shared counter, so a running thread takes over
//     the chunks of a descheduled one, and the caller never waits for a chunk nobody started;
//   - every wait spins briefly (a few microseconds, the cost of a wake-up) and then blocks,
//     handing the core to whichever thread it waits for;
//   - when hand-offs keep waiting anyway (more runnable threads than cores), the team falls
//     back to running loops on the calling thread alone for a while, then tries again.
// A loop's result never depends on which thread ran which chunk; reductions that must be
// reproducible keep one partial per chunk and add them in chunk order, so that they give the
// same bits for every thread count.
#pragma once

#include <cstdint>
#include <string>
#include <string_view>
#include <type_traits>

#include "bpql/support/status.hpp"

namespace bpql {

/// The most threads a team may have (caller included).
inline constexpr int kMaxParallelThreads = 64;

/// CPUs this process may run on (its affinity mask), at least 1.
int AvailableCpus();

/// What `auto` means for the exact engine's loops: the available CPUs, at most
/// kMaxParallelThreads. Measured by bench/load_harness.sh: with the mechanisms above two
/// threads are never slower than one on the loads it tries, so every core is used.
int AutoParallelThreads();

/// Parses a thread count as the CLI takes it: "auto" (gives AutoParallelThreads()) or an
/// integer in [1, kMaxParallelThreads]. `what` names the option in the error message.
Status ParseThreadCount(std::string_view text, std::string_view what, int* threads);

/// Threads the exact engine's loops use on the calling thread: the count of the innermost
/// ScopedParallelThreads alive on it (a request's own), else the process default,
/// OMP_NUM_THREADS when it is set to a valid count (honoured as with OpenMP, which the engine
/// used before), AutoParallelThreads() otherwise.
int ParallelThreads();
/// Checks OMP_NUM_THREADS as the CLI's --threads is checked, for the commands whose thread
/// count it sets: unset or empty passes; otherwise OpenMP's form, a count >= 1 or a list of
/// counts whose first is the outer level ("4" or "4,1"); "0", "-1", "abc" are InvalidArgument
/// naming the variable, rather than quietly meaning "auto".
Status CheckThreadsEnvironment();
/// The calling thread's slot in the runtime's team: k on its k-th worker (1, 2, ...), 0 on
/// every other thread (the callers). For per-slot workspaces that a caller sets up before the
/// workers need them.
int ParallelSlot();
/// A thread count for one request, on the calling thread while the object lives: loops the
/// thread runs use `threads` (0: AutoParallelThreads(), reported as auto; other counts clamped
/// to [1, kMaxParallelThreads]; kProcessDefault: the process default, as if none were set).
/// There is no process-wide setting to race on: two threads verifying at once with 1 and 2
/// threads each get their own count, and their results are the bits of one thread alone
/// (every loop is reproducible for any count). Nest as scopes nest; not across threads.
class ScopedParallelThreads {
 public:
  static constexpr int kProcessDefault = -1;
  explicit ScopedParallelThreads(int threads);
  ~ScopedParallelThreads();
  ScopedParallelThreads(const ScopedParallelThreads&) = delete;
  ScopedParallelThreads& operator=(const ScopedParallelThreads&) = delete;

 private:
  int saved_threads_, saved_source_;
};

/// A non-owning, non-allocating reference to a callable `f(chunk, slot)`.
struct ChunkFunction {
  void* object;
  void (*call)(void* object, std::int64_t chunk, int slot);
};

/// Runs body(chunk, slot) for every chunk in [0, chunks) on up to `threads` threads and
/// returns when all are done. `slot` is in [0, threads): 0 is the calling thread, and no two
/// chunks run at once with the same slot, so per-slot scratch needs no lock. A single thread
/// (threads <= 1, one chunk, a call from inside a chunk, or while another thread of the
/// program holds the team) runs the chunks in order on the caller with slot 0. Allocation-free
/// once the team's workers exist. Requires chunks < 2^20.
void RunChunks(std::int64_t chunks, int threads, ChunkFunction body);

/// RunChunks for any callable `f(std::int64_t chunk, int slot)`.
template <typename F>
void ParallelFor(std::int64_t chunks, int threads, F&& f) {
  using Fn = std::remove_reference_t<F>;
  RunChunks(chunks, threads,
            ChunkFunction{const_cast<void*>(static_cast<const void*>(&f)),
                          [](void* o, std::int64_t c, int s) { (*static_cast<Fn*>(o))(c, s); }});
}
/// ParallelFor with ParallelThreads() threads.
template <typename F>
void ParallelFor(std::int64_t chunks, F&& f) {
  ParallelFor(chunks, ParallelThreads(), f);
}

/// Chunks of at least `min_chunk` items for `size` items, about `per_thread` per thread (so a
/// running thread can take over a descheduled one's share); 1 when one thread would do.
std::int64_t ChunkCount(std::int64_t size, std::int64_t min_chunk, int threads, int per_thread = 8);

/// What the team has done since the process started (or the last ResetParallelCounters):
/// for tests and the load harness, never for decisions outside the runtime.
struct ParallelCounters {
  std::int64_t loops = 0;          // loops handed to the team (more than one thread allowed)
  std::int64_t solo_loops = 0;     // of these, run on the caller alone during a fall-back
  std::int64_t worker_chunks = 0;  // chunks run by workers
  std::int64_t caller_chunks = 0;  // chunks run by callers of shared loops
  std::int64_t blocked_waits = 0;  // times a caller blocked for a worker's chunk
  std::int64_t fallbacks = 0;      // times the team fell back to one thread
  std::int64_t speed_fallbacks = 0;  // of these, because sharing measured no faster than alone
  std::int64_t solo_probes = 0;    // short solo runs that measure the caller alone
};
ParallelCounters GetParallelCounters();
/// Zeroes the counters, ends a fall-back in progress and forgets the measured speeds (for
/// tests: the next loop is shared, and the speed fall-back starts from a probe).
void ResetParallelCounters();

/// One-line description of the calling thread's setting for reports, e.g. "2 threads (auto)",
/// "1 thread (OMP_NUM_THREADS)", "3 threads (chosen)".
std::string DescribeParallelThreads();

}  // namespace bpql
