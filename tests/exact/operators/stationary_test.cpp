#include "bpql/operators/stationary.hpp"

#include <gtest/gtest.h>

#include "bpql/delay/policy.hpp"
#include "random_cases.hpp"
#include "test_util.hpp"

namespace bpql {
namespace {

using testing::Tolerance;

SparseRowMatrix FromDense(const Eigen::MatrixXd& p) { return p.sparseView(); }

TEST(StationaryTest, TwoClosedClassesAndATransientState) {
  // 0 <-> 1 closed, 2 absorbing, 3 transient feeding both (1/4 to class {0,1}, 3/4 to {2}).
  Eigen::MatrixXd p(4, 4);
  p << 0.5, 0.5, 0, 0,  //
      1.0, 0, 0, 0,     //
      0, 0, 1.0, 0,     //
      0.25, 0, 0.75, 0;
  for (SolveMethod method : {SolveMethod::kDirect, SolveMethod::kIterative}) {
    StationaryOptions options;
    options.method = method;
    StationaryResult r;
    ASSERT_TRUE(StationaryDistribution(FromDense(p), options, &r).ok());
    EXPECT_EQ(r.classes.num_closed_classes(), 2);
    EXPECT_EQ(r.classes.num_transient, 1);
    EXPECT_EQ(r.classes.closed_class_of[3], -1);
    EXPECT_FALSE(r.irreducible);
    // From uniform: class {0,1} gets 1/2 + 1/4 * 1/4, split 2:1; state 2 gets 1/4 + 3/16.
    const double mass01 = 0.5 + 0.25 * 0.25;
    EXPECT_NEAR(r.distribution[0], mass01 * 2 / 3, Tolerance(1e-10));
    EXPECT_NEAR(r.distribution[1], mass01 / 3, Tolerance(1e-10));
    EXPECT_NEAR(r.distribution[2], 0.25 + 0.75 * 0.25, Tolerance(1e-10));
    EXPECT_NEAR(r.distribution[3], 0.0, Tolerance(1e-12));
  }
}

TEST(StationaryTest, DirectAndIterativeAgreeOnRandomAugmentedChains) {
  for (const auto& c : testing::MakeRandomCases(40, 3000, 1 << 30, 29)) {
    const auto b = testing::BuildCase(c);
    const SparseRowMatrix chain = AugmentedChain(b.mdp, b.space, b.policy);
    StationaryOptions direct, iterative;
    direct.method = SolveMethod::kDirect;
    iterative.method = SolveMethod::kIterative;
    StationaryResult rd, ri;
    ASSERT_TRUE(StationaryDistribution(chain, direct, &rd).ok());
    ASSERT_TRUE(StationaryDistribution(chain, iterative, &ri).ok());
    EXPECT_LE(rd.residual_l1, Tolerance(1e-12)) << c.Describe();
    EXPECT_NEAR(rd.distribution.sum(), 1.0, Tolerance(1e-12));
    EXPECT_GE(rd.distribution.minCoeff(), 0.0);
    EXPECT_LE((rd.distribution - ri.distribution).lpNorm<1>(), Tolerance(1e-10)) << c.Describe();
    EXPECT_EQ(rd.irreducible, ri.irreducible);
  }
}

TEST(StationaryTest, PeriodicChainIsHandled) {
  // A deterministic 3-cycle: the plain power method would oscillate; the lazy chain does not.
  Eigen::MatrixXd p = Eigen::MatrixXd::Zero(3, 3);
  p(0, 1) = p(1, 2) = p(2, 0) = 1.0;
  StationaryOptions options;
  options.method = SolveMethod::kIterative;
  StationaryResult r;
  ASSERT_TRUE(StationaryDistribution(FromDense(p), options, &r).ok());
  EXPECT_TRUE(r.irreducible);
  EXPECT_LE((r.distribution.array() - 1.0 / 3).abs().maxCoeff(), Tolerance(1e-12));
}

}  // namespace
}  // namespace bpql
