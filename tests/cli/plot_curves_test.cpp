// The curves of bpql plot (plot_curves.hpp) and its step axis (gnuplot.hpp's StepTics): every
// kind of folder gets the band it is asked for, computed as the statistics say, and the tick
// labels are distinct at every run length.
#include "cli/plot_curves.hpp"

#include <unistd.h>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <set>
#include <string>

#include <gtest/gtest.h>

#include "cli/gnuplot.hpp"

namespace {

namespace fs = std::filesystem;
using bpql::cli::BandHalfWidth;
using bpql::cli::kBandCi95;
using bpql::cli::kBandStd;

TEST(PlotCurvesTest, TheIntervalIsStudentsOverTheSampleStdAndStdIsItself) {
  // n = 5, a population std of 2 (over n): s = 2 sqrt(5/4), t(0.975, 4) = 2.776445.
  EXPECT_NEAR(BandHalfWidth(kBandCi95, 2.0, 5, false), 2.776445 * 2 * std::sqrt(5.0 / 4) / std::sqrt(5.0), 1e-5);
  // The same spread given as the sample std: the same interval.
  EXPECT_NEAR(BandHalfWidth(kBandCi95, 2 * std::sqrt(5.0 / 4), 5, true), BandHalfWidth(kBandCi95, 2.0, 5, false),
              1e-12);
  EXPECT_NEAR(BandHalfWidth(kBandCi95, 1.0, 2, true), 12.706205 / std::sqrt(2.0), 1e-5);
  EXPECT_EQ(BandHalfWidth(kBandCi95, 3.0, 1, false), 0.0);  // one value: no band
  EXPECT_EQ(BandHalfWidth(kBandStd, 3.0, 7, false), 3.0);
  // The interval narrows as n grows, for the same spread.
  for (int n = 2; n < 60; ++n) EXPECT_LT(BandHalfWidth(kBandCi95, 1, n + 1, true), BandHalfWidth(kBandCi95, 1, n, true));
}

TEST(PlotCurvesTest, ARunsBandUsesItsEvaluationEpisodes) {
  const fs::path dir = fs::temp_directory_path() / ("bpql_plot_curves_" + std::to_string(getpid()));
  fs::remove_all(dir);
  fs::create_directories(dir);
  std::ofstream(dir / "eval.csv") << "step,mean,std,min,max\n100,-5,1,-6,-4\n200,-3,0.5,-4,-2\n";
  std::ofstream(dir / "config.json") << R"({"eval_episodes": 10})";
  bpql::cli::Curve ci, sd;
  ASSERT_EQ(bpql::cli::ReadCurve(dir.string(), kBandCi95, &ci), "");
  ASSERT_EQ(bpql::cli::ReadCurve(dir.string(), kBandStd, &sd), "");
  ASSERT_EQ(ci.rows.size(), 2u);
  EXPECT_NEAR(ci.rows[0].high - ci.rows[0].mean, BandHalfWidth(kBandCi95, 1, 10, false), 1e-12);
  EXPECT_NEAR(ci.rows[1].mean - ci.rows[1].low, BandHalfWidth(kBandCi95, 0.5, 10, false), 1e-12);
  EXPECT_EQ(sd.rows[1].low, -3.5);
  EXPECT_EQ(sd.rows[1].high, -2.5);
  EXPECT_NE(ci.label.find("(95% CI over 10 eval episodes)"), std::string::npos) << ci.label;
  // --band std needs no config.json.
  fs::remove(dir / "config.json");
  bpql::cli::Curve again;
  EXPECT_EQ(bpql::cli::ReadCurve(dir.string(), kBandStd, &again), "");
  EXPECT_NE(bpql::cli::ReadCurve(dir.string(), kBandCi95, &again).find("config.json"), std::string::npos);
  fs::remove_all(dir);
}

TEST(PlotCurvesTest, StepTickLabelsAreDistinctRoundAndFewAtEveryRunLength) {
  for (long max_step = 1; max_step <= 20000000; max_step = max_step < 100 ? max_step + 1 : max_step * 11 / 10 + 7) {
    long spacing = 0;
    const std::vector<std::string> labels = bpql::cli::StepTicLabels(max_step, &spacing);
    EXPECT_EQ(std::set<std::string>(labels.begin(), labels.end()).size(), labels.size()) << max_step;
    if (max_step >= 4) {
      EXPECT_GE(labels.size(), 5u) << max_step;  // 0 and at least 4 ticks
    }
    EXPECT_LE(labels.size(), 11u) << max_step;  // 0 and at most 10
    EXPECT_LE(static_cast<long>(labels.size() - 1) * spacing, max_step) << max_step;
    long power = 1;
    while (spacing % (power * 10) == 0) power *= 10;
    EXPECT_TRUE(spacing / power == 1 || spacing / power == 2 || spacing / power == 5) << spacing;
  }
  long spacing = 0;
  EXPECT_EQ(bpql::cli::StepTicLabels(4000, &spacing),
            (std::vector<std::string>{"0", "0.5k", "1k", "1.5k", "2k", "2.5k", "3k", "3.5k", "4k"}));
  EXPECT_EQ(bpql::cli::StepTicLabels(1000000, &spacing),
            (std::vector<std::string>{"0", "0.1M", "0.2M", "0.3M", "0.4M", "0.5M", "0.6M", "0.7M", "0.8M", "0.9M", "1M"}));
  EXPECT_EQ(bpql::cli::StepTicLabels(300, &spacing), (std::vector<std::string>{"0", "50", "100", "150", "200", "250", "300"}));
  EXPECT_EQ(bpql::cli::StepTics(20), "set xtics ('0' 0, '2' 2, '4' 4, '6' 6, '8' 8, '10' 10, '12' 12, '14' 14, '16' 16, "
                                     "'18' 18, '20' 20)\n");
}

}  // namespace
