// The explicit engine is the operators of src/exact/operators wired together: each of its
// phases gives, bit for bit, what the operator it stands for gives when called directly on B,
// P̄_π and ρ (those operators are themselves checked against the dense reference).
#include <gtest/gtest.h>

#include "bpql/delay/policy.hpp"
#include "exact/verify/verify_engine.hpp"
#include "random_cases.hpp"
#include "test_util.hpp"

namespace bpql {
namespace {

TEST(ExplicitEngineTest, PhasesAreTheOperatorsCalledDirectly) {
  for (const auto& c : testing::MakeRandomCases(25, 1500, std::int64_t{1} << 40, 43)) {
    const auto b = testing::BuildCase(c);
    SCOPED_TRACE(c.Describe());
    for (WeightKind kind : {WeightKind::kStationary, WeightKind::kUniform}) {
      VerifyOptions o;
      o.delay = c.delay;
      o.alpha = c.alpha;
      o.engine = VerifyEngine::kExplicit;
      o.weight_kind = kind;
      VerifyRequest request;
      ASSERT_TRUE(BuildVerifyRequest(b.mdp, b.policy, o, &request).ok());
      VerifyResult r;
      const auto engine = ExplicitEngineEntry().create(request);
      ASSERT_TRUE(engine->Prepare(&r).ok());
      ASSERT_TRUE(engine->StationaryLaw(&r).ok());

      const SparseRowMatrix chain = AugmentedChain(b.mdp, b.space, b.policy);
      StationaryResult st;
      ASSERT_TRUE(StationaryDistribution(chain, o.stationary, &st).ok());
      EXPECT_EQ(r.stationary.distribution, st.distribution);
      EXPECT_EQ(r.stationary.irreducible, st.irreducible);

      r.weights = ProjectionWeights(kind, r.stationary.distribution, Eigen::VectorXd());
      ASSERT_TRUE(engine->BeliefStream(&r).ok());
      const RowMatrix belief = BeliefMatrix(b.mdp, b.space);
      const RowMatrix rewards = AugmentedRewards(b.mdp, belief);
      const BeliefProjection projection(belief, r.weights);
      EXPECT_EQ(r.gram.inverse, projection.gram_inverse().inverse);

      ASSERT_TRUE(engine->BetaValues(&r).ok());
      BetaValues bv;
      ASSERT_TRUE(SolveBetaValues(projection, chain, c.gamma, SoftPolicyReward(rewards, b.policy, c.alpha), o.iteration,
                                  &bv)
                      .ok());
      EXPECT_EQ(r.beta_values.direct, bv.direct);
      EXPECT_EQ(r.beta_values.iterated, bv.iterated);
      EXPECT_EQ(r.beta_values.iterations, bv.iterations);

      ASSERT_TRUE(engine->Evaluation(&r).ok());
      AugmentedEvaluation ev;
      ASSERT_TRUE(EvaluateAugmentedPolicy(b.mdp, b.space, chain, rewards, b.policy, c.alpha, o.solve, &ev).ok());
      EXPECT_EQ(r.augmented.values, ev.values);
      EXPECT_EQ(r.augmented.q, ev.q);
      // The beta values' soft reward is the evaluation's.
      EXPECT_EQ(SoftPolicyReward(rewards, b.policy, c.alpha), ev.soft_reward);
      EXPECT_EQ(r.beta_values_least_squares, projection.Coefficients(ev.values));

      ASSERT_TRUE(engine->BetaQProjected(&r).ok());
      BetaQValues bq;
      ASSERT_TRUE(
          SolveBetaQProjected(b.mdp, b.space, belief, rewards, b.policy, r.weights, c.alpha, o.iteration, &bq).ok());
      EXPECT_EQ(r.beta_q_projected.direct, bq.direct);

      ASSERT_TRUE(engine->BetaQSampled(&r).ok());
      SampledBetaQ sq;
      ASSERT_TRUE(SolveBetaQSampled(b.mdp, b.space, b.policy, st.distribution, c.alpha, &sq).ok());
      EXPECT_EQ(r.beta_q_sampled.weight, sq.weight);
      for (Eigen::Index s = 0; s < sq.q.rows(); ++s)
        for (Eigen::Index a = 0; a < sq.q.cols(); ++a)
          if (sq.weight(s, a) > 0.0) {
            EXPECT_EQ(r.beta_q_sampled.q(s, a), sq.q(s, a));
          }

      ASSERT_TRUE(engine->Contraction(&r).ok());
      const ContractionCheck check = CheckContraction(projection, chain, c.gamma, bv.m);
      EXPECT_EQ(r.contraction.bounded, check.bounded);
      if (check.bounded) {
        EXPECT_EQ(r.contraction.modulus, check.modulus);
      }
      EXPECT_EQ(r.contraction.spectral_radius, check.spectral_radius);

      ASSERT_TRUE(engine->Residuals(&r).ok());
      EXPECT_EQ(r.residual_w_norm, projection.WNorm(ev.values - belief * bv.direct));
      EXPECT_EQ(r.projection_w_error, projection.WNorm(ev.values - projection.Apply(ev.values)));
      const RowMatrix q_residual = ev.q - belief * bq.direct;
      EXPECT_EQ(r.q_residual_w_norm, WPolicyNorm(q_residual, r.weights, b.policy));
    }
  }
}

TEST(ExplicitEngineTest, TakesEveryDelayAndTimesNoPhase) {
  for (int d = 0; d < 3; ++d) EXPECT_TRUE(ExplicitEngineEntry().takes_delay(d).ok());
  testing::BuiltCase b;
  ASSERT_TRUE(MakeToyMdp("two-state", 0.9, &b.mdp).ok());
  ASSERT_TRUE(AugmentedSpace::Create(2, 2, 0, &b.space).ok());
  b.policy = SoftmaxPolicy(b.space, 1, 1.0);
  VerifyOptions o;
  o.engine = VerifyEngine::kExplicit;
  VerifyResult r;
  ASSERT_TRUE(RunVerify(b.mdp, b.policy, o, &r).ok());
  EXPECT_EQ(r.engine, "explicit");
  EXPECT_EQ(r.threads, "1 thread");
  EXPECT_TRUE(r.phase_seconds.empty());
  EXPECT_TRUE(r.modulus_exact);
}

}  // namespace
}  // namespace bpql
