// One gradient step of each agent at the paper's sizes: batch 256, 256x256 actor and critics,
// HalfCheetah-sized states (obs 17, act 6) with d = 9 (augmented state 17 + 54 = 71).
// Reports updates/s and GFLOP/s (2 FLOPs per multiply-add of the matrix products).
//
//   build/bpql_bench --benchmark_filter=DeepUpdate   (/1: one thread, /2: two threads)
#include <benchmark/benchmark.h>

#include <algorithm>
#include <memory>
#include <vector>

#include <Eigen/Dense>

#include "bpql/deep/agents/agent.hpp"
#include "bpql/deep/agents/registry.hpp"
#include "bpql/deep/agents/temporary_buffer.hpp"

namespace {

using namespace bpql::deep;

void DeepUpdate(benchmark::State& state, Algorithm algorithm) {
  ConfigureAllocator();
  AgentConfig c;
  c.threads = static_cast<int>(state.range(0));
  c.algorithm = algorithm;
  c.obs_dim = 17;
  c.act_dim = 6;
  c.delay = 9;
  c.replay_capacity = 10000;
  bpql::Rng rng(1);
  std::unique_ptr<Agent> agent;
  if (!MakeAgent(c, rng, &agent).ok()) {
    state.SkipWithError("agent");
    return;
  }
  // Fill the replay memory with random tuples.
  const int aug = 17 + 9 * 6;
  std::vector<float> s_bar(aug), s(17), a(6), s_bar2(aug), s2(17);
  for (int i = 0; i < 10000; ++i) {
    for (auto* v : {&s_bar, &s_bar2}) for (float& x : *v) x = static_cast<float>(rng.Normal());
    for (auto* v : {&s, &s2}) for (float& x : *v) x = static_cast<float>(rng.Normal());
    for (float& x : a) x = static_cast<float>(rng.Uniform(-1, 1));
    ExpandedTransition t{s_bar.data(), s.data(), a.data(), static_cast<float>(rng.Normal()), s_bar2.data(),
                         s2.data(), false};
    AgentStep step{s.data(), a.data(), t.reward, s2.data(), false, &t};
    agent->Observe(step);
  }
  for (int k = 0; k < 5; ++k) agent->Update(rng);
  for (auto _ : state) {
    UpdateStats u = agent->Update(rng);
    benchmark::DoNotOptimize(u.critic_loss);  // non-const: Google Benchmark 1.9 deprecates the const overload
  }
  const double flops = agent->FlopsPerUpdate();
  state.counters["updates/s"] = benchmark::Counter(static_cast<double>(state.iterations()), benchmark::Counter::kIsRate);
  state.counters["GFLOP/update"] = flops * 1e-9;
  state.counters["GFLOP/s"] =
      benchmark::Counter(flops * 1e-9 * static_cast<double>(state.iterations()), benchmark::Counter::kIsRate);
}

// Argument: threads for the matrix products (1 or 2).
BENCHMARK_CAPTURE(DeepUpdate, bpql, Algorithm::kBpql)->Arg(1)->Arg(2)->Unit(benchmark::kMillisecond)->UseRealTime();
BENCHMARK_CAPTURE(DeepUpdate, augmented_sac, Algorithm::kAugmentedSac)
    ->Arg(1)
    ->Arg(2)
    ->Unit(benchmark::kMillisecond)
    ->UseRealTime();

// Long delays (issue 16): one update of bpql, ad-sac and vdpo at d = 25 and 50 with the paper's
// networks (256x256, batch 256) on Pendulum-sized states (obs 3, act 1: augmented state 28 and
// 53 values) and HalfCheetah-sized ones (obs 17, act 6: 167 and 317). The replay memory is
// filled through a real temporary buffer (random observations, episodes of 200 steps), so that
// ad-sac's n-delayed states (n = d / 5: 5 and 10) are built from it as in training.
//
//   build/bpql_bench --benchmark_filter=DeepUpdateLongDelay   (arguments: delay, obs, act, threads)
void DeepUpdateLongDelay(benchmark::State& state, Algorithm algorithm) {
  ConfigureAllocator();
  AgentConfig c;
  c.algorithm = algorithm;
  c.delay = static_cast<int>(state.range(0));
  c.obs_dim = static_cast<int>(state.range(1));
  c.act_dim = static_cast<int>(state.range(2));
  c.threads = static_cast<int>(state.range(3));
  c.aux_delay = algorithm == Algorithm::kAdSac ? c.delay / 5 : 0;
  c.replay_capacity = 10000;
  bpql::Rng rng(1);
  std::unique_ptr<Agent> agent;
  if (!MakeAgent(c, rng, &agent).ok()) {
    state.SkipWithError("agent");
    return;
  }
  TemporaryBuffer buffer(c.obs_dim, c.act_dim, c.delay);
  std::vector<double> y(static_cast<std::size_t>(c.obs_dim));
  std::vector<float> a(static_cast<std::size_t>(c.act_dim)), observed(y.size()), noop(a.size(), 0.0f);
  auto fill = [&] {
    for (double& v : y) v = rng.Normal();
  };
  fill();
  buffer.Reset(y.data(), noop.data());
  for (int i = 0; agent->replay_size() < 10000; ++i) {
    for (float& x : a) x = static_cast<float>(rng.Uniform(-1, 1));
    std::copy(buffer.latest_state(), buffer.latest_state() + c.obs_dim, observed.begin());
    fill();
    const bool terminated = i % 200 == 199;
    const float reward = static_cast<float>(rng.Normal());
    const bool formed = buffer.Push(a.data(), y.data(), reward, terminated);
    std::vector<float> arrived(y.begin(), y.end());
    agent->Observe(AgentStep{observed.data(), a.data(), reward, arrived.data(), terminated,
                             formed ? &buffer.transition() : nullptr});
    if (terminated) {
      fill();
      buffer.Reset(y.data(), noop.data());
    }
  }
  for (int k = 0; k < 5; ++k) agent->Update(rng);
  for (auto _ : state) {
    UpdateStats u = agent->Update(rng);
    benchmark::DoNotOptimize(u.critic_loss);  // non-const: Google Benchmark 1.9 deprecates the const overload
  }
  const double flops = agent->FlopsPerUpdate();
  state.counters["updates/s"] = benchmark::Counter(static_cast<double>(state.iterations()), benchmark::Counter::kIsRate);
  state.counters["GFLOP/update"] = flops * 1e-9;
  state.counters["GFLOP/s"] =
      benchmark::Counter(flops * 1e-9 * static_cast<double>(state.iterations()), benchmark::Counter::kIsRate);
}

void LongDelayArgs(benchmark::internal::Benchmark* b) {
  for (int d : {25, 50}) {
    b->Args({d, 3, 1, 1});   // Pendulum
    b->Args({d, 17, 6, 1});  // HalfCheetah
  }
  b->Unit(benchmark::kMillisecond)->UseRealTime();
}
BENCHMARK_CAPTURE(DeepUpdateLongDelay, bpql, Algorithm::kBpql)->Apply(LongDelayArgs);
BENCHMARK_CAPTURE(DeepUpdateLongDelay, ad_sac, Algorithm::kAdSac)->Apply(LongDelayArgs);
BENCHMARK_CAPTURE(DeepUpdateLongDelay, vdpo, Algorithm::kVdpo)->Apply(LongDelayArgs);

// The single-precision FMA peak of one core as this machine delivers it now: twelve
// independent 512-bit FMA chains in registers, nothing loaded. The share of the peak that an
// update reaches is its GFLOP/s over this (times the threads), measured in the same run.
void FmaPeak(benchmark::State& state) {
#if defined(__AVX512F__)
  const long chunk = 1 << 20;
  for (auto _ : state) {
    __asm__ volatile(
        "vxorps %%zmm0, %%zmm0, %%zmm0\n"
        "mov %0, %%rcx\n"
        "1:\n"
        "vfmadd231ps %%zmm30, %%zmm31, %%zmm0\n vfmadd231ps %%zmm30, %%zmm31, %%zmm1\n"
        "vfmadd231ps %%zmm30, %%zmm31, %%zmm2\n vfmadd231ps %%zmm30, %%zmm31, %%zmm3\n"
        "vfmadd231ps %%zmm30, %%zmm31, %%zmm4\n vfmadd231ps %%zmm30, %%zmm31, %%zmm5\n"
        "vfmadd231ps %%zmm30, %%zmm31, %%zmm6\n vfmadd231ps %%zmm30, %%zmm31, %%zmm7\n"
        "vfmadd231ps %%zmm30, %%zmm31, %%zmm8\n vfmadd231ps %%zmm30, %%zmm31, %%zmm9\n"
        "vfmadd231ps %%zmm30, %%zmm31, %%zmm10\n vfmadd231ps %%zmm30, %%zmm31, %%zmm11\n"
        "dec %%rcx\n"
        "jnz 1b\n"
        :
        : "r"(chunk)
        : "rcx", "xmm0", "xmm1", "xmm2", "xmm3", "xmm4", "xmm5", "xmm6", "xmm7", "xmm8", "xmm9", "xmm10", "xmm11",
          "cc");
  }
  state.counters["GFLOP/s"] = benchmark::Counter(static_cast<double>(state.iterations()) * chunk * 12 * 32 * 1e-9,
                                                 benchmark::Counter::kIsRate);
#else
  state.SkipWithError("built without AVX-512");
#endif
}
BENCHMARK(FmaPeak)->Unit(benchmark::kMillisecond)->UseRealTime();

// Eigen's own float product, 256 x 256 x 256 on one thread: the reference the MLP's products
// are compared with in docs/benchmarks-deep.md.
void EigenGemm256(benchmark::State& state) {
  const Eigen::MatrixXf a = Eigen::MatrixXf::Random(256, 256), b = Eigen::MatrixXf::Random(256, 256);
  Eigen::MatrixXf c(256, 256);
  for (auto _ : state) {
    c.noalias() = a * b;
    benchmark::DoNotOptimize(c.data());
    benchmark::ClobberMemory();
  }
  state.counters["GFLOP/s"] = benchmark::Counter(2.0 * 256 * 256 * 256 * 1e-9 * static_cast<double>(state.iterations()),
                                                 benchmark::Counter::kIsRate);
}
BENCHMARK(EigenGemm256)->Unit(benchmark::kMicrosecond)->UseRealTime();

}  // namespace

