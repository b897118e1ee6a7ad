#include "bpql/support/parallel.hpp"

#include <fmt/format.h>
#include <sched.h>

#include <Eigen/Core>

#include <algorithm>
#include <atomic>
#include <charconv>
#include <chrono>
#include <cstdlib>
#include <mutex>
#include <thread>

namespace bpql {

namespace {

using Clock = std::chrono::steady_clock;

inline void Relax() {
#if defined(__x86_64__) || defined(__i386__)
  __builtin_ia32_pause();
#endif
}

// A worker waits this long for the next loop before it blocks: the serial stretches between
// the loops of one solver iteration or one update are shorter, and a blocked worker costs a
// futex wake-up (tens of microseconds on a VM) at the next loop. BPQL_IDLE_SPIN_US overrides
// it (for the load harness; not a tuning knob users need).
Clock::duration IdleSpin() {
  static const Clock::duration spin = [] {
    long us = 300;
    if (const char* env = std::getenv("BPQL_IDLE_SPIN_US")) us = std::clamp(std::atol(env), 0L, 100000L);
    return std::chrono::duration_cast<Clock::duration>(std::chrono::microseconds(us));
  }();
  return spin;
}
// A caller waits for the workers' last chunks about as long as one of its own chunks took
// (within these bounds), then blocks. On an idle machine the last chunk ends within that
// time; if it belongs to a thread the scheduler has just taken off its core, blocking hands
// this core to that thread, where spinning would keep it out until the end of a time slice.
constexpr Clock::duration kMinWaitSpin = std::chrono::microseconds(5);
constexpr Clock::duration kMaxWaitSpin = std::chrono::microseconds(500);

// Polls ready() for up to `limit`; returns ready(). Every 32 polls it reads the clock and
// yields the core: on an idle core the yield returns at once, but where another runnable
// thread shares the core (this program's caller, another program) it runs instead of the spin.
template <typename Ready>
bool SpinFor(Clock::duration limit, Ready ready) {
  const auto start = Clock::now();
  for (;;) {
    for (int i = 0; i < 32; ++i) {
      if (ready()) return true;
      Relax();
    }
    if (Clock::now() - start > limit) return ready();
    std::this_thread::yield();
  }
}

// The claim word: which loop (a 19-bit id, so a stale worker can never claim in another
// loop), how many threads may take part, how many chunks it has, and the next unclaimed
// chunk. One compare-and-swap claims a chunk and proves the loop is still the one it read.
constexpr int kNextBits = 19, kChunksBits = 19, kThreadsBits = 7;
constexpr std::uint64_t kNextMask = (1ULL << kNextBits) - 1, kChunksMask = (1ULL << kChunksBits) - 1,
                        kThreadsMask = (1ULL << kThreadsBits) - 1;
constexpr std::int64_t kMaxChunks = static_cast<std::int64_t>(kChunksMask);
struct Claim {
  std::uint64_t loop, threads, chunks, next;
};
inline Claim Decode(std::uint64_t w) {
  return {w >> (kNextBits + kChunksBits + kThreadsBits), (w >> (kNextBits + kChunksBits)) & kThreadsMask,
          (w >> kNextBits) & kChunksMask, w & kNextMask};
}
inline std::uint64_t Encode(std::uint64_t loop, std::uint64_t threads, std::uint64_t chunks) {
  return (loop << (kNextBits + kChunksBits + kThreadsBits)) | (threads << (kNextBits + kChunksBits)) |
         (chunks << kNextBits);
}

// True on a thread while it runs a chunk: loops started from inside run on that thread.
thread_local bool t_in_chunk = false;
// The worker's slot on a worker thread (ParallelSlot), 0 elsewhere.
thread_local int t_slot = 0;

struct Counters {
  std::atomic<std::int64_t> loops{0}, solo_loops{0}, worker_chunks{0}, caller_chunks{0}, blocked_waits{0},
      fallbacks{0}, speed_fallbacks{0}, solo_probes{0};
};

class Team {
 public:
  // Runs the loop; false when the team is held by another caller (the loop is then not run).
  bool Run(std::int64_t chunks, int threads, ChunkFunction body) {
    bool expected = false;
    if (!busy_.compare_exchange_strong(expected, true, std::memory_order_acquire)) return false;
    EnsureWorkers(threads - 1);
    if (forget_.exchange(false, std::memory_order_acquire)) ForgetSpeeds();
    counters_.loops.fetch_add(1, std::memory_order_relaxed);
    const auto start = Clock::now();
    if (start.time_since_epoch().count() < solo_until_.load(std::memory_order_relaxed)) {
      counters_.solo_loops.fetch_add(1, std::memory_order_relaxed);
      RunAlone(chunks, body);
      solo_time_ += Clock::now() - start;
      ++solo_count_;
      busy_.store(false, std::memory_order_release);
      return true;
    }
    if (solo_count_ > 0) EndSoloPeriod();
    body_ = body;
    completed_.store(0, std::memory_order_relaxed);
    loop_id_ = (loop_id_ + 1) & ((1ULL << (64 - kNextBits - kChunksBits - kThreadsBits)) - 1);
    claim_.store(Encode(loop_id_, static_cast<std::uint64_t>(threads), static_cast<std::uint64_t>(chunks)),
                 std::memory_order_release);
    generation_.fetch_add(1, std::memory_order_seq_cst);
    if (sleepers_.load(std::memory_order_seq_cst) > 0) generation_.notify_all();

    const std::int64_t mine = TakeChunks(0);
    counters_.caller_chunks.fetch_add(mine, std::memory_order_relaxed);
    const auto own_done = Clock::now();
    const auto total = static_cast<std::uint32_t>(chunks);
    auto all_done = [&] { return completed_.load(std::memory_order_acquire) == total; };
    const Clock::duration own_chunk = mine > 0 ? (own_done - start) / mine : kMinWaitSpin;
    if (!SpinFor(std::clamp(own_chunk, kMinWaitSpin, kMaxWaitSpin), all_done)) {
      counters_.blocked_waits.fetch_add(1, std::memory_order_relaxed);
      caller_sleeping_.store(true, std::memory_order_seq_cst);
      for (std::uint32_t c = completed_.load(std::memory_order_seq_cst); c != total;
           c = completed_.load(std::memory_order_seq_cst))
        completed_.wait(c, std::memory_order_seq_cst);
      caller_sleeping_.store(false, std::memory_order_relaxed);
    }
    const auto end = Clock::now();
    Account(end - start, end - own_done, end);
    busy_.store(false, std::memory_order_release);
    return true;
  }

