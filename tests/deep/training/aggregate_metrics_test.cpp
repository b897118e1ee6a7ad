// Aggregate metrics over tasks and seeds (aggregate_metrics.hpp): each against a direct
// computation or a value numpy and scipy give, and the bootstrap's properties. (rliable itself
// is compared in python/tests/test_run_conventions.py where it is installed.)
#include "bpql/deep/training/aggregate_metrics.hpp"

#include <cmath>
#include <vector>

#include <gtest/gtest.h>

namespace {

using bpql::deep::ComputeAggregateMetrics;
using bpql::deep::Percentile;
using bpql::deep::ProbabilityOfImprovement;
using bpql::deep::ScoreMatrix;

TEST(AggregateMetricsTest, TheMetricsAreScipysAndNumpysOverAllRunsOfAllTasks) {
  // 8 scores over two tasks: trim_mean(0.25) drops 2 from each end: mean(3, 4, 5, 6) = 4.5;
  // the tasks' means are 4 and 4.8, whose median and mean are 4.4.
  const ScoreMatrix eight = {{8, 1, 3}, {2, 7, 4, 6, 5}};
  const auto m = ComputeAggregateMetrics(eight);
  EXPECT_DOUBLE_EQ(m.iqm, 4.5);
  EXPECT_DOUBLE_EQ(m.median, 4.4);
  EXPECT_DOUBLE_EQ(m.mean, 4.4);
  EXPECT_DOUBLE_EQ(m.optimality_gap, 0.0);  // every score is at least 1
  // 5 scores: one dropped from each end; the gap is the mean shortfall from 1.
  const auto five = ComputeAggregateMetrics({{0.2, 0.9, 1.5}, {0.5, -1.0}, {0.3}});
  EXPECT_DOUBLE_EQ(five.iqm, (0.2 + 0.3 + 0.5 + 0.9) / 4);  // 6 scores: one from each end
  EXPECT_DOUBLE_EQ(five.median, 0.3);                        // of the task means 2.6/3, -0.25, 0.3
  EXPECT_DOUBLE_EQ(five.mean, (2.6 / 3 - 0.25 + 0.3) / 3);
  EXPECT_DOUBLE_EQ(five.optimality_gap, (0.8 + 0.1 + 0.0 + 0.5 + 2.0 + 0.7) / 6);
  // rliable's example in its tests' shape: runs [0.1, 0.3, 0.4] and [0.5, 0.9, 0.2] give IQM 0.35,
  // median 0.4, mean 0.4 and optimality gap 0.6 (rliable 1.2.0, checked once by hand).
  const auto r = ComputeAggregateMetrics({{0.1, 0.3, 0.4}, {0.5, 0.9, 0.2}});
  EXPECT_NEAR(r.iqm, 0.35, 1e-15);
  EXPECT_NEAR(r.median, 0.4, 1e-15);
  EXPECT_NEAR(r.mean, 0.4, 1e-15);
  EXPECT_NEAR(r.optimality_gap, 0.6, 1e-15);
  // numpy.percentile([1, 2, 3, 4], q): 1.75 at 25, 3.925 at 97.5, the ends at 0 and 100.
  EXPECT_DOUBLE_EQ(Percentile({4, 1, 3, 2}, 25), 1.75);
  EXPECT_DOUBLE_EQ(Percentile({4, 1, 3, 2}, 97.5), 3.925);
  EXPECT_DOUBLE_EQ(Percentile({4, 1, 3, 2}, 0), 1);
  EXPECT_DOUBLE_EQ(Percentile({4, 1, 3, 2}, 100), 4);
}

TEST(AggregateMetricsTest, TheBootstrapIsReproducibleContainsThePointAndHasNoWidthWithoutSpread) {
  const ScoreMatrix scores = {{0.1, 0.4, 0.35, 0.8, 0.6}, {1.2, 0.9, 1.0}, {0.0, 0.2, 0.1, 0.3}};
  bpql::deep::AggregateIntervals a, b, c;
  ASSERT_TRUE(bpql::deep::BootstrapAggregateIntervals(scores, 500, 7, &a).ok());
  ASSERT_TRUE(bpql::deep::BootstrapAggregateIntervals(scores, 500, 7, &b).ok());
  ASSERT_TRUE(bpql::deep::BootstrapAggregateIntervals(scores, 500, 8, &c).ok());
  EXPECT_EQ(a.iqm.low, b.iqm.low);
  EXPECT_EQ(a.mean.high, b.mean.high);
  EXPECT_NE(a.iqm.low, c.iqm.low);  // another seed, other draws
  for (const auto& e : {a.iqm, a.median, a.mean, a.optimality_gap}) {
    EXPECT_LE(e.low, e.point);
    EXPECT_GE(e.high, e.point);
    EXPECT_LT(e.low, e.high);
  }
  // The mean's interval (the mean of the task means) against the normal approximation of the
  // bootstrap: variance sum_t var_t / (n_t T^2), var_t over n_t; within 25 %.
  double var = 0;
  const double tasks = static_cast<double>(scores.size());
  for (const auto& task : scores) {
    double mu = 0, ss = 0;
    for (double v : task) mu += v / static_cast<double>(task.size());
    for (double v : task) ss += (v - mu) * (v - mu) / static_cast<double>(task.size());
    var += ss / static_cast<double>(task.size()) / (tasks * tasks);
  }
  EXPECT_NEAR(a.mean.high - a.mean.low, 2 * 1.96 * std::sqrt(var), 0.25 * 2 * 1.96 * std::sqrt(var));
  // A task's runs all equal: nothing to resample.
  bpql::deep::AggregateIntervals flat;
  ASSERT_TRUE(bpql::deep::BootstrapAggregateIntervals({{0.5, 0.5}, {2, 2, 2}}, 100, 1, &flat).ok());
  EXPECT_EQ(flat.iqm.low, flat.iqm.high);
  EXPECT_EQ(flat.mean.low, flat.mean.point);
  EXPECT_FALSE(bpql::deep::BootstrapAggregateIntervals({{1.0}, {}}, 10, 1, &flat).ok());
  EXPECT_FALSE(bpql::deep::BootstrapAggregateIntervals({}, 10, 1, &flat).ok());
  EXPECT_FALSE(bpql::deep::BootstrapAggregateIntervals({{1.0}}, 0, 1, &flat).ok());
}

TEST(AggregateMetricsTest, TheProbabilityOfImprovementIsTheMeanOverTasksOfMannWhitney) {
  const ScoreMatrix x = {{3, 4}, {0.5, 0.5, 0.7}}, y = {{1, 2, 3.5}, {0.5, 0.6}};
  // Task 1: pairs (3>1, 3>2, 3<3.5, 4>1, 4>2, 4>3.5) = 5/6; task 2: 0.5 vs 0.5 ties count half:
  // (0.5, 0, 0.5, 0, 1, 1) = 3/6.
  EXPECT_DOUBLE_EQ(ProbabilityOfImprovement(x, y), 0.5 * (5.0 / 6 + 3.0 / 6));
  EXPECT_DOUBLE_EQ(ProbabilityOfImprovement(x, y) + ProbabilityOfImprovement(y, x), 1.0);
  EXPECT_DOUBLE_EQ(ProbabilityOfImprovement({{5, 6}}, {{1, 2}}), 1.0);
}

TEST(AggregateMetricsTest, ThePerformanceProfileIsTheFractionOfRunsAboveEachThreshold) {
  const ScoreMatrix scores = {{0.1, 0.5, 0.9}, {0.3, 0.7, 1.1}};
  EXPECT_EQ(bpql::deep::PerformanceProfile(scores, {0.0, 0.3, 0.6, 1.1}),
            (std::vector<double>{1.0, 4.0 / 6, 3.0 / 6, 0.0}));  // above, not at: 0.3 and 1.1 drop out
}

}  // namespace
