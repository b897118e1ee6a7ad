#include "bpql/deep/parallel.hpp"

#include <atomic>
#include <chrono>
#include <Eigen/Core>
#include <thread>

namespace bpql::deep {

namespace {

// True on a thread while it runs a part: nested parts (a twin critic's products) then run
// on that thread alone, which also keeps the worker from being asked to wait for itself.
thread_local bool t_inside_part = false;

// Spins on `ready` for up to kSpin (checking the clock every 64 polls), then returns whether
// it became true. An update's serial stretches (sampling, noise, the squashed-Gaussian
// passes) last up to a few hundred microseconds: a thread that slept through one pays a
// futex wake-up, tens of microseconds on this VM, every time.
constexpr auto kSpin = std::chrono::microseconds(300);
template <typename Ready>
bool SpinUntil(Ready ready) {
  const auto start = std::chrono::steady_clock::now();
  for (;;) {
    for (int i = 0; i < 64; ++i) {
      if (ready()) return true;
      CpuRelax();
    }
    if (std::chrono::steady_clock::now() - start > kSpin) return ready();
  }
}

// A worker that spins for new work (products come back to back within an update), then
// sleeps on the atomic until notified.
class Worker {
 public:
  Worker() : thread_([this] { Loop(); }) {}
  ~Worker() {
    stop_.store(true);
    generation_.fetch_add(1);
    generation_.notify_one();
    thread_.join();
  }
  void Run(PartFunction part) {
    job_ = part;
    done_.store(false, std::memory_order_relaxed);
    generation_.fetch_add(1, std::memory_order_release);
    generation_.notify_one();
    t_inside_part = true;
    part.call(part.object, 1);
    t_inside_part = false;
    // Spin briefly (the halves take about the same time), then sleep: on a loaded machine the
    // worker may be descheduled, and spinning would only take its core away.
    if (SpinUntil([this] { return done_.load(std::memory_order_acquire); })) return;
    while (!done_.load(std::memory_order_acquire)) done_.wait(false, std::memory_order_acquire);
  }

 private:
  void Loop() {
    unsigned seen = 0;
    for (;;) {
      SpinUntil([this, seen] { return generation_.load(std::memory_order_acquire) != seen; });
      const unsigned now = generation_.load(std::memory_order_acquire);
      if (now == seen) {
        generation_.wait(seen, std::memory_order_acquire);
        continue;
      }
      seen = now;
      if (stop_.load()) return;
      t_inside_part = true;  // the worker only ever runs parts
      job_.call(job_.object, 0);
      done_.store(true, std::memory_order_release);
      done_.notify_one();
    }
  }

  std::atomic<unsigned> generation_{0};
  std::atomic<bool> done_{true}, stop_{false};
  PartFunction job_{nullptr, nullptr};
  std::thread thread_;
};

int g_threads = 1;

Worker& TheWorker() {
  static Worker worker;
  return worker;
}

}  // namespace

void SetMlpThreads(int threads) {
  // Our split is the only parallelism: when the library is compiled with OpenMP, Eigen would
  // otherwise parallelise each product on its own as well.
  Eigen::setNbThreads(1);
  g_threads = threads >= 2 ? 2 : 1;
  if (g_threads == 2) TheWorker();
}

int MlpThreads() { return t_inside_part ? 1 : g_threads; }

void RunInTwoParts(PartFunction part) {
  if (g_threads == 2 && !t_inside_part) {
    TheWorker().Run(part);
  } else {
    part.call(part.object, 0);
    part.call(part.object, 1);
  }
}

}  // namespace bpql::deep
