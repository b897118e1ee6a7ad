// Augmented operators: matrix-free against the explicit sparse matrices (the baseline kept
// beside each), over a grid of (n, m, d, branching). Items are augmented states processed.
//   build/bpql_bench --benchmark_filter=Operator
#include <benchmark/benchmark.h>

#include <map>
#include <memory>
#include <tuple>

#include "bpql/operators/matrix_free.hpp"
#include "bpql/delay/policy.hpp"

namespace {

using namespace bpql;

struct Problem {
  FiniteMdp mdp;
  AugmentedSpace space;
  RowMatrix policy;
  std::unique_ptr<AugmentedOperators> ops;
  SparseRowMatrix chain, belief_sparse;  // explicit baselines
  Eigen::VectorXd x, v;
};

Problem& GetProblem(const benchmark::State& state, bool explicit_matrices) {
  const int n = static_cast<int>(state.range(0)), m = static_cast<int>(state.range(1));
  const int d = static_cast<int>(state.range(2)), b = static_cast<int>(state.range(3));
  static std::map<std::tuple<int, int, int, int, bool>, std::unique_ptr<Problem>> cache;
  auto& slot = cache[{n, m, d, b, explicit_matrices}];
  if (!slot) {
    slot = std::make_unique<Problem>();
    Problem& p = *slot;
    if (!MakeGarnet(n, m, b, 1, 0.9, &p.mdp).ok() || !AugmentedSpace::Create(n, m, d, &p.space).ok()) std::abort();
    p.policy = SoftmaxPolicy(p.space, 2, 1.0);
    p.ops = std::make_unique<AugmentedOperators>(p.mdp, p.space, p.policy);
    if (explicit_matrices) {
      p.chain = AugmentedChain(p.mdp, p.space, p.policy);
      p.belief_sparse = BeliefMatrix(p.mdp, p.space).sparseView();
    }
    p.x = Eigen::VectorXd::Random(p.space.size());
    p.v = Eigen::VectorXd::Random(n);
  }
  return *slot;
}

void Report(benchmark::State& state, const Problem& p, double bytes_per_item) {
  const double items = static_cast<double>(state.iterations()) * static_cast<double>(p.space.size());
  state.SetItemsProcessed(static_cast<int64_t>(items));
  state.SetBytesProcessed(static_cast<int64_t>(items * bytes_per_item));
  state.counters["j"] = static_cast<double>(p.space.size());
}

// Arguments: n, m, d, branching.
void OperatorChainMatrixFree(benchmark::State& state) {
  auto& p = GetProblem(state, false);
  Eigen::VectorXd out = Eigen::VectorXd::Zero(p.space.size());  // touched before timing
  for (auto _ : state) {
    p.ops->ApplyChain(p.x, &out);
    benchmark::DoNotOptimize(out.data());
  }
  // Reads the policy row (m doubles), writes one double; gathers hit the same m-blocks.
  Report(state, p, 8.0 * static_cast<double>(state.range(1) + 2));
}
void OperatorChainExplicit(benchmark::State& state) {
  auto& p = GetProblem(state, true);
  Eigen::VectorXd out = Eigen::VectorXd::Zero(p.space.size());  // touched before timing
  for (auto _ : state) {
    out.noalias() = p.chain * p.x;
    benchmark::DoNotOptimize(out.data());
  }
  Report(state, p, 12.0 * static_cast<double>(state.range(1) * state.range(3)) + 16.0);
}
void OperatorChainTransposeMatrixFree(benchmark::State& state) {
  auto& p = GetProblem(state, false);
  Eigen::VectorXd out = Eigen::VectorXd::Zero(p.space.size());  // touched before timing
  for (auto _ : state) {
    p.ops->ApplyChainTranspose(p.x, &out);
    benchmark::DoNotOptimize(out.data());
  }
  Report(state, p, 8.0 * static_cast<double>(state.range(1) + 2));
}
void OperatorChainTransposeExplicit(benchmark::State& state) {
  auto& p = GetProblem(state, true);
  Eigen::VectorXd out = Eigen::VectorXd::Zero(p.space.size());  // touched before timing
  for (auto _ : state) {
    out.noalias() = p.chain.transpose() * p.x;
    benchmark::DoNotOptimize(out.data());
  }
  Report(state, p, 12.0 * static_cast<double>(state.range(1) * state.range(3)) + 16.0);
}
void OperatorBeliefMatrixFree(benchmark::State& state) {
  auto& p = GetProblem(state, false);
  Eigen::VectorXd out = Eigen::VectorXd::Zero(p.space.size());  // touched before timing
  for (auto _ : state) {
    p.ops->ApplyBelief(p.v, &out);
    benchmark::DoNotOptimize(out.data());
  }
  Report(state, p, 24.0);
}
void OperatorBeliefExplicit(benchmark::State& state) {
  auto& p = GetProblem(state, true);
  Eigen::VectorXd out = Eigen::VectorXd::Zero(p.space.size());  // touched before timing
  for (auto _ : state) {
    out.noalias() = p.belief_sparse * p.v;
    benchmark::DoNotOptimize(out.data());
  }
  Report(state, p, 12.0 * static_cast<double>(p.belief_sparse.nonZeros()) / static_cast<double>(p.space.size()) + 8.0);
}
void OperatorBeliefTransposeMatrixFree(benchmark::State& state) {
  auto& p = GetProblem(state, false);
  Eigen::VectorXd out;
  for (auto _ : state) {
    p.ops->ApplyBeliefTranspose(p.x, &out);
    benchmark::DoNotOptimize(out.data());
  }
  Report(state, p, 24.0);
}
void OperatorBeliefTransposeExplicit(benchmark::State& state) {
  auto& p = GetProblem(state, true);
  Eigen::VectorXd out;
  for (auto _ : state) {
    out.noalias() = p.belief_sparse.transpose() * p.x;
    benchmark::DoNotOptimize(out.data());
  }
  Report(state, p, 12.0 * static_cast<double>(p.belief_sparse.nonZeros()) / static_cast<double>(p.space.size()) + 8.0);
}

// This machine's streaming bandwidth (a STREAM-style triad a = b + s c over 3 x 64 MiB), the
// yardstick for the operators' bytes per second.
void MemoryBandwidthTriad(benchmark::State& state) {
  const std::size_t size = std::size_t{8} << 20;  // 8 Mi doubles = 64 MiB per array
  Eigen::VectorXd a = Eigen::VectorXd::Zero(size), b = Eigen::VectorXd::Random(size), c = Eigen::VectorXd::Random(size);
  for (auto _ : state) {
    a.noalias() = b + 0.5 * c;
    benchmark::DoNotOptimize(a.data());
    benchmark::ClobberMemory();
  }
  state.SetBytesProcessed(static_cast<int64_t>(state.iterations()) * static_cast<int64_t>(size) * 24);
}
BENCHMARK(MemoryBandwidthTriad)->Unit(benchmark::kMillisecond);

void OperatorBeliefGramMatrixFree(benchmark::State& state) {
  auto& p = GetProblem(state, false);
  const Eigen::VectorXd w = Eigen::VectorXd::Constant(p.space.size(), 1.0 / static_cast<double>(p.space.size()));
  for (auto _ : state) {
    Eigen::MatrixXd g = p.ops->BeliefGram(w);
    benchmark::DoNotOptimize(g.data());
  }
  Report(state, p, 8.0);
}
void OperatorAllActionsMatrixFree(benchmark::State& state) {
  auto& p = GetProblem(state, false);
  RowMatrix out = RowMatrix::Zero(p.space.size(), state.range(1));  // touched before timing
  for (auto _ : state) {
    p.ops->ApplyAllActionTransitions(p.x, &out);
    benchmark::DoNotOptimize(out.data());
  }
  Report(state, p, 8.0 * static_cast<double>(state.range(1) + 1));
}

void Grid(benchmark::internal::Benchmark* b) {
  b->ArgNames({"n", "m", "d", "b"});
  b->Args({50, 3, 4, 5});   // j = 4,050
  b->Args({50, 3, 6, 5});   // j = 36,450
  b->Args({50, 3, 8, 5});   // j = 328,050
  b->Args({20, 2, 12, 3});  // j = 81,920
  b->Unit(benchmark::kMicrosecond);
}

// The matrix-free operators also at j = 2,952,450, where the work arrays (24 MB a vector,
// 71 MB for π̄) no longer fit in the last-level cache; the explicit matrices would take
// gigabytes and minutes to build there.
void GridWithOutOfCache(benchmark::internal::Benchmark* b) {
  Grid(b);
  b->Args({50, 3, 10, 5});  // j = 2,952,450
}

BENCHMARK(OperatorChainMatrixFree)->Apply(GridWithOutOfCache);
BENCHMARK(OperatorChainExplicit)->Apply(Grid);
BENCHMARK(OperatorChainTransposeMatrixFree)->Apply(GridWithOutOfCache);
BENCHMARK(OperatorChainTransposeExplicit)->Apply(Grid);
BENCHMARK(OperatorBeliefMatrixFree)->Apply(GridWithOutOfCache);
BENCHMARK(OperatorBeliefExplicit)->Apply(Grid);
BENCHMARK(OperatorBeliefTransposeMatrixFree)->Apply(GridWithOutOfCache);
BENCHMARK(OperatorBeliefTransposeExplicit)->Apply(Grid);
BENCHMARK(OperatorBeliefGramMatrixFree)->Apply(Grid);
BENCHMARK(OperatorAllActionsMatrixFree)->Apply(GridWithOutOfCache);

}  // namespace

