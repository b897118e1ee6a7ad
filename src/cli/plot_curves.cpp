// The curves of bpql plot (plot_curves.hpp): a folder's eval.csv, an experiment's seeds or
// bench/average_runs.py's average, each with the band --band asks for.
#include "plot_curves.hpp"

#include <cmath>
#include <cstdint>
#include <filesystem>

#include <nlohmann/json.hpp>

#include "bpql/deep/training/multi_seed.hpp"
#include "bpql/deep/training/run_files.hpp"
#include "bpql/deep/training/seed_statistics.hpp"
#include "bpql/support/file_io.hpp"

namespace bpql::cli {

double BandHalfWidth(Band band, double std, int n, bool sample) {
  if (band == kBandStd) return std;
  if (n < 2) return 0;
  const double s = sample ? std : std * std::sqrt(static_cast<double>(n) / (n - 1));
  return deep::StudentT975(n - 1) * s / std::sqrt(static_cast<double>(n));
}

namespace {

// DIR/averaged.json of bench/average_runs.py ({"format": "bpql-averaged-runs/1", "runs": N}):
// *runs = N, or 0 when the file is absent; an error message (one line naming the file) when
// it is there and malformed.
std::string ReadAveragedRuns(const std::string& dir, int* runs) {
  *runs = 0;
  const std::string path = (std::filesystem::path(dir) / "averaged.json").string();
  std::error_code ec;
  if (!std::filesystem::exists(path, ec)) return "";
  std::string text;
  if (Status st = ReadRegularFile(path, &text); !st.ok()) return st.message();
  const nlohmann::json doc = nlohmann::json::parse(text, nullptr, false);
  const std::string source = PrintableText(path);
  if (doc.is_discarded() || !doc.is_object() || !doc.contains("format") ||
      doc.at("format") != "bpql-averaged-runs/1")
    return source + ": not an averaged-runs file (no \"format\": \"bpql-averaged-runs/1\")";
  if (!doc.contains("runs") || !doc.at("runs").is_number_unsigned() || doc.at("runs").get<std::uint64_t>() < 1 ||
      doc.at("runs").get<std::uint64_t>() > 1000000)
    return source + ": key 'runs' must be the number of averaged runs, an integer from 1";
  *runs = static_cast<int>(doc.at("runs").get<std::uint64_t>());
  return "";
}

// config.json's eval_episodes (the n of each eval.csv row), or an error naming the file.
std::string ReadEvalEpisodes(const std::string& dir, int* episodes) {
  const std::string path = (std::filesystem::path(dir) / "config.json").string();
  std::string text;
  if (Status st = ReadRegularFile(path, &text); !st.ok())
    return st.message() + " (the number of evaluation episodes, for --band ci95; --band std needs none)";
  const nlohmann::json doc = nlohmann::json::parse(text, nullptr, false);
  if (doc.is_discarded() || !doc.is_object() || !doc.contains("eval_episodes") ||
      !doc.at("eval_episodes").is_number_unsigned() || doc.at("eval_episodes").get<std::uint64_t>() < 1 ||
      doc.at("eval_episodes").get<std::uint64_t>() > 100000000)
    return PrintableText(path) + ": key 'eval_episodes' must be the number of evaluation episodes, an integer from 1";
  *episodes = static_cast<int>(doc.at("eval_episodes").get<std::uint64_t>());
  return "";
}

// Reads DIR/eval.csv, or for an experiment (DIR/seeds.json) its seeds' curves; returns an
// empty message on success. The label is the folder's name and what its band is.
}  // namespace

std::string ReadCurve(const std::string& dir, Band band, Curve* curve) {
  std::string name = std::filesystem::path(dir).filename().string();
  if (name.empty()) name = std::filesystem::path(dir).parent_path().filename().string();
  const char* shown = band == kBandCi95 ? "95% CI" : "\u00b1 std";
  if (deep::IsExperimentFolder(dir)) {
    std::vector<deep::SeedCurvePoint> points;
    int seeds = 0;
    if (Status st = deep::ReadSeedCurve(dir, &points, &seeds); !st.ok()) return st.message();
    for (const auto& p : points) {
      const double half = seeds < 2 ? 0 : BandHalfWidth(band, p.stat.std, seeds, true);
      curve->rows.push_back({p.step, p.stat.mean, p.stat.mean - half, p.stat.mean + half});
    }
    curve->label = seeds == 1 ? name + " (1 seed, no band)"
                              : name + " (mean of " + std::to_string(seeds) + " seeds, " + shown + " across seeds)";
    if (curve->rows.empty()) return dir + ": the experiment's seeds have no evaluation in common yet";
    return "";
  }
  const std::string path = (std::filesystem::path(dir) / "eval.csv").string();
  std::vector<deep::EvalPoint> rows;
  if (Status st = deep::ReadEvalCsv(path, &rows); !st.ok()) return st.message();
  // bench/average_runs.py writes eval.csv in a run's columns, its std across the runs it
  // averaged (over n, as a run's over its episodes), and says so in averaged.json.
  int averaged = 0;
  if (const std::string error = ReadAveragedRuns(dir, &averaged); !error.empty()) return error;
  int n = averaged;
  if (averaged == 0 && band == kBandCi95)
    if (const std::string error = ReadEvalEpisodes(dir, &n); !error.empty()) return error;
  for (const auto& r : rows) {
    const double half = BandHalfWidth(band, r.std, n, false);
    curve->rows.push_back({r.step, r.mean, r.mean - half, r.mean + half});
  }
  const bool no_band = band == kBandCi95 && n < 2;
  if (averaged > 0)
    curve->label = name + " (mean of " + std::to_string(averaged) + (averaged == 1 ? " run" : " runs") + ", " +
                   (no_band ? std::string("no band") : std::string(shown) + " across runs") + ")";
  else if (band == kBandStd)
    curve->label = name + " (\u00b1 std over its eval episodes)";
  else
    curve->label = name + (no_band ? std::string(" (1 eval episode, no band)")
                                   : " (95% CI over " + std::to_string(n) + " eval episodes)");
  return "";
}

}  // namespace bpql::cli