  const Counters& counters() const { return counters_; }
  Counters& counters() { return counters_; }
  // Ends a fall-back and forgets the measured speeds; the caller state is reset by the next
  // caller, which holds the team (so the reset needs no lock).
  void EndFallback() {
    solo_until_.store(0);
    forget_.store(true, std::memory_order_release);
  }

 private:
  static void RunAlone(std::int64_t chunks, ChunkFunction body) {
    t_in_chunk = true;
    for (std::int64_t c = 0; c < chunks; ++c) body.call(body.object, c, 0);
    t_in_chunk = false;
  }

  // Claims and runs chunks as `slot` until none is left in the current loop; returns how many.
  std::int64_t TakeChunks(int slot) {
    std::int64_t ran = 0;
    const bool was_in_chunk = t_in_chunk;
    t_in_chunk = true;
    std::uint64_t w = claim_.load(std::memory_order_acquire);
    for (;;) {
      const Claim c = Decode(w);
      if (static_cast<std::uint64_t>(slot) >= c.threads || c.next >= c.chunks) break;
      if (!claim_.compare_exchange_weak(w, w + 1, std::memory_order_acq_rel, std::memory_order_acquire)) continue;
      // The claim succeeded, so this loop is still running and body_ is its body.
      body_.call(body_.object, static_cast<std::int64_t>(c.next), slot);
      ++ran;
      // Counted before the chunk is reported done, so the caller's counters are complete.
      if (slot != 0) counters_.worker_chunks.fetch_add(1, std::memory_order_relaxed);
      const std::uint32_t done = completed_.fetch_add(1, std::memory_order_seq_cst) + 1;
      if (done == c.chunks && caller_sleeping_.load(std::memory_order_seq_cst)) completed_.notify_one();
      w = claim_.load(std::memory_order_acquire);
    }
    t_in_chunk = was_in_chunk;
    return ran;
  }

