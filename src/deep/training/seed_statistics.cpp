// The statistics over seeds (seed_statistics.hpp): the t quantile, the summary of each seed's
// eval.csv and its files, and the curve over seeds.
#include "bpql/deep/training/seed_statistics.hpp"

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <limits>
#include <numbers>

#include <fmt/format.h>
#include <nlohmann/json.hpp>

#include "bpql/deep/training/multi_seed.hpp"
#include "bpql/deep/training/run_files.hpp"
#include "bpql/support/file_io.hpp"

namespace bpql::deep {

namespace {

constexpr const char* kIntervalText =
    "95% confidence interval of the mean over seeds: mean +- t * std / sqrt(n), std the sample standard deviation "
    "(n - 1), t the 0.975 quantile of Student's t with n - 1 degrees of freedom";

std::string InRunFolder(const std::string& dir, const char* name) { return (std::filesystem::path(dir) / name).string(); }

// A number for the summary's CSV: shortest round-trip text, empty when NaN.
std::string CsvNumber(double v) { return std::isnan(v) ? "" : fmt::format("{}", v); }
nlohmann::json JsonNumber(double v) { return std::isnan(v) ? nlohmann::json(nullptr) : nlohmann::json(v); }

nlohmann::json StatisticJson(const SeedStatistic& s) {
  return {{"mean", JsonNumber(s.mean)},
          {"std", JsonNumber(s.std)},
          {"t_quantile", JsonNumber(s.t)},
          {"ci95", s.n >= 2 ? nlohmann::json::array({s.ci_low, s.ci_high}) : nlohmann::json(nullptr)}};
}

}  // namespace

double StudentT975(int dof) {
  if (dof < 1) return std::numeric_limits<double>::quiet_NaN();
  // P(|T| <= t) for integer dof (Abramowitz & Stegun 26.7.3, 26.7.4), theta = atan(t / sqrt(dof)),
  // c = cos^2(theta):
  //   dof 1:        2 theta / pi
  //   odd dof > 1:  (2/pi) (theta + sin(theta) cos(theta) (1 + 2/3 c + 2*4/(3*5) c^2 + ... up to c^((dof-3)/2)))
  //   even dof:     sin(theta) (1 + 1/2 c + 1*3/(2*4) c^2 + ... up to c^((dof-2)/2))
  auto two_sided = [dof](double t) {
    const double theta = std::atan(t / std::sqrt(static_cast<double>(dof)));
    const double s = std::sin(theta), c = std::cos(theta), c2 = c * c;
    double sum = 0, term = 1;
    if (dof % 2 == 1) {
      if (dof == 1) return 2 * theta / std::numbers::pi;
      for (int k = 1; 2 * k + 1 <= dof; ++k) {  // terms in c^(k-1), k = 1 .. (dof-1)/2
        sum += term;
        term *= c2 * (2.0 * k) / (2.0 * k + 1);
      }
      return 2 / std::numbers::pi * (theta + s * c * sum);
    }
    for (int k = 0; 2 * k + 2 <= dof; ++k) {  // terms in c^k, k = 0 .. dof/2 - 1
      sum += term;
      term *= c2 * (2.0 * k + 1) / (2.0 * k + 2);
    }
    return s * sum;
  };
  double lo = 0, hi = 1e3;  // t(0.975, 1) = 12.71: every dof's quantile is below 1e3
  for (int i = 0; i < 100 && hi - lo > 1e-13; ++i) {
    const double mid = 0.5 * (lo + hi);
    (two_sided(mid) < 0.95 ? lo : hi) = mid;
  }
  return 0.5 * (lo + hi);
}

SeedStatistic SummarizeValues(std::span<const double> values) {
  const double nan = std::numeric_limits<double>::quiet_NaN();
  SeedStatistic s;
  s.n = static_cast<int>(values.size());
  if (values.empty()) return {0, nan, nan, nan, nan, nan};
  double sum = 0;
  for (double v : values) sum += v;
  s.mean = sum / static_cast<double>(s.n);
  if (s.n == 1) {
    s.std = s.t = s.ci_low = s.ci_high = nan;
    return s;
  }
  double squares = 0;
  for (double v : values) squares += (v - s.mean) * (v - s.mean);
  s.std = std::sqrt(squares / static_cast<double>(s.n - 1));
  s.t = StudentT975(s.n - 1);
  const double half = s.t * s.std / std::sqrt(static_cast<double>(s.n));
  s.ci_low = s.mean - half;
  s.ci_high = s.mean + half;
  return s;
}

Status SummarizeExperiment(const std::string& dir, const std::vector<std::uint64_t>& seeds, ExperimentSummary* summary) {
  *summary = ExperimentSummary();
  std::vector<double> finals, last3s;
  for (std::uint64_t seed : seeds) {
    std::vector<EvalPoint> rows;
    BPQL_RETURN_IF_ERROR(ReadEvalCsv(InRunFolder(SeedFolder(dir, seed), "eval.csv"), &rows));
    SeedSummary s;
    s.seed = seed;
    s.final_step = rows.back().step;
    s.final_eval = rows.back().mean;
    s.last3_count = static_cast<int>(std::min<std::size_t>(3, rows.size()));
    double sum = 0;
    for (std::size_t i = rows.size() - static_cast<std::size_t>(s.last3_count); i < rows.size(); ++i) sum += rows[i].mean;
    s.last3_mean = sum / s.last3_count;
    finals.push_back(s.final_eval);
    last3s.push_back(s.last3_mean);
    summary->seeds.push_back(s);
  }
  summary->final_eval = SummarizeValues(finals);
  summary->last3_mean = SummarizeValues(last3s);
  return Status::Ok();
}

const std::vector<std::string>& ExperimentSummaryFiles() {
  static const std::vector<std::string> files = {"summary.csv", "summary_statistics.csv", "summary.json"};
  return files;
}

Status WriteExperimentSummary(const std::string& dir, const ExperimentSummary& summary) {
  std::string csv = "seed,final_step,final_eval,last3_mean,last3_count\n";
  nlohmann::json rows = nlohmann::json::array();
  for (const SeedSummary& s : summary.seeds) {
    csv += fmt::format("{},{},{},{},{}\n", s.seed, s.final_step, CsvNumber(s.final_eval), CsvNumber(s.last3_mean),
                       s.last3_count);
    rows.push_back({{"seed", s.seed}, {"final_step", s.final_step}, {"final_eval", s.final_eval},
                    {"last3_mean", s.last3_mean}, {"last3_count", s.last3_count}});
  }
  const SeedStatistic &f = summary.final_eval, &l = summary.last3_mean;
  std::string statistics = "quantity,n,mean,std,t_quantile,ci95_low,ci95_high\n";
  for (const auto& [name, s] : {std::pair<const char*, const SeedStatistic&>{"final_eval", f}, {"last3_mean", l}})
    statistics += fmt::format("{},{},{},{},{},{},{}\n", name, s.n, CsvNumber(s.mean), CsvNumber(s.std), CsvNumber(s.t),
                              CsvNumber(s.ci_low), CsvNumber(s.ci_high));
  nlohmann::json doc = {{"n", summary.seeds.size()},
                        {"seeds", rows},
                        {"final_eval", StatisticJson(f)},
                        {"last3_mean", StatisticJson(l)},
                        {"interval", kIntervalText}};
  if (summary.seeds.size() < 2) doc["note"] = "one seed: no standard deviation or confidence interval";
  StagedOutputs out;
  BPQL_RETURN_IF_ERROR(out.Stage(InRunFolder(dir, "summary.csv"), csv));
  BPQL_RETURN_IF_ERROR(out.Stage(InRunFolder(dir, "summary_statistics.csv"), statistics));
  BPQL_RETURN_IF_ERROR(out.Stage(InRunFolder(dir, "summary.json"), doc.dump(2) + "\n"));
  return out.Commit();
}

Status ReadSeedCurve(const std::string& dir, std::vector<SeedCurvePoint>* curve, int* seed_count) {
  curve->clear();
  TrainConfig config;
  std::vector<std::uint64_t> seeds;
  BPQL_RETURN_IF_ERROR(ReadExperiment(dir, &config, &seeds));
  std::vector<std::vector<EvalPoint>> runs(seeds.size());
  std::size_t common = std::numeric_limits<std::size_t>::max();
  for (std::size_t i = 0; i < seeds.size(); ++i) {
    const std::string path = InRunFolder(SeedFolder(dir, seeds[i]), "eval.csv");
    BPQL_RETURN_IF_ERROR(ReadEvalCsv(path, &runs[i]));
    common = std::min(common, runs[i].size());
    for (std::size_t k = 0; k < std::min(runs[i].size(), runs[0].size()); ++k)
      if (runs[i][k].step != runs[0][k].step)
        return Status::InvalidArgument(fmt::format("{}: row {} is step {} where seed {} has step {}", PrintableText(path),
                                                   k + 1, runs[i][k].step, seeds[0], runs[0][k].step));
  }
  for (std::size_t k = 0; k < common; ++k) {
    std::vector<double> means;
    for (const auto& run : runs) means.push_back(run[k].mean);
    SeedCurvePoint p{runs[0][k].step, SummarizeValues(means)};
    if (p.stat.n < 2) p.stat.ci_low = p.stat.ci_high = p.stat.mean;
    curve->push_back(p);
  }
  *seed_count = static_cast<int>(seeds.size());
  return Status::Ok();
}

}  // namespace bpql::deep
