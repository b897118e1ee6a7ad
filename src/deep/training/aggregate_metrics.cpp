// Aggregate metrics over tasks and seeds (aggregate_metrics.hpp), as rliable defines them.
#include "bpql/deep/training/aggregate_metrics.hpp"

#include <algorithm>
#include <cmath>

#include <fmt/format.h>

#include "bpql/support/random.hpp"

namespace bpql::deep {

double Percentile(std::vector<double> values, double q) {
  std::sort(values.begin(), values.end());
  const double at = q / 100.0 * static_cast<double>(values.size() - 1);
  const auto below = static_cast<std::size_t>(std::floor(at));
  const std::size_t above = std::min(below + 1, values.size() - 1);
  return values[below] + (at - static_cast<double>(below)) * (values[above] - values[below]);
}

AggregateMetrics ComputeAggregateMetrics(const ScoreMatrix& scores) {
  std::vector<double> all, task_means;
  for (const auto& task : scores) {
    all.insert(all.end(), task.begin(), task.end());
    double sum = 0;
    for (double v : task) sum += v;
    task_means.push_back(sum / static_cast<double>(task.size()));
  }
  std::sort(all.begin(), all.end());
  const std::size_t n = all.size(), cut = n / 4;  // scipy's trim_mean: int(0.25 * n) from each end
  AggregateMetrics m;
  double trimmed = 0, gap = 0, mean_sum = 0;
  for (std::size_t i = 0; i < n; ++i) {
    if (i >= cut && i < n - cut) trimmed += all[i];
    gap += std::max(0.0, 1.0 - all[i]);
  }
  for (double v : task_means) mean_sum += v;
  m.iqm = trimmed / static_cast<double>(n - 2 * cut);
  m.mean = mean_sum / static_cast<double>(task_means.size());
  m.median = Percentile(task_means, 50);
  m.optimality_gap = gap / static_cast<double>(n);
  return m;
}

Status BootstrapAggregateIntervals(const ScoreMatrix& scores, int reps, std::uint64_t seed,
                                   AggregateIntervals* intervals) {
  if (scores.empty()) return Status::InvalidArgument("no scores to aggregate");
  for (std::size_t t = 0; t < scores.size(); ++t)
    if (scores[t].empty()) return Status::InvalidArgument(fmt::format("task {} has no runs", t));
  if (reps < 1) return Status::InvalidArgument(fmt::format("--reps: {} is not >= 1", reps));
  Rng rng(seed);
  ScoreMatrix resampled = scores;
  std::vector<double> iqm, median, mean, gap;
  for (int r = 0; r < reps; ++r) {
    for (std::size_t t = 0; t < scores.size(); ++t)
      for (double& v : resampled[t]) v = scores[t][rng.UniformInt(scores[t].size())];
    const AggregateMetrics m = ComputeAggregateMetrics(resampled);
    iqm.push_back(m.iqm);
    median.push_back(m.median);
    mean.push_back(m.mean);
    gap.push_back(m.optimality_gap);
  }
  const AggregateMetrics point = ComputeAggregateMetrics(scores);
  auto interval = [](double p, const std::vector<double>& draws) {
    return IntervalEstimate{p, Percentile(draws, 2.5), Percentile(draws, 97.5)};
  };
  *intervals = {interval(point.iqm, iqm), interval(point.median, median), interval(point.mean, mean),
                interval(point.optimality_gap, gap)};
  return Status::Ok();
}

double ProbabilityOfImprovement(const ScoreMatrix& x, const ScoreMatrix& y) {
  double total = 0;
  for (std::size_t t = 0; t < x.size(); ++t) {
    double wins = 0;
    for (double a : x[t])
      for (double b : y[t]) wins += a > b ? 1.0 : a == b ? 0.5 : 0.0;
    total += wins / static_cast<double>(x[t].size() * y[t].size());
  }
  return total / static_cast<double>(x.size());
}

std::vector<double> PerformanceProfile(const ScoreMatrix& scores, const std::vector<double>& taus) {
  std::vector<double> profile;
  for (double tau : taus) {
    std::size_t above = 0, n = 0;
    for (const auto& task : scores)
      for (double v : task) {
        above += v > tau ? 1 : 0;
        ++n;
      }
    profile.push_back(static_cast<double>(above) / static_cast<double>(n));
  }
  return profile;
}

}  // namespace bpql::deep