  // `seen`: the generation when the worker was created, so that it joins the loop that
  // created it even when the thread starts after that loop was published.
  void WorkerLoop(int slot, std::uint32_t seen) {
    t_slot = slot;
    for (;;) {
      auto fresh = [&] { return generation_.load(std::memory_order_acquire) != seen; };
      if (!SpinFor(IdleSpin(), fresh)) {
        sleepers_.fetch_add(1, std::memory_order_seq_cst);
        while (generation_.load(std::memory_order_seq_cst) == seen) generation_.wait(seen, std::memory_order_seq_cst);
        sleepers_.fetch_sub(1, std::memory_order_relaxed);
      }
      seen = generation_.load(std::memory_order_acquire);
      TakeChunks(slot);
    }
  }

  void EnsureWorkers(int count) {
    if (workers_.load(std::memory_order_acquire) >= count) return;
    std::lock_guard<std::mutex> lock(grow_);
    for (int slot = workers_.load() + 1; slot <= count; ++slot) {
      // Detached and never stopped: they block on a futex when idle, and the process may exit
      // at any moment without joining them (the team itself is never destroyed).
      const std::uint32_t now = generation_.load(std::memory_order_acquire);
      std::thread([this, slot, now] { WorkerLoop(slot, now); }).detach();
      workers_.store(slot, std::memory_order_release);
    }
  }

  // The fall-back has two triggers, both checked at the end of a window of loops.
  // 1. Hand-offs that keep waiting: the caller spent more than a quarter of the window waiting
  //    for workers' chunks (the machine has more runnable threads than cores).
  // 2. Measured speed: the loops of the last kCompareTime of shared running took, per loop,
  //    more than kKeepShared times what they took on the caller alone in the last solo
  //    period. This catches the case the waits miss: two programs, each with a team, on two
  //    cores (every thread gets half a core, the caller seldom waits for long, and the
  //    second thread only adds hand-offs and spinning). The solo figure is refreshed by a
  //    short solo probe every kReprobe of shared running. Per-loop times mix loops of
  //    different sizes, which is why both sides are averaged over tens of milliseconds.
  // A fall-back runs alone for the back-off, twice as long after each further fall-back
  // (halving when sharing pays again), then shares again.
  void Account(Clock::duration job, Clock::duration wait, Clock::time_point now) {
    window_job_ += job;
    window_wait_ += wait;
    compare_job_ += job;
    ++compare_loops_;
    since_probe_ += job;
    if (++window_loops_ < kWindowLoops && window_job_ < kWindowTime) return;
    const bool waits = window_wait_ * 4 > window_job_;
    window_loops_ = 0;
    window_job_ = window_wait_ = Clock::duration::zero();
    if (waits) {
      FallBack(now, backoff_);
      return;
    }
    if (compare_job_ < kCompareTime) return;
    const Clock::duration shared_per_loop = compare_job_ / compare_loops_;
    compare_job_ = Clock::duration::zero();
    compare_loops_ = 0;
    if (solo_per_loop_ == Clock::duration::zero() || since_probe_ >= kReprobe) {
      // No solo figure yet, or an old one: measure the caller alone for a moment.
      since_probe_ = Clock::duration::zero();
      counters_.solo_probes.fetch_add(1, std::memory_order_relaxed);
      solo_until_.store((now + kProbe).time_since_epoch().count(), std::memory_order_relaxed);
      return;
    }
    if (shared_per_loop > solo_per_loop_ * kKeepShared) {
      counters_.speed_fallbacks.fetch_add(1, std::memory_order_relaxed);
      FallBack(now, std::max(backoff_, kProbe));
    } else {
      backoff_ = std::max(backoff_ / 2, kMinBackoff);
    }
  }

  void FallBack(Clock::time_point now, Clock::duration length) {
    solo_until_.store((now + length).time_since_epoch().count(), std::memory_order_relaxed);
    backoff_ = std::min(length * 2, kMaxBackoff);
    counters_.fallbacks.fetch_add(1, std::memory_order_relaxed);
    compare_job_ = Clock::duration::zero();
    compare_loops_ = 0;
  }

  void ForgetSpeeds() {
    window_loops_ = 0;
    compare_loops_ = solo_count_ = 0;
    window_job_ = window_wait_ = compare_job_ = since_probe_ = solo_time_ = solo_per_loop_ = Clock::duration::zero();
    backoff_ = kMinBackoff;
  }

