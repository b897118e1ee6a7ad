// Comparing agents across tasks and seeds as Agarwal et al. (NeurIPS 2021, "Deep RL at the Edge
// of the Statistical Precipice") propose and their `rliable` package computes: aggregate
// metrics of normalised scores (interquartile mean, median, mean, optimality gap) with
// stratified bootstrap confidence intervals, and the probability of improvement of one agent
// over another. `bpql report` prints them for experiment folders.
#pragma once

#include <cstdint>
#include <vector>

#include "bpql/support/status.hpp"

namespace bpql::deep {

/// One agent's normalised scores: scores[task][run] (every task has at least one run; tasks
/// may have different numbers of runs).
using ScoreMatrix = std::vector<std::vector<double>>;

/// The aggregate metrics as rliable defines them (aggregate_iqm, aggregate_median,
/// aggregate_mean, aggregate_optimality_gap):
///  - interquartile mean, over all runs of all tasks together: the mean of the scores left
///    after removing floor(n/4) from each end of the sorted n scores
///    (scipy.stats.trim_mean(scores, 0.25, axis=None));
///  - median and mean of the tasks' mean scores (each task's runs averaged first);
///  - optimality gap, over all runs: the mean of max(0, 1 - score), the shortfall from a
///    normalised score of 1.
struct AggregateMetrics {
  double iqm = 0, median = 0, mean = 0, optimality_gap = 0;
};
AggregateMetrics ComputeAggregateMetrics(const ScoreMatrix& scores);

/// A metric's point estimate and its 95 % stratified bootstrap percentile interval.
struct IntervalEstimate {
  double point = 0, low = 0, high = 0;
};
struct AggregateIntervals {
  IntervalEstimate iqm, median, mean, optimality_gap;
};

/// Stratified bootstrap (rliable's StratifiedBootstrap): `reps` resamples, each drawing with
/// replacement, within every task, as many runs as the task has; the 2.5 and 97.5 percentiles
/// (linear interpolation, numpy's default) of each metric over the resamples. The draws come
/// from `seed` alone: the same seed, the same intervals on any machine. InvalidArgument for an
/// empty matrix, a task without runs or reps < 1.
[[nodiscard]] Status BootstrapAggregateIntervals(const ScoreMatrix& scores, int reps, std::uint64_t seed,
                                                 AggregateIntervals* intervals);

/// P(X > Y): the probability that a run of agent X scores above a run of agent Y on a task drawn
/// at random, ties counting half (the Mann-Whitney U statistic over n_x * n_y, averaged over
/// tasks; rliable's probability_of_improvement). Both matrices have the same tasks.
double ProbabilityOfImprovement(const ScoreMatrix& x, const ScoreMatrix& y);

/// The performance profile (the run-score distribution) at each threshold of `taus`: the
/// fraction of all runs of all tasks whose score is above it (rliable's score_distributions).
std::vector<double> PerformanceProfile(const ScoreMatrix& scores, const std::vector<double>& taus);

/// The q-th percentile (0 <= q <= 100) of `values` with numpy's default linear interpolation.
double Percentile(std::vector<double> values, double q);

}  // namespace bpql::deep
