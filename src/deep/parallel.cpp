#include "bpql/deep/parallel.hpp"

#include <atomic>
#include <Eigen/Core>
#include <thread>

namespace bpql::deep {

namespace {

// True on a thread while it runs a part: nested parts (a twin critic's products) then run
// on that thread alone, which also keeps the worker from being asked to wait for itself.
thread_local bool t_inside_part = false;

// A worker that spins briefly for new work (products come back to back within an update),
// then sleeps on the atomic until notified.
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
    for (int spin = 0; spin < 20000; ++spin)
      if (done_.load(std::memory_order_acquire)) return;
    while (!done_.load(std::memory_order_acquire)) done_.wait(false, std::memory_order_acquire);
  }

 private:
  void Loop() {
    unsigned seen = 0;
    for (;;) {
      unsigned now = generation_.load(std::memory_order_acquire);
      for (int spin = 0; now == seen && spin < 20000; ++spin) now = generation_.load(std::memory_order_acquire);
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
