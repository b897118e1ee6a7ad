#include "bpql/solvers/krylov.hpp"

#include <gtest/gtest.h>

#include "bpql/support/parallel.hpp"
#include "bpql/support/random.hpp"
#include "test_util.hpp"

namespace bpql {
namespace {

// A nonsymmetric, well-conditioned system like the discounted ones: I - γ S, S stochastic.
Eigen::MatrixXd DiscountedSystem(int size, double gamma, std::uint64_t seed) {
  Rng rng(seed);
  Eigen::MatrixXd s(size, size);
  for (int i = 0; i < size; ++i) {
    for (int k = 0; k < size; ++k) s(i, k) = rng.Uniform() < 0.2 ? rng.Uniform() : 0.0;
    s(i, (i + 1) % size) += 0.1;
    s.row(i) /= s.row(i).sum();
  }
  return Eigen::MatrixXd::Identity(size, size) - gamma * s;
}

TEST(KrylovTest, BiCgStabAndGmresSolveToTheirTolerance) {
  for (int seed = 0; seed < 10; ++seed) {
    const int size = 20 + 13 * seed;
    const Eigen::MatrixXd a = DiscountedSystem(size, 0.95, seed);
    const Eigen::VectorXd b = Eigen::VectorXd::LinSpaced(size, -1.0, 2.0);
    const LinearOperator apply = [&](const Eigen::VectorXd& x, Eigen::VectorXd* y) { *y = a * x; };
    const Eigen::VectorXd exact = a.fullPivLu().solve(b);
    for (int method = 0; method < 2; ++method) {
      Eigen::VectorXd x;
      KrylovReport report;
      const Status st = method == 0 ? BiCgStab(apply, b, 1e-12, 1000, &x, &report) : Gmres(apply, b, 1e-12, size, &x, &report);
      ASSERT_TRUE(st.ok()) << st.message();
      EXPECT_LE(report.relative_residual, 1e-11);
      EXPECT_LE((x - exact).cwiseAbs().maxCoeff(), testing::Tolerance(1e-9) * exact.cwiseAbs().maxCoeff());
      EXPECT_GT(report.iterations, 0);
    }
  }
}

// BiCGSTAB's passes add one partial sum per fixed chunk in chunk order: the same iterates, bit
// for bit, on 1, 2 and 4 threads, at a size above the one-thread cut-off (2^15) with a
// ragged last chunk. The operator is a banded I - γS applied serially.
TEST(KrylovTest, BiCgStabGivesTheSameBitsOnAnyThreadCount) {
  const Eigen::Index size = 100003;
  const LinearOperator apply = [&](const Eigen::VectorXd& x, Eigen::VectorXd* y) {
    y->resize(size);
    for (Eigen::Index i = 0; i < size; ++i)
      (*y)[i] = x[i] - 0.9 * (0.5 * x[(i + 1) % size] + 0.3 * x[(i + 7) % size] + 0.2 * x[(i * 5 + 3) % size]);
  };
  Eigen::VectorXd b(size);
  Rng rng(5);
  for (auto& e : b) e = rng.Normal();
  Eigen::VectorXd reference;
  int reference_iterations = 0;
  for (int threads : {1, 2, 4}) {
    const ScopedParallelThreads scope(threads);  // this iteration\'s count, on this thread
    Eigen::VectorXd x;
    KrylovReport report;
    ASSERT_TRUE(BiCgStab(apply, b, 1e-12, 500, &x, &report).ok());
    EXPECT_LE(report.relative_residual, 1e-12);
    if (threads == 1) {
      reference = x;
      reference_iterations = report.iterations;
    } else {
      EXPECT_EQ(report.iterations, reference_iterations) << threads << " threads";
      EXPECT_EQ(x, reference) << threads << " threads";
    }
  }
}

TEST(KrylovTest, ReportsNonConvergence) {
  const Eigen::MatrixXd a = DiscountedSystem(80, 0.999, 3);
  const Eigen::VectorXd b = Eigen::VectorXd::Ones(80);
  const LinearOperator apply = [&](const Eigen::VectorXd& x, Eigen::VectorXd* y) { *y = a * x; };
  Eigen::VectorXd x;
  KrylovReport report;
  EXPECT_EQ(BiCgStab(apply, b, 1e-14, 2, &x, &report).code(), StatusCode::kNotConverged);
  x.resize(0);
  EXPECT_EQ(Gmres(apply, b, 1e-14, 2, &x, &report).code(), StatusCode::kNotConverged);
}

}  // namespace
}  // namespace bpql
