#include "bpql/krylov.hpp"

#include <gtest/gtest.h>

#include "bpql/random.hpp"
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
