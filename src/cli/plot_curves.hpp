// The curves of `bpql plot`, read from run folders: at each evaluation step the line's value
// and its band, the same statistic for every kind of folder.
#pragma once

#include <string>
#include <vector>

namespace bpql::cli {

// A curve: at each step the line's value and the band's low and high ends.
struct CurveRow {
  long step;
  double mean, low, high;
};
struct Curve {
  std::string label;
  std::vector<CurveRow> rows;
};

// What a curve's band shows (--band): the 95 % confidence interval of the mean, or +- the std.
enum Band { kBandCi95 = 0, kBandStd = 1 };

/// The half width of the band around a mean of n values whose standard deviation is `std`
/// (the sample one, over n - 1, when `sample`; else over n, as eval.csv and
/// bench/average_runs.py hold it): for kBandCi95 the 95 % confidence interval of the mean,
/// t(0.975, n - 1) s / sqrt(n) with s the sample std (0, no band, for n = 1); for kBandStd
/// `std` itself.
double BandHalfWidth(Band band, double std, int n, bool sample);

/// Reads DIR/eval.csv (a run: n its config.json's eval_episodes, read only for kBandCi95;
/// bench/average_runs.py's folder: n its averaged.json's runs), or for an experiment
/// (DIR/seeds.json) its seeds' common evaluations (n the seeds); the label is the folder's name
/// and what its band is. Returns an empty string on success, else the one-line error naming the
/// file.
std::string ReadCurve(const std::string& dir, Band band, Curve* curve);

}  // namespace bpql::cli
