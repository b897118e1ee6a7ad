// One gradient step of each agent at the paper's sizes: batch 256, 256x256 actor and critics,
// HalfCheetah-sized states (obs 17, act 6) with d = 9 (augmented state 17 + 54 = 71).
// Reports updates/s and GFLOP/s (2 FLOPs per multiply-add of the matrix products).
//
//   build/bpql_bench --benchmark_filter=DeepUpdate   (/1: one thread, /2: two threads)
#include <benchmark/benchmark.h>

#include <memory>
#include <vector>

#include "bpql/deep/agent.hpp"
#include "bpql/deep/parallel.hpp"

namespace {

using namespace bpql::deep;

void DeepUpdate(benchmark::State& state, Algorithm algorithm) {
  ConfigureAllocator();
  SetMlpThreads(static_cast<int>(state.range(0)));
  AgentConfig c;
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
    const UpdateStats u = agent->Update(rng);
    benchmark::DoNotOptimize(u.critic_loss);
  }
  const double flops = agent->FlopsPerUpdate();
  state.counters["updates/s"] = benchmark::Counter(static_cast<double>(state.iterations()), benchmark::Counter::kIsRate);
  state.counters["GFLOP/update"] = flops * 1e-9;
  state.counters["GFLOP/s"] =
      benchmark::Counter(flops * 1e-9 * static_cast<double>(state.iterations()), benchmark::Counter::kIsRate);
  SetMlpThreads(1);
}

// Argument: threads for the matrix products (1 or 2).
BENCHMARK_CAPTURE(DeepUpdate, bpql, Algorithm::kBpql)->Arg(1)->Arg(2)->Unit(benchmark::kMillisecond)->UseRealTime();
BENCHMARK_CAPTURE(DeepUpdate, augmented_sac, Algorithm::kAugmentedSac)
    ->Arg(1)
    ->Arg(2)
    ->Unit(benchmark::kMillisecond)
    ->UseRealTime();

}  // namespace

