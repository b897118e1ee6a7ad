#include "bpql/operators/matrix_free.hpp"

#include <gtest/gtest.h>

#include <tuple>

#include "bpql/support/parallel.hpp"
#include "bpql/delay/policy.hpp"
#include "random_cases.hpp"
#include "test_util.hpp"

namespace bpql {
namespace {

using testing::Tolerance;

TEST(AugmentedOperatorsTest, AgreeWithTheExplicitMatrices) {
  int checked = 0;
  for (const auto& c : testing::MakeRandomCases(60, 5000, std::int64_t{1} << 40, 31)) {
    if (c.delay == 0) continue;
    ++checked;
    const auto b = testing::BuildCase(c);
    SCOPED_TRACE(c.Describe());
    const RowMatrix belief = BeliefMatrix(b.mdp, b.space);
    const SparseRowMatrix chain = AugmentedChain(b.mdp, b.space, b.policy);
    const AugmentedOperators ops(b.mdp, b.space, b.policy);
    Rng rng(c.seed);
    Eigen::VectorXd v(c.n), x(b.space.size()), y(b.space.size()), out;
    for (auto& e : v) e = rng.Normal();
    for (auto& e : x) e = rng.Normal();
    for (auto& e : y) e = rng.Uniform();
    const double tol = Tolerance(1e-12);
    ops.ApplyBelief(v, &out);
    EXPECT_LE((out - belief * v).cwiseAbs().maxCoeff(), tol * (1 + v.cwiseAbs().sum()));
    ops.ApplyBeliefTranspose(x, &out);
    EXPECT_LE((out - belief.transpose() * x).cwiseAbs().maxCoeff(), tol * (1 + x.cwiseAbs().sum()));
    ops.ApplyChain(x, &out);
    EXPECT_LE((out - chain * x).cwiseAbs().maxCoeff(), tol * (1 + x.cwiseAbs().maxCoeff()));
    ops.ApplyChainTranspose(x, &out);
    EXPECT_LE((out - chain.transpose() * x).cwiseAbs().maxCoeff(), tol * (1 + x.cwiseAbs().sum()));
    RowMatrix all, single;
    ops.ApplyAllActionTransitions(x, &all);
    for (int a = 0; a < c.m; ++a) {
      ApplyAugmentedActionTransition(b.mdp, b.space, a, RowMatrix(x), &single);
      EXPECT_LE((all.col(a) - single.col(0)).cwiseAbs().maxCoeff(), tol * (1 + x.cwiseAbs().maxCoeff()));
      Eigen::VectorXd one;
      ops.ApplyActionTransition(a, x, &one);
      EXPECT_LE((one - single.col(0)).cwiseAbs().maxCoeff(), tol * (1 + x.cwiseAbs().maxCoeff()));
    }
    for (int k = 1; k <= 5; ++k) {  // the k-column trees (specialised for 2..4) against column by column
      const Eigen::MatrixXd vk = Eigen::MatrixXd::Random(c.n, k);
      const RowMatrix xk = RowMatrix::Random(b.space.size(), k);
      RowMatrix bk;
      Eigen::MatrixXd btk;
      ops.ApplyBelief(vk, &bk);
      ops.ApplyBeliefTranspose(xk, &btk);
      EXPECT_LE((bk - belief * vk).cwiseAbs().maxCoeff(), tol * (1 + vk.cwiseAbs().sum()));
      EXPECT_LE((btk - belief.transpose() * xk).cwiseAbs().maxCoeff(), tol * (1 + xk.cwiseAbs().sum()));
    }
    const Eigen::MatrixXd gram = ops.BeliefGram(y);
    const Eigen::MatrixXd expected = belief.transpose() * y.asDiagonal() * belief;
    EXPECT_LE((gram - expected).cwiseAbs().maxCoeff(), tol * (1 + y.sum()));
  }
  EXPECT_GE(checked, 30);
}

TEST(AugmentedOperatorsTest, ChainTransposeIsTheAdjointOfChain) {
  // <P̄ᵀx, y> = <x, P̄ y> without any explicit matrix, at a size where forming P̄ is avoided.
  FiniteMdp mdp;
  ASSERT_TRUE(MakeGarnet(20, 3, 4, 5, 0.9, &mdp).ok());
  AugmentedSpace space;
  ASSERT_TRUE(AugmentedSpace::Create(20, 3, 6, &space).ok());
  const RowMatrix policy = SoftmaxPolicy(space, 2, 1.0);
  const AugmentedOperators ops(mdp, space, policy);
  Rng rng(3);
  Eigen::VectorXd x(space.size()), y(space.size()), px, pty, v(20), bv, btx;
  for (auto& e : x) e = rng.Normal();
  for (auto& e : y) e = rng.Normal();
  for (auto& e : v) e = rng.Normal();
  ops.ApplyChain(y, &px);
  ops.ApplyChainTranspose(x, &pty);
  EXPECT_NEAR(pty.dot(y), x.dot(px), Tolerance(1e-9) * x.norm() * y.norm());
  ops.ApplyBelief(v, &bv);
  ops.ApplyBeliefTranspose(x, &btx);
  EXPECT_NEAR(btx.dot(v), x.dot(bv), Tolerance(1e-9) * x.norm() * v.norm());
  // B 1 = 1 and P̄ 1 = 1: stochastic rows.
  ops.ApplyBelief(Eigen::VectorXd::Ones(20), &bv);
  EXPECT_LE((bv.array() - 1.0).abs().maxCoeff(), Tolerance(1e-12));
  ops.ApplyChain(Eigen::VectorXd::Ones(space.size()), &px);
  EXPECT_LE((px.array() - 1.0).abs().maxCoeff(), Tolerance(1e-12));
}

// Every operator gives the same bits on 1, 2 and 4 threads (4 is more than this machine's
// cores): each output entry is summed in one order whatever the tiling and whoever runs a
// tile. Sizes above the one-thread cut-off (j > 4096), with tiles of every length, d = 6 and 8.
TEST(AugmentedOperatorsTest, ResultsDoNotDependOnTheThreadCount) {
  for (const auto& [n, m, d] : {std::tuple{20, 3, 6}, std::tuple{12, 2, 10}, std::tuple{30, 3, 8}}) {
    FiniteMdp mdp;
    ASSERT_TRUE(MakeGarnet(n, m, 4, 7, 0.9, &mdp).ok());
    AugmentedSpace space;
    ASSERT_TRUE(AugmentedSpace::Create(n, m, d, &space).ok());
    const RowMatrix policy = SoftmaxPolicy(space, 5, 1.0);
    Rng rng(11);
    Eigen::VectorXd x(space.size()), v(n);
    for (auto& e : x) e = rng.Normal();
    for (auto& e : v) e = rng.Normal();
    Eigen::MatrixXd v3(n, 3);
    for (Eigen::Index k = 0; k < v3.size(); ++k) v3.data()[k] = rng.Normal();
    RowMatrix x3(space.size(), 3);
    for (Eigen::Index k = 0; k < x3.size(); ++k) x3.data()[k] = rng.Normal();
    struct Outputs {
      Eigen::VectorXd chain, chain_t, belief, belief_t, action;
      RowMatrix all_actions, belief3;
      Eigen::MatrixXd belief3_t;
    };
    auto apply_all = [&](int threads) {
      const ScopedParallelThreads scope(threads);  // this iteration\'s count, on this thread
      ResetParallelCounters();
      const AugmentedOperators ops(mdp, space, policy);
      Outputs o;
      ops.ApplyChain(x, &o.chain);
      ops.ApplyChainTranspose(x, &o.chain_t);
      ops.ApplyBelief(v, &o.belief);
      ops.ApplyBeliefTranspose(x, &o.belief_t);
      ops.ApplyActionTransition(1, x, &o.action);
      ops.ApplyAllActionTransitions(x, &o.all_actions);
      ops.ApplyBelief(v3, &o.belief3);
      ops.ApplyBeliefTranspose(x3, &o.belief3_t);
      if (threads > 1) {
        EXPECT_GT(GetParallelCounters().loops, 0) << threads << " threads: nothing was shared";
      }
      return o;
    };
    const Outputs one = apply_all(1);
    for (int threads : {2, 4}) {
      const Outputs many = apply_all(threads);
      SCOPED_TRACE(::testing::Message() << "n " << n << " m " << m << " d " << d << ", " << threads << " threads");
      EXPECT_EQ(one.chain, many.chain);
      EXPECT_EQ(one.chain_t, many.chain_t);
      EXPECT_EQ(one.belief, many.belief);
      EXPECT_EQ(one.belief_t, many.belief_t);
      EXPECT_EQ(one.action, many.action);
      EXPECT_EQ(one.all_actions, many.all_actions);
      EXPECT_EQ(one.belief3, many.belief3);
      EXPECT_EQ(one.belief3_t, many.belief3_t);
    }
  }
}

}  // namespace
}  // namespace bpql
