// Test helpers: a tolerance scaled by BPQL_TEST_TOLERANCE_SCALE (loosen on exotic platforms
// without editing tests), small matrix comparisons, and the process's page-fault count.
#pragma once

#include <Eigen/Dense>
#include <sys/resource.h>

#include <cmath>
#include <cstdlib>
#include <string>

namespace bpql::testing {

/// `base` times the factor in BPQL_TEST_TOLERANCE_SCALE (default 1).
inline double Tolerance(double base) {
  static const double scale = [] {
    const char* text = std::getenv("BPQL_TEST_TOLERANCE_SCALE");
    const double v = text ? std::atof(text) : 1.0;
    return v > 0 ? v : 1.0;
  }();
  return base * scale;
}

/// Largest absolute entrywise difference, NaN-aware: NaN must meet NaN.
template <typename A, typename B>
double MaxAbsDifference(const A& a, const B& b) {
  if (a.rows() != b.rows() || a.cols() != b.cols()) return INFINITY;
  double worst = 0.0;
  for (Eigen::Index i = 0; i < a.rows(); ++i)
    for (Eigen::Index k = 0; k < a.cols(); ++k) {
      const double x = a(i, k), y = b(i, k);
      if (std::isnan(x) || std::isnan(y)) {
        if (std::isnan(x) != std::isnan(y)) return INFINITY;
        continue;
      }
      worst = std::max(worst, std::abs(x - y));
    }
  return worst;
}

/// Calls to malloc, calloc and realloc by any thread of this process so far (tests/malloc_count.cpp).
long MallocCalls();

/// Minor page faults of this process so far: allocation-free code adds none.
inline long MinorFaults() {
  rusage usage{};
  getrusage(RUSAGE_SELF, &usage);
  return usage.ru_minflt;
}

}  // namespace bpql::testing
