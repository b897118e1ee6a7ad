// The aux-belief matrix B_n (include/bpql/delay/aux_belief.hpp) over random Garnets and every
// n in 0..d: rows sum to 1, B_0 = B, B_d = I, B = B_n B^(n), P̄_a B_n = B_n P̄^(n)_a, and the
// entries against a brute-force dense rollout over every path of the d - n hidden steps.
#include "bpql/delay/aux_belief.hpp"

#include <gtest/gtest.h>

#include <vector>

#include "random_cases.hpp"
#include "test_util.hpp"

namespace bpql {
namespace {

using testing::Tolerance;

// B_n densely: for each (x, a_1..a_d), every path x -> s_1 -> ... -> s_{d-n} adds its
// probability to the column (s_{d-n}, a_{d-n+1}..a_d). Shares no code with the library.
Eigen::MatrixXd BruteForceAuxBelief(const FiniteMdp& mdp, int d, int aux) {
  const int n = mdp.num_states, m = mdp.num_actions;
  long long windows = 1, aux_windows = 1, paths = 1;
  for (int k = 0; k < d; ++k) windows *= m;
  for (int k = 0; k < aux; ++k) aux_windows *= m;
  for (int k = 0; k < d - aux; ++k) paths *= n;
  std::vector<Eigen::MatrixXd> p(m);
  for (int a = 0; a < m; ++a) p[a] = Eigen::MatrixXd(mdp.P(a));
  Eigen::MatrixXd out = Eigen::MatrixXd::Zero(n * windows, n * aux_windows);
  for (long long i = 0; i < n * windows; ++i) {
    const int x = static_cast<int>(i / windows);
    std::vector<int> acts(d);
    long long w = i % windows;
    for (int k = d - 1; k >= 0; --k, w /= m) acts[k] = static_cast<int>(w % m);
    long long suffix = 0;
    for (int k = d - aux; k < d; ++k) suffix = suffix * m + acts[k];
    for (long long path = 0; path < paths; ++path) {
      long long code = path;
      double prob = 1.0;
      int s = x;
      for (int k = 0; k < d - aux; ++k, code /= n) {
        const int next = static_cast<int>(code % n);
        prob *= p[acts[k]](s, next);
        s = next;
      }
      out(i, s * aux_windows + suffix) += prob;
    }
  }
  return out;
}

TEST(AuxBeliefTest, PropertiesOverRandomGarnetsAndEveryAuxiliaryDelay) {
  int checked = 0;
  for (const auto& c : testing::MakeRandomCases(30, 400, 200000, 31)) {
    SCOPED_TRACE(c.Describe());
    const testing::BuiltCase b = testing::BuildCase(c);
    const RowMatrix belief = BeliefMatrix(b.mdp, b.space);
    for (int n = 0; n <= c.delay; ++n) {
      SCOPED_TRACE(fmt::format("aux delay {}", n));
      AugmentedSpace aux;
      SparseRowMatrix bn;
      ASSERT_TRUE(AuxBeliefMatrix(b.mdp, b.space, n, &aux, &bn).ok());
      ASSERT_EQ(aux.delay(), n);
      ASSERT_EQ(bn.rows(), b.space.size());
      ASSERT_EQ(bn.cols(), aux.size());
      const Eigen::MatrixXd dense(bn);
      // Rows are probability laws (1e-12: products of d - n stochastic rows).
      EXPECT_LT((dense.rowwise().sum().array() - 1.0).abs().maxCoeff(), Tolerance(1e-12));
      EXPECT_GE(dense.minCoeff(), 0.0);
      // Against the brute-force rollout (1e-13: the same sums in another order).
      EXPECT_LT((dense - BruteForceAuxBelief(b.mdp, c.delay, n)).cwiseAbs().maxCoeff(), Tolerance(1e-13));
      // Chapman–Kolmogorov: B = B_n B^(n).
      const RowMatrix inner = BeliefMatrix(b.mdp, aux);
      EXPECT_LT((dense * Eigen::MatrixXd(inner) - Eigen::MatrixXd(belief)).cwiseAbs().maxCoeff(), Tolerance(1e-12));
      // The next n-belief is the current one moved by the n-delayed MDP.
      for (int a = 0; a < c.m; ++a) {
        const Eigen::MatrixXd left = Eigen::MatrixXd(AugmentedActionMatrix(b.mdp, b.space, a)) * dense;
        const Eigen::MatrixXd right = dense * Eigen::MatrixXd(AugmentedActionMatrix(b.mdp, aux, a));
        EXPECT_LT((left - right).cwiseAbs().maxCoeff(), Tolerance(1e-12)) << "action " << a;
      }
      if (n == 0) {
        EXPECT_EQ((dense - Eigen::MatrixXd(belief)).cwiseAbs().maxCoeff(), 0.0);
      }
      if (n == c.delay) {
        EXPECT_EQ((dense - Eigen::MatrixXd::Identity(dense.rows(), dense.cols())).cwiseAbs().maxCoeff(), 0.0);
      }
      ++checked;
    }
  }
  EXPECT_GE(checked, 60);
}

TEST(AuxBeliefTest, AuxiliaryDelayOutsideZeroToDelayIsRefused) {
  FiniteMdp mdp;
  ASSERT_TRUE(MakeGarnet(4, 2, 2, 3, 0.9, &mdp).ok());
  AugmentedSpace space, aux;
  ASSERT_TRUE(AugmentedSpace::Create(4, 2, 2, &space).ok());
  SparseRowMatrix bn;
  for (int n : {-1, 3}) {
    const Status s = AuxBeliefMatrix(mdp, space, n, &aux, &bn);
    EXPECT_EQ(s.code(), StatusCode::kInvalidArgument);
    EXPECT_NE(s.message().find("--aux-delay"), std::string::npos) << s.message();
  }
}

TEST(AuxBeliefTest, MemoryEstimateGrowsWithTheRolloutAndCoversTheEntries) {
  AugmentedSpace space;
  ASSERT_TRUE(AugmentedSpace::Create(50, 3, 6, &space).ok());
  const MemoryEstimate far = EstimateAuxBeliefMemory(space, 0, 5), near = EstimateAuxBeliefMemory(space, 6, 5);
  // n = d: one entry a row (12 bytes) plus the row pointers, at least.
  EXPECT_GE(near.bytes, static_cast<std::uint64_t>(space.size() * 16));
  EXPECT_GT(far.bytes, near.bytes);
}

}  // namespace
}  // namespace bpql
