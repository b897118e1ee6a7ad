// The matrix-free engine against the explicit one (itself checked against the dense
// reference), over random Garnets with d >= 1 and every kind of weights.
#include <gtest/gtest.h>

#include "bpql/operators/matrix_free.hpp"
#include "bpql/support/parallel.hpp"
#include "bpql/delay/policy.hpp"
#include "bpql/verify/verify.hpp"
#include "exact/verify/verify_engine.hpp"
#include "random_cases.hpp"
#include "test_util.hpp"

namespace bpql {
namespace {

using testing::MaxAbsDifference;
using testing::Tolerance;

VerifyResult RunEngine(const testing::BuiltCase& b, double alpha, VerifyEngine engine, WeightKind weights) {
  VerifyOptions options;
  options.delay = b.space.delay();
  options.alpha = alpha;
  options.engine = engine;
  options.weight_kind = weights;
  options.modulus_iterations = 2000;
  options.modulus_tolerance = 1e-13;
  VerifyResult r;
  const Status st = RunVerify(b.mdp, b.policy, options, &r);
  EXPECT_TRUE(st.ok()) << st.message();
  return r;
}

TEST(VerifyMatrixFreeTest, AgreesWithTheExplicitEngine) {
  int compared = 0;
  for (const auto& c : testing::MakeRandomCases(50, 3000, std::int64_t{1} << 40, 37, 2)) {
    if (c.delay == 0) continue;
    const auto b = testing::BuildCase(c);
    SCOPED_TRACE(c.Describe());
    for (WeightKind weights : {WeightKind::kStationary, WeightKind::kUniform}) {
      const VerifyResult e = RunEngine(b, c.alpha, VerifyEngine::kExplicit, weights);
      const VerifyResult f = RunEngine(b, c.alpha, VerifyEngine::kMatrixFree, weights);
      EXPECT_EQ(f.engine, "matrix-free");
      EXPECT_EQ(e.stationary.irreducible, f.stationary.irreducible);
      EXPECT_EQ(e.stationary.classes.num_transient, f.stationary.classes.num_transient);
      if (!e.stationary.irreducible) continue;
      ++compared;
      const double scale = 1.0 + e.augmented.values.cwiseAbs().maxCoeff();
      const double tol = Tolerance(1e-8) * scale;
      EXPECT_LE(MaxAbsDifference(e.stationary.distribution, f.stationary.distribution), Tolerance(1e-10));
      EXPECT_LE(MaxAbsDifference(e.augmented.values, f.augmented.values), tol);
      EXPECT_LE(MaxAbsDifference(e.augmented.q, f.augmented.q), tol);
      EXPECT_LE(MaxAbsDifference(e.beta_values.direct, f.beta_values.direct), tol);
      EXPECT_LE(MaxAbsDifference(e.beta_values_least_squares, f.beta_values_least_squares), tol);
      EXPECT_LE(MaxAbsDifference(e.beta_q_projected.direct, f.beta_q_projected.direct), tol);
      EXPECT_LE(MaxAbsDifference(e.beta_q_sampled.q, f.beta_q_sampled.q), tol);
      EXPECT_NEAR(e.contraction.spectral_radius, f.contraction.spectral_radius, Tolerance(1e-8));
      // The power method approaches the exact norm from below.
      EXPECT_LE(f.contraction.modulus, e.contraction.modulus * (1 + Tolerance(1e-9)));
      // Its accuracy depends on the gap below the top singular value: tight with stationary
      // weights (the top one is γ, on the constants), looser with uniform ones.
      const double rel = weights == WeightKind::kStationary ? 1e-7 : 2e-3;
      EXPECT_NEAR(f.contraction.modulus, e.contraction.modulus, Tolerance(rel) * e.contraction.modulus);
      EXPECT_NEAR(e.residual_w_norm, f.residual_w_norm, tol);
      EXPECT_NEAR(e.projection_w_error, f.projection_w_error, tol);
      EXPECT_NEAR(e.q_residual_w_norm, f.q_residual_w_norm, tol);
    }
  }
  EXPECT_GE(compared, 40);
}

// The whole matrix-free verification on 1 and on 4 threads (more than this machine's cores):
// the same results to rounding (the belief stream's Gram blocks are summed per part of the
// observed states, one part per thread, so the last bits may differ), at a size where every
// loop is shared (j = 30 · 3^7 = 65,610).
TEST(VerifyMatrixFreeTest, FourThreadsGiveTheOneThreadResults) {
  FiniteMdp mdp;
  ASSERT_TRUE(MakeGarnet(30, 3, 4, 9, 0.9, &mdp).ok());
  AugmentedSpace space;
  ASSERT_TRUE(AugmentedSpace::Create(30, 3, 7, &space).ok());
  const RowMatrix policy = SoftmaxPolicy(space, 4, 1.0);
  VerifyOptions options;
  options.delay = 7;
  options.alpha = 0.1;
  options.engine = VerifyEngine::kMatrixFree;
  VerifyResult r[2];
  for (int k = 0; k < 2; ++k) {
    options.threads = k == 0 ? 1 : 4;  // the request's own count (VerifyOptions::threads)
    const Status st = RunVerify(mdp, policy, options, &r[k]);
    ASSERT_TRUE(st.ok()) << st.message();
  }
  EXPECT_NE(r[0].threads.find("1 thread"), std::string::npos) << r[0].threads;
  EXPECT_NE(r[1].threads.find("4 threads"), std::string::npos) << r[1].threads;
  const double scale = 1.0 + r[0].augmented.values.cwiseAbs().maxCoeff();
  const double tol = Tolerance(1e-9) * scale;
  EXPECT_LE(MaxAbsDifference(r[0].stationary.distribution, r[1].stationary.distribution), Tolerance(1e-12));
  EXPECT_LE(MaxAbsDifference(r[0].augmented.values, r[1].augmented.values), tol);
  EXPECT_LE(MaxAbsDifference(r[0].beta_values.direct, r[1].beta_values.direct), tol);
  EXPECT_LE(MaxAbsDifference(r[0].beta_q_projected.direct, r[1].beta_q_projected.direct), tol);
  EXPECT_LE(MaxAbsDifference(r[0].beta_q_sampled.q, r[1].beta_q_sampled.q), tol);
  EXPECT_NEAR(r[0].contraction.modulus, r[1].contraction.modulus, Tolerance(1e-9));
  EXPECT_NEAR(r[0].residual_w_norm, r[1].residual_w_norm, tol);
}

// The same request on the same thread count gives the same bits on every run, whichever
// thread takes which part of the belief stream (per-thread sums fed by a thread taking the
// next observed state differed from run to run at 2 threads, in the last bits).
TEST(VerifyMatrixFreeTest, RunsWithTheSameThreadCountAreBitIdentical) {
  FiniteMdp mdp;
  ASSERT_TRUE(MakeGarnet(30, 3, 4, 5, 0.9, &mdp).ok());
  AugmentedSpace space;
  ASSERT_TRUE(AugmentedSpace::Create(30, 3, 5, &space).ok());
  const RowMatrix policy = SoftmaxPolicy(space, 1, 1.0);
  VerifyOptions options;
  options.delay = 5;
  options.engine = VerifyEngine::kMatrixFree;
  for (int threads : {2, 3}) {
    options.threads = threads;
    VerifyResult first;
    ASSERT_TRUE(RunVerify(mdp, policy, options, &first).ok());
    for (int run = 0; run < 6; ++run) {
      VerifyResult again;
      ASSERT_TRUE(RunVerify(mdp, policy, options, &again).ok());
      SCOPED_TRACE(std::to_string(threads) + " threads, run " + std::to_string(run));
      EXPECT_TRUE(again.gram.inverse == first.gram.inverse);
      EXPECT_TRUE(again.augmented.values == first.augmented.values);
      EXPECT_TRUE(again.beta_values.direct == first.beta_values.direct);
      EXPECT_TRUE(again.beta_q_projected.direct == first.beta_q_projected.direct);
      EXPECT_TRUE(again.beta_q_sampled.q.cwiseEqual(first.beta_q_sampled.q).count() +
                      (again.beta_q_sampled.q.array().isNaN() && first.beta_q_sampled.q.array().isNaN()).count() ==
                  first.beta_q_sampled.q.size());
      EXPECT_EQ(again.contraction.modulus, first.contraction.modulus);
    }
  }
}

TEST(VerifyMatrixFreeTest, ClassAnalysisWithoutTheChainMatchesTarjanOnIt) {
  // Full-support policies take the union-graph shortcut; policies with zeros the implicit
  // Tarjan. Both must match Tarjan on the explicit P̄_π.
  for (const auto& c : testing::MakeRandomCases(40, 2000, std::int64_t{1} << 40, 41)) {
    if (c.delay == 0) continue;
    auto b = testing::BuildCase(c);
    SCOPED_TRACE(c.Describe());
    for (int variant = 0; variant < 2; ++variant) {
      if (variant == 1)  // make some actions impossible: keep the argmax only on every third row
        for (std::int64_t i = 0; i < b.space.size(); i += 3) {
          Eigen::Index best;
          b.policy.row(i).maxCoeff(&best);
          b.policy.row(i).setZero();
          b.policy(i, best) = 1.0;
        }
      const ChainClasses implicit = AnalyzeAugmentedChainClasses(b.mdp, b.space, b.policy);
      const ChainClasses explicit_classes = AnalyzeChainClasses(AugmentedChain(b.mdp, b.space, b.policy));
      EXPECT_EQ(implicit.num_closed_classes(), explicit_classes.num_closed_classes());
      EXPECT_EQ(implicit.num_transient, explicit_classes.num_transient);
      // Same partition (class labels may differ): transient sets equal, and two states
      // share a class in one iff they do in the other.
      std::vector<int> map(explicit_classes.num_closed_classes(), -1);
      for (std::int64_t i = 0; i < b.space.size(); ++i) {
        const int x = explicit_classes.closed_class_of[i], y = implicit.closed_class_of[i];
        ASSERT_EQ(x < 0, y < 0);
        if (x < 0) continue;
        if (map[x] < 0) map[x] = y;
        EXPECT_EQ(map[x], y);
      }
    }
  }
}


// File weights (positive, not uniform) reach both engines through the request: the same
// beta values and residuals, and the weights reported are the file's.
TEST(VerifyMatrixFreeTest, FileWeightsAgreeWithTheExplicitEngine) {
  int compared = 0;
  for (const auto& c : testing::MakeRandomCases(15, 2000, std::int64_t{1} << 40, 47, 2)) {
    if (c.delay == 0) continue;
    const auto b = testing::BuildCase(c);
    SCOPED_TRACE(c.Describe());
    Rng rng(c.seed);
    Eigen::VectorXd w(b.space.size());
    for (auto& x : w) x = rng.Uniform(0.5, 1.5);
    w /= w.sum();
    VerifyResult r[2];
    const VerifyEngine engines[2] = {VerifyEngine::kExplicit, VerifyEngine::kMatrixFree};
    for (int k = 0; k < 2; ++k) {
      VerifyOptions options;
      options.delay = c.delay;
      options.alpha = c.alpha;
      options.engine = engines[k];
      options.weight_kind = WeightKind::kFile;
      options.weight_source = "weights.json";
      options.file_weights = w;
      const Status st = RunVerify(b.mdp, b.policy, options, &r[k]);
      ASSERT_TRUE(st.ok()) << st.message();
      EXPECT_EQ(r[k].weights, w);
      EXPECT_EQ(r[k].weight_source, "weights.json");
    }
    if (!r[0].stationary.irreducible) continue;
    ++compared;
    const double tol = Tolerance(1e-8) * (1.0 + r[0].augmented.values.cwiseAbs().maxCoeff());
    EXPECT_LE(MaxAbsDifference(r[0].beta_values.direct, r[1].beta_values.direct), tol);
    EXPECT_LE(MaxAbsDifference(r[0].beta_q_projected.direct, r[1].beta_q_projected.direct), tol);
    EXPECT_NEAR(r[0].residual_w_norm, r[1].residual_w_norm, tol);
    EXPECT_NEAR(r[0].q_residual_w_norm, r[1].q_residual_w_norm, tol);
  }
  EXPECT_GE(compared, 8);
}

TEST(VerifyMatrixFreeTest, NeedsADelayAndReportsItsMethods) {
  EXPECT_FALSE(MatrixFreeEngineEntry().takes_delay(0).ok());
  EXPECT_TRUE(MatrixFreeEngineEntry().takes_delay(1).ok());
  testing::BuiltCase b;
  ASSERT_TRUE(MakeToyMdp("two-state", 0.9, &b.mdp).ok());
  ASSERT_TRUE(AugmentedSpace::Create(2, 2, 2, &b.space).ok());
  b.policy = SoftmaxPolicy(b.space, 1, 1.0);
  VerifyOptions options;
  options.delay = 2;
  options.engine = VerifyEngine::kMatrixFree;
  VerifyResult chosen;
  ASSERT_TRUE(RunVerify(b.mdp, b.policy, options, &chosen).ok());
  EXPECT_EQ(chosen.engine, "matrix-free");
  EXPECT_FALSE(chosen.modulus_exact);  // a power-method estimate
  EXPECT_EQ(chosen.phase_seconds.size(), static_cast<std::size_t>(kVerifyPhaseCount));
  options.delay = 0;
  ASSERT_TRUE(AugmentedSpace::Create(2, 2, 0, &b.space).ok());
  b.policy = SoftmaxPolicy(b.space, 1, 1.0);
  EXPECT_EQ(RunVerify(b.mdp, b.policy, options, &chosen).message(), "--engine matrix-free: needs --delay >= 1");
}

}  // namespace
}  // namespace bpql
