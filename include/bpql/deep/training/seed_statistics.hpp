// The statistics over the seeds of an experiment (multi_seed.hpp): Student's t quantile, the
// mean, standard deviation and 95 % interval of a statistic, the per-seed summary and its files
// (DIR/summary.csv, DIR/summary.json), and the curve over seeds that `bpql plot` draws.
#pragma once

#include <cstdint>
#include <span>
#include <string>
#include <vector>

#include "bpql/support/status.hpp"

namespace bpql::deep {

/// Over seeds, one statistic (per-seed values x_1..x_n): the mean, the sample standard
/// deviation s = sqrt(sum (x_i - mean)^2 / (n - 1)) and the 95 % confidence interval of the
/// mean, mean +- t * s / sqrt(n) with t the 0.975 quantile of Student's t with n - 1 degrees
/// of freedom (StudentT975). With n = 1 there is no spread: std, t, ci_low and ci_high are NaN.
struct SeedStatistic {
  int n = 0;
  double mean = 0, std = 0, t = 0, ci_low = 0, ci_high = 0;
};

/// The 0.975 quantile of Student's t distribution with `dof` >= 1 degrees of freedom,
/// computed, not tabled: P(|T| <= t) has a closed form for integer dof (Abramowitz & Stegun
/// 26.7.3 and 26.7.4, a finite sum in cos^2 of theta = atan(t / sqrt(dof))), increasing in t,
/// solved for 0.95 by bisection to about 1e-12 (12.706 for dof 1, 2.776 for 4, 1.960 as dof
/// grows). NaN for dof < 1.
double StudentT975(int dof);

/// SeedStatistic of `values` (n >= 1; n = 0 gives n = 0 and NaN everywhere).
SeedStatistic SummarizeValues(std::span<const double> values);

/// One seed's row of the summary, from its eval.csv.
struct SeedSummary {
  std::uint64_t seed = 0;
  long final_step = 0;
  double final_eval = 0;  // mean return of the last evaluation
  double last3_mean = 0;  // mean of the mean returns of the last three evaluations (all, if fewer)
  int last3_count = 0;    // how many evaluations last3_mean averages (3, or fewer)
};

struct ExperimentSummary {
  std::vector<SeedSummary> seeds;
  SeedStatistic final_eval, last3_mean;
};

/// Reads each seed's eval.csv in `dir` (ReadEvalCsv) and computes the summary. InvalidArgument
/// naming the file when one cannot be read.
[[nodiscard]] Status SummarizeExperiment(const std::string& dir, const std::vector<std::uint64_t>& seeds,
                                         ExperimentSummary* summary);

/// The files of an experiment's summary, in DIR: summary.csv, summary_statistics.csv,
/// summary.json (removed together when seeds are about to run again).
const std::vector<std::string>& ExperimentSummaryFiles();

/// Writes the summary's files atomically and together (StagedOutputs), tidy, so that any CSV
/// reader (pandas.read_csv) gives numbers:
///  - summary.csv: header `seed,final_step,final_eval,last3_mean,last3_count`, one row per seed;
///  - summary_statistics.csv: header `quantity,n,mean,std,t_quantile,ci95_low,ci95_high`, a row
///    for final_eval and one for last3_mean (empty cells, NaN to a reader, where one seed has
///    no standard deviation or interval);
///  - summary.json: the same, with how the interval is made (and a note for one seed).
[[nodiscard]] Status WriteExperimentSummary(const std::string& dir, const ExperimentSummary& summary);

/// One evaluation step of the curve over seeds: the mean over seeds of the mean returns there
/// and its 95 % interval across seeds (SeedStatistic; ci_low = ci_high = mean when n is 1).
struct SeedCurvePoint {
  long step = 0;
  SeedStatistic stat;
};

/// The curve over seeds of the experiment in `dir` (for `bpql plot`): at each evaluation step
/// every seed's eval.csv has, the statistic of the seeds' mean returns. Seeds still running
/// give the steps they all reached. InvalidArgument naming the file when an eval.csv cannot be
/// read or its steps differ from the first seed's.
[[nodiscard]] Status ReadSeedCurve(const std::string& dir, std::vector<SeedCurvePoint>* curve, int* seeds);

}  // namespace bpql::deep
