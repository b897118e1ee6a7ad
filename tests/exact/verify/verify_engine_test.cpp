// The engine seam: the registry, the shared memory term, and both engines driven phase by
// phase through the one interface, their results compared after every phase.
#include "exact/verify/verify_engine.hpp"

#include <gtest/gtest.h>

#include <set>
#include <string>

#include "bpql/delay/policy.hpp"
#include "random_cases.hpp"
#include "test_util.hpp"

namespace bpql {
namespace {

using testing::MaxAbsDifference;
using testing::Tolerance;

TEST(VerifyEngineRegistryTest, EveryEngineIsRegisteredOnceUnderItsName) {
  const VerifyEngineEntry& e = FindVerifyEngine(VerifyEngine::kExplicit);
  const VerifyEngineEntry& f = FindVerifyEngine(VerifyEngine::kMatrixFree);
  EXPECT_EQ(e.id, VerifyEngine::kExplicit);
  EXPECT_EQ(f.id, VerifyEngine::kMatrixFree);
  EXPECT_EQ(std::string(e.name), "explicit");
  EXPECT_EQ(std::string(f.name), "matrix-free");
  EXPECT_EQ(&ExplicitEngineEntry(), &e);
  EXPECT_EQ(&MatrixFreeEngineEntry(), &f);
  EXPECT_DEATH(FindVerifyEngine(VerifyEngine::kAuto), "no verify engine");
}

TEST(VerifyEngineRegistryTest, DelaysEachEngineTakes) {
  for (int d = 0; d < 4; ++d) {
    EXPECT_TRUE(FindVerifyEngine(VerifyEngine::kExplicit).takes_delay(d).ok());
    EXPECT_EQ(FindVerifyEngine(VerifyEngine::kMatrixFree).takes_delay(d).ok(), d >= 1);
  }
  EXPECT_EQ(FindVerifyEngine(VerifyEngine::kMatrixFree).takes_delay(0).message(),
            "--engine matrix-free: needs --delay >= 1");
}

// The dense n x n term is shared: 8 n² (12 + 5m + partial blocks) bytes, and each engine's
// estimate is at least it (the explicit one with no partial blocks, the matrix-free one with
// one per action and thread), and EstimateVerifyMemory is the registry's estimate.
TEST(VerifyEngineRegistryTest, EstimatesShareTheDenseTerm) {
  for (const auto& c : testing::MakeRandomCases(20, 1 << 20, std::int64_t{1} << 60, 29)) {
    if (c.delay == 0) continue;
    AugmentedSpace space;
    ASSERT_TRUE(AugmentedSpace::Create(c.n, c.m, c.delay, &space).ok());
    const double n = c.n, m = c.m;
    EXPECT_EQ(DenseWorkBytes(space, 0.0), 8.0 * n * n * (12.0 + 5.0 * m));
    EXPECT_EQ(DenseWorkBytes(space, 3.0), 8.0 * n * n * (15.0 + 5.0 * m));
    for (VerifyEngine id : {VerifyEngine::kExplicit, VerifyEngine::kMatrixFree}) {
      const MemoryEstimate registry = FindVerifyEngine(id).estimate_memory(c.branching, space, VerifyOptions{});
      const MemoryEstimate pub = EstimateVerifyMemory(c.branching, space, id);
      EXPECT_EQ(registry.bytes, pub.bytes);
      EXPECT_EQ(registry.breakdown, pub.breakdown);
      EXPECT_GE(static_cast<double>(registry.bytes), DenseWorkBytes(space, 0.0));
      EXPECT_NE(registry.breakdown.find("dense n x n work"), std::string::npos);
    }
    // kAuto has always counted as the explicit engine.
    EXPECT_EQ(EstimateVerifyMemory(c.branching, space, VerifyEngine::kAuto).bytes,
              EstimateVerifyMemory(c.branching, space, VerifyEngine::kExplicit).bytes);
  }
}

// One engine, driven by the test as RunVerify drives it.
struct Driven {
  VerifyRequest request;
  std::unique_ptr<VerifyEnginePhases> engine;
  VerifyResult result;
};

void Start(const testing::BuiltCase& b, double alpha, VerifyEngine id, WeightKind weights, Driven* d) {
  VerifyOptions o;
  o.delay = b.space.delay();
  o.alpha = alpha;
  o.engine = id;
  o.weight_kind = weights;
  o.modulus_iterations = 2000;
  o.modulus_tolerance = 1e-13;
  ASSERT_TRUE(BuildVerifyRequest(b.mdp, b.policy, o, &d->request).ok());
  d->engine = FindVerifyEngine(id).create(d->request);
  d->result.space = d->request.space();
}

// Both engines through the same phases on random small cases: after every phase, what it
// filled agrees to the stated tolerance (1e-8 relative to max |V̄| for values, 1e-10 for ρ,
// the Gram pseudo-inverse to 1e-8 relative to its largest entry; the power-method modulus
// from below, within 1e-7 with stationary weights and 2e-3 with uniform ones).
TEST(VerifyEngineTest, BothEnginesAgreePhaseByPhase) {
  int compared = 0;
  for (const auto& c : testing::MakeRandomCases(30, 2000, std::int64_t{1} << 40, 31, 2)) {
    if (c.delay == 0) continue;
    const auto b = testing::BuildCase(c);
    SCOPED_TRACE(c.Describe());
    for (WeightKind weights : {WeightKind::kStationary, WeightKind::kUniform}) {
      Driven e, f;
      Start(b, c.alpha, VerifyEngine::kExplicit, weights, &e);
      Start(b, c.alpha, VerifyEngine::kMatrixFree, weights, &f);
      ASSERT_TRUE(e.engine && f.engine);
      VerifyResult& re = e.result;
      VerifyResult& rf = f.result;
      ASSERT_TRUE(e.engine->Prepare(&re).ok());
      ASSERT_TRUE(f.engine->Prepare(&rf).ok());
      ASSERT_TRUE(e.engine->StationaryLaw(&re).ok());
      ASSERT_TRUE(f.engine->StationaryLaw(&rf).ok());
      EXPECT_EQ(re.stationary.irreducible, rf.stationary.irreducible);
      EXPECT_EQ(re.stationary.classes.num_closed_classes(), rf.stationary.classes.num_closed_classes());
      if (!re.stationary.irreducible) continue;
      ++compared;
      EXPECT_LE(MaxAbsDifference(re.stationary.distribution, rf.stationary.distribution), Tolerance(1e-10));
      re.weights = ProjectionWeights(weights, re.stationary.distribution, Eigen::VectorXd());
      rf.weights = ProjectionWeights(weights, rf.stationary.distribution, Eigen::VectorXd());
      ASSERT_TRUE(e.engine->BeliefStream(&re).ok());
      ASSERT_TRUE(f.engine->BeliefStream(&rf).ok());
      EXPECT_EQ(re.gram.rank, rf.gram.rank);
      const double gram_scale = re.gram.inverse.cwiseAbs().maxCoeff();
      EXPECT_LE(MaxAbsDifference(re.gram.inverse, rf.gram.inverse), Tolerance(1e-8) * gram_scale);
      ASSERT_TRUE(e.engine->BetaValues(&re).ok());
      ASSERT_TRUE(f.engine->BetaValues(&rf).ok());
      const double scale = 1.0 + re.beta_values.direct.cwiseAbs().maxCoeff() / (1.0 - c.gamma);
      const double tol = Tolerance(1e-8) * scale;
      EXPECT_LE(MaxAbsDifference(re.beta_values.m, rf.beta_values.m), Tolerance(1e-8));
      EXPECT_LE(MaxAbsDifference(re.beta_values.direct, rf.beta_values.direct), tol);
      EXPECT_TRUE(rf.beta_values.converged);
      EXPECT_LE(MaxAbsDifference(re.beta_values.iterated, rf.beta_values.iterated), tol);
      ASSERT_TRUE(e.engine->Evaluation(&re).ok());
      ASSERT_TRUE(f.engine->Evaluation(&rf).ok());
      EXPECT_LE(MaxAbsDifference(re.augmented.values, rf.augmented.values), tol);
      EXPECT_LE(MaxAbsDifference(re.augmented.q, rf.augmented.q), tol);
      EXPECT_LE(MaxAbsDifference(re.beta_values_least_squares, rf.beta_values_least_squares), tol);
      ASSERT_TRUE(e.engine->BetaQProjected(&re).ok());
      ASSERT_TRUE(f.engine->BetaQProjected(&rf).ok());
      EXPECT_LE(MaxAbsDifference(re.beta_q_projected.direct, rf.beta_q_projected.direct), tol);
      EXPECT_EQ(re.beta_q_projected.gram_ranks, rf.beta_q_projected.gram_ranks);
      ASSERT_TRUE(e.engine->BetaQSampled(&re).ok());
      ASSERT_TRUE(f.engine->BetaQSampled(&rf).ok());
      EXPECT_LE(MaxAbsDifference(re.beta_q_sampled.q, rf.beta_q_sampled.q), tol);
      EXPECT_LE(MaxAbsDifference(re.beta_q_sampled.weight, rf.beta_q_sampled.weight), Tolerance(1e-10));
      ASSERT_TRUE(e.engine->Contraction(&re).ok());
      ASSERT_TRUE(f.engine->Contraction(&rf).ok());
      EXPECT_NEAR(re.contraction.spectral_radius, rf.contraction.spectral_radius, Tolerance(1e-8));
      EXPECT_LE(rf.contraction.modulus, re.contraction.modulus * (1 + Tolerance(1e-9)));
      const double rel = weights == WeightKind::kStationary ? 1e-7 : 2e-3;
      EXPECT_NEAR(rf.contraction.modulus, re.contraction.modulus, Tolerance(rel) * re.contraction.modulus);
      EXPECT_TRUE(re.modulus_exact);
      EXPECT_FALSE(rf.modulus_exact);
      ASSERT_TRUE(e.engine->Residuals(&re).ok());
      ASSERT_TRUE(f.engine->Residuals(&rf).ok());
      EXPECT_NEAR(re.residual_w_norm, rf.residual_w_norm, tol);
      EXPECT_NEAR(re.projection_w_error, rf.projection_w_error, tol);
      EXPECT_NEAR(re.q_residual_w_norm, rf.q_residual_w_norm, tol);
      // The residuals are the W-norms they name, whatever the engine.
      EXPECT_NEAR(re.residual_w_norm,
                  WNorm(re.augmented.values - BeliefMatrix(b.mdp, b.space) * re.beta_values.direct, re.weights), tol);
    }
  }
  EXPECT_GE(compared, 20);
}

// RunVerify adds nothing to the phases but the weights, the names and the clock: the explicit
// engine (deterministic) driven by hand gives RunVerify's numbers bit for bit.
TEST(VerifyEngineTest, RunVerifyIsThePhasesInOrder) {
  for (const auto& c : testing::MakeRandomCases(10, 500, std::int64_t{1} << 40, 37, 2)) {
    const auto b = testing::BuildCase(c);
    SCOPED_TRACE(c.Describe());
    Driven e;
    Start(b, c.alpha, VerifyEngine::kExplicit, WeightKind::kStationary, &e);
    VerifyResult& r = e.result;
    ASSERT_TRUE(e.engine->Prepare(&r).ok());
    ASSERT_TRUE(e.engine->StationaryLaw(&r).ok());
    r.weights = ProjectionWeights(WeightKind::kStationary, r.stationary.distribution, Eigen::VectorXd());
    ASSERT_TRUE(e.engine->BeliefStream(&r).ok());
    ASSERT_TRUE(e.engine->BetaValues(&r).ok());
    ASSERT_TRUE(e.engine->Evaluation(&r).ok());
    ASSERT_TRUE(e.engine->BetaQProjected(&r).ok());
    ASSERT_TRUE(e.engine->BetaQSampled(&r).ok());
    ASSERT_TRUE(e.engine->Contraction(&r).ok());
    ASSERT_TRUE(e.engine->Residuals(&r).ok());
    VerifyResult run;
    ASSERT_TRUE(RunVerify(e.request, &run).ok());
    EXPECT_EQ(run.engine, "explicit");
    EXPECT_TRUE(run.phase_seconds.empty());
    EXPECT_EQ(run.stationary.distribution, r.stationary.distribution);
    EXPECT_EQ(run.augmented.values, r.augmented.values);
    EXPECT_EQ(run.augmented.q, r.augmented.q);
    EXPECT_EQ(run.beta_values.direct, r.beta_values.direct);
    EXPECT_EQ(run.beta_values_least_squares, r.beta_values_least_squares);
    EXPECT_EQ(run.beta_q_projected.direct, r.beta_q_projected.direct);
    EXPECT_EQ(run.contraction.modulus, r.contraction.modulus);
    EXPECT_EQ(run.residual_w_norm, r.residual_w_norm);
    EXPECT_EQ(run.projection_w_error, r.projection_w_error);
    EXPECT_EQ(run.q_residual_w_norm, r.q_residual_w_norm);
  }
}

// The matrix-free engine labels (and so times) every phase, each under its own name, in the
// order RunVerify runs them; the explicit engine times none.
TEST(VerifyEngineTest, PhaseLabelsAreTheTimedPhasesInOrder) {
  const auto b = testing::BuildCase(testing::MakeRandomCases(1, 200, std::int64_t{1} << 40, 3, 2)[0]);
  Driven e, f;
  const int delay = std::max(1, b.space.delay());
  testing::BuiltCase delayed = b;
  ASSERT_TRUE(AugmentedSpace::Create(b.mdp.num_states, b.mdp.num_actions, delay, &delayed.space).ok());
  delayed.policy = SoftmaxPolicy(delayed.space, 2, 1.0);
  Start(delayed, 0.1, VerifyEngine::kExplicit, WeightKind::kStationary, &e);
  Start(delayed, 0.1, VerifyEngine::kMatrixFree, WeightKind::kStationary, &f);
  std::set<std::string> labels;
  std::vector<std::string> in_order;
  for (int p = 0; p < kVerifyPhaseCount; ++p) {
    EXPECT_EQ(e.engine->PhaseLabel(static_cast<VerifyPhase>(p)), nullptr);
    const char* label = f.engine->PhaseLabel(static_cast<VerifyPhase>(p));
    ASSERT_NE(label, nullptr);
    labels.insert(label);
    in_order.push_back(label);
  }
  EXPECT_EQ(labels.size(), static_cast<std::size_t>(kVerifyPhaseCount));
  VerifyResult r;
  ASSERT_TRUE(RunVerify(f.request, &r).ok());
  ASSERT_EQ(r.phase_seconds.size(), in_order.size());
  for (std::size_t k = 0; k < in_order.size(); ++k) EXPECT_EQ(r.phase_seconds[k].first, in_order[k]);
  EXPECT_EQ(e.engine->DescribeThreads(), "1 thread");
}

}  // namespace
}  // namespace bpql
