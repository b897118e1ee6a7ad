// The statistics over seeds against tabled t quantiles, closed forms and a direct computation.
#include "bpql/deep/training/seed_statistics.hpp"

#include <cmath>
#include <utility>
#include <vector>

#include <gtest/gtest.h>

namespace bpql::deep {
namespace {

// t(0.975, dof) as printed in standard tables (e.g. NIST/SEMATECH e-Handbook, table 1.4.2.7.3.1
// "Critical values of the Student's t distribution", upper tail 0.025).
TEST(SeedStatisticsTest, StudentQuantileMatchesTables) {
  const std::pair<int, double> table[] = {{1, 12.706}, {2, 4.303},  {3, 3.182},  {4, 2.776},  {5, 2.571},
                                          {6, 2.447},  {7, 2.365},  {8, 2.306},  {9, 2.262},  {10, 2.228},
                                          {15, 2.131}, {20, 2.086}, {29, 2.045}, {30, 2.042}, {100, 1.984}};
  for (const auto& [dof, t] : table) EXPECT_NEAR(StudentT975(dof), t, 1e-3) << dof;
  // Closed forms: dof 1 is Cauchy, tan(0.475 pi); dof 2 solves t / sqrt(t^2 + 2) = 0.95.
  EXPECT_NEAR(StudentT975(1), std::tan(0.475 * M_PI), 1e-9);
  EXPECT_NEAR(StudentT975(2), std::sqrt(2 * 0.9025 / (1 - 0.9025)), 1e-9);
  EXPECT_NEAR(StudentT975(100000), 1.95996, 1e-4);  // the normal quantile
  EXPECT_TRUE(std::isnan(StudentT975(0)));
}

TEST(SeedStatisticsTest, StatisticsMatchADirectComputation) {
  const std::vector<double> x = {-150.5, -120.25, -180.0, -99.0, -135.75};
  double mean = 0;
  for (double v : x) mean += v / 5;
  double ss = 0;
  for (double v : x) ss += (v - mean) * (v - mean);
  const double sd = std::sqrt(ss / 4);
  const double half = 2.776445 * sd / std::sqrt(5.0);  // t(0.975, 4)
  const SeedStatistic s = SummarizeValues(x);
  EXPECT_EQ(s.n, 5);
  EXPECT_NEAR(s.mean, mean, 1e-12);
  EXPECT_NEAR(s.std, sd, 1e-12);
  EXPECT_NEAR(s.t, 2.776445, 1e-5);
  EXPECT_NEAR(s.ci_low, mean - half, 1e-3);
  EXPECT_NEAR(s.ci_high, mean + half, 1e-3);
  // Two seeds: t(0.975, 1) = 12.706.
  const std::vector<double> two = {1.0, 3.0};
  const SeedStatistic t2 = SummarizeValues(two);
  EXPECT_NEAR(t2.std, std::sqrt(2.0), 1e-12);
  EXPECT_NEAR(t2.ci_high - t2.mean, 12.7062 * std::sqrt(2.0) / std::sqrt(2.0), 1e-3);
  // One seed: a mean, no spread and no interval.
  const std::vector<double> one = {-42.0};
  const SeedStatistic s1 = SummarizeValues(one);
  EXPECT_EQ(s1.n, 1);
  EXPECT_EQ(s1.mean, -42.0);
  EXPECT_TRUE(std::isnan(s1.std) && std::isnan(s1.ci_low) && std::isnan(s1.ci_high) && std::isnan(s1.t));
}

}  // namespace
}  // namespace bpql::deep