  // The first shared loop after a solo period: its loops' mean time is the solo figure.
  void EndSoloPeriod() {
    if (solo_time_ >= kProbe / 2) solo_per_loop_ = solo_time_ / solo_count_;
    solo_time_ = Clock::duration::zero();
    solo_count_ = 0;
  }

  static constexpr int kWindowLoops = 32;
  static constexpr Clock::duration kWindowTime = std::chrono::milliseconds(20);
  static constexpr Clock::duration kMinBackoff = std::chrono::milliseconds(5);
  static constexpr Clock::duration kMaxBackoff = std::chrono::milliseconds(640);
  static constexpr Clock::duration kCompareTime = std::chrono::milliseconds(50);
  static constexpr Clock::duration kProbe = std::chrono::milliseconds(40);
  static constexpr Clock::duration kReprobe = std::chrono::seconds(2);
  static constexpr int kKeepSharedPercent = 95;
  static constexpr double kKeepShared = kKeepSharedPercent / 100.0;

  std::atomic<bool> busy_{false};
  std::atomic<std::uint64_t> claim_{0};
  std::atomic<std::uint32_t> generation_{0}, completed_{0};
  std::atomic<int> sleepers_{0}, workers_{0};
  std::atomic<bool> caller_sleeping_{false};
  std::atomic<bool> forget_{false};
  ChunkFunction body_{nullptr, nullptr};
  std::uint64_t loop_id_ = 0;
  std::mutex grow_;
  Counters counters_;
  // Caller-only state (guarded by busy_).
  int window_loops_ = 0;
  Clock::duration window_job_{}, window_wait_{};
  std::atomic<Clock::rep> solo_until_{0};  // loops run alone until this time (a fall-back)
  Clock::duration backoff_ = kMinBackoff;
  Clock::duration compare_job_{}, since_probe_{}, solo_time_{}, solo_per_loop_{};
  std::int64_t compare_loops_ = 0, solo_count_ = 0;
};

Team& TheTeam() {
  static Team* team = new Team;  // never destroyed: see EnsureWorkers
  return *team;
}

// The process default and where it came from, decided once.
std::atomic<int> g_threads{0};  // 0: not decided yet
std::atomic<int> g_source{0};   // 0 auto, 1 OMP_NUM_THREADS
// A request's own count on this thread (ScopedParallelThreads): 0 none; its source 0 auto, 2 chosen.
thread_local int t_request_threads = 0;
thread_local int t_request_source = 0;

// OMP_NUM_THREADS in OpenMP's form: a count, or a comma-separated list whose first entry is
// the outer level. 0 when unset or empty, -1 when malformed.
int EnvironmentThreads() {
  const char* env = std::getenv("OMP_NUM_THREADS");
  if (env == nullptr || *env == '\0') return 0;
  const std::string_view text(env);
  int value = 0;
  const auto [end, ec] = std::from_chars(text.data(), text.data() + text.size(), value);
  if (ec == std::errc() && (end == text.data() + text.size() || *end == ',') && value >= 1) return value;
  return -1;
}

int InitialThreads(int* source) {
  // This runtime is the only parallelism: Eigen, where it was compiled with OpenMP, would
  // otherwise start OpenMP teams inside our chunks for its products of 50 x 50 and up.
  Eigen::setNbThreads(1);
  if (const int value = EnvironmentThreads(); value >= 1) {
    *source = 1;
    return std::min(value, kMaxParallelThreads);
  }
  *source = 0;
  return AutoParallelThreads();
}

}  // namespace

int AvailableCpus() {
  cpu_set_t set;
  CPU_ZERO(&set);
  if (sched_getaffinity(0, sizeof(set), &set) == 0) return std::max(1, CPU_COUNT(&set));
  return std::max(1u, std::thread::hardware_concurrency());
}

int AutoParallelThreads() { return std::clamp(AvailableCpus(), 1, kMaxParallelThreads); }

Status CheckThreadsEnvironment() {
  if (EnvironmentThreads() >= 0) return Status::Ok();
  return Status::InvalidArgument(fmt::format(
      "OMP_NUM_THREADS: {:?} is not a thread count >= 1 (OpenMP's form: N or N,M); unset it or give --threads",
      std::string_view(std::getenv("OMP_NUM_THREADS"))));
}

Status ParseThreadCount(std::string_view text, std::string_view what, int* threads) {
  if (text == "auto") {
    *threads = AutoParallelThreads();
    return Status::Ok();
  }
  int value = 0;
  const auto [end, ec] = std::from_chars(text.data(), text.data() + text.size(), value);
  if (ec != std::errc() || end != text.data() + text.size() || value < 1 || value > kMaxParallelThreads)
    return Status::InvalidArgument(
        fmt::format("{} must be 'auto' or a whole number from 1 to {}, not '{}'", what, kMaxParallelThreads, text));
  *threads = value;
  return Status::Ok();
}

int ParallelSlot() { return t_slot; }

int ParallelThreads() {
  if (t_request_threads > 0) return t_request_threads;
  int threads = g_threads.load(std::memory_order_relaxed);
  if (threads == 0) {
    int source = 0;
    threads = InitialThreads(&source);
    int expected = 0;
    if (g_threads.compare_exchange_strong(expected, threads)) {
      g_source.store(source);
    } else {
      threads = expected;
    }
  }
  return threads;
}

ScopedParallelThreads::ScopedParallelThreads(int threads)
    : saved_threads_(t_request_threads), saved_source_(t_request_source) {
  if (threads == kProcessDefault) {
    t_request_threads = 0;
    return;
  }
  ParallelThreads();  // the process default decided first (and Eigen's own threads kept off)
  t_request_threads = threads == 0 ? AutoParallelThreads() : std::clamp(threads, 1, kMaxParallelThreads);
  t_request_source = threads == 0 ? 0 : 2;
}

ScopedParallelThreads::~ScopedParallelThreads() {
  t_request_threads = saved_threads_;
  t_request_source = saved_source_;
}

std::string DescribeParallelThreads() {
  const int threads = ParallelThreads();
  static constexpr const char* kSources[] = {"auto: the CPUs this process may use", "OMP_NUM_THREADS", "chosen"};
  const int source = t_request_threads > 0 ? t_request_source : g_source.load();
  return fmt::format("{} thread{} ({})", threads, threads == 1 ? "" : "s", kSources[source]);
}

void RunChunks(std::int64_t chunks, int threads, ChunkFunction body) {
  if (chunks <= 0) return;
  threads = std::min(threads, kMaxParallelThreads);
  if (threads > 1 && chunks > 1 && !t_in_chunk && chunks <= kMaxChunks &&
      TheTeam().Run(chunks, static_cast<int>(std::min<std::int64_t>(threads, chunks)), body))
    return;
  // One thread: the same chunks in order, so results do not depend on the way taken.
  const bool was_in_chunk = t_in_chunk;
  t_in_chunk = true;
  for (std::int64_t c = 0; c < chunks; ++c) body.call(body.object, c, 0);
  t_in_chunk = was_in_chunk;
}

std::int64_t ChunkCount(std::int64_t size, std::int64_t min_chunk, int threads, int per_thread) {
  if (threads <= 1 || size <= min_chunk) return 1;
  const std::int64_t by_size = size / min_chunk;  // so that every chunk has min_chunk items
  return std::clamp<std::int64_t>(std::min<std::int64_t>(by_size, std::int64_t{threads} * per_thread), 1, kMaxChunks);
}

ParallelCounters GetParallelCounters() {
  const Counters& c = TheTeam().counters();
  ParallelCounters out;
  out.loops = c.loops.load();
  out.solo_loops = c.solo_loops.load();
  out.worker_chunks = c.worker_chunks.load();
  out.caller_chunks = c.caller_chunks.load();
  out.blocked_waits = c.blocked_waits.load();
  out.fallbacks = c.fallbacks.load();
  out.speed_fallbacks = c.speed_fallbacks.load();
  out.solo_probes = c.solo_probes.load();
  return out;
}

void ResetParallelCounters() {
  Counters& c = TheTeam().counters();
  for (auto* a : {&c.loops, &c.solo_loops, &c.worker_chunks, &c.caller_chunks, &c.blocked_waits, &c.fallbacks, &c.speed_fallbacks, &c.solo_probes})
    a->store(0);
  TheTeam().EndFallback();
}

}  // namespace bpql
