// The verifier against the independent dense reference, and the operator identities of
// the paper's Sections 3-4 over many random Garnets.
#include "bpql/verify/verify.hpp"

#include <gtest/gtest.h>

#include <Eigen/Eigenvalues>

#include <filesystem>

#include "bpql/io/mdp_io.hpp"
#include "bpql/delay/policy.hpp"
#include "dense_reference.hpp"
#include "random_cases.hpp"
#include "test_util.hpp"

namespace bpql {
namespace {

using testing::MaxAbsDifference;
using testing::Tolerance;

VerifyResult Verify(const testing::BuiltCase& b, double alpha, WeightKind kind = WeightKind::kStationary) {
  VerifyOptions options;
  options.delay = b.space.delay();
  options.alpha = alpha;
  options.weight_kind = kind;
  VerifyResult r;
  const Status st = RunVerify(b.mdp, b.policy, options, &r);
  EXPECT_TRUE(st.ok()) << st.message();
  return r;
}

// Cases small enough for the dense reference (its hidden-window chain has n^(d+1) m^d states).
class DenseReferenceTest : public ::testing::TestWithParam<int> {};

TEST_P(DenseReferenceTest, EveryContractQuantityMatchesTo1e8) {
  const auto c = testing::MakeRandomCases(60, 400, 1500, 7, 2)[GetParam()];
  const auto built = testing::BuildCase(c);
  const VerifyResult r = Verify(built, c.alpha);
  const auto ref = testing::ComputeDenseReference(built.mdp, c.delay, Eigen::MatrixXd(built.policy), c.alpha);
  const double tol = Tolerance(1e-8);
  SCOPED_TRACE(c.Describe());
  EXPECT_LE(MaxAbsDifference(BeliefMatrix(built.mdp, built.space), ref.belief), tol);
  EXPECT_LE(MaxAbsDifference(r.augmented.values, ref.values), tol);
  EXPECT_LE(MaxAbsDifference(r.augmented.q, ref.q), tol);
  const Eigen::VectorXd& rho = r.stationary.distribution;
  if (r.stationary.classes.num_closed_classes() > 1) {
    // Several closed classes: ρ is not unique (the verifier's is the limit from the uniform
    // law, the dense reference's least squares picks another), and neither is anything
    // weighted by it. Check what is determined: the chain really has several stationary
    // laws, and ρ is one of them for the independently built dense chain.
    EXPECT_FALSE(r.stationary.irreducible);
    const Eigen::VectorXcd eigenvalues = Eigen::EigenSolver<Eigen::MatrixXd>(ref.chain, false).eigenvalues();
    int unit = 0;
    for (Eigen::Index i = 0; i < eigenvalues.size(); ++i) unit += std::abs(eigenvalues[i] - 1.0) < 1e-8 ? 1 : 0;
    EXPECT_EQ(unit, r.stationary.classes.num_closed_classes());
    EXPECT_LE((ref.chain.transpose() * rho - rho).lpNorm<1>(), tol);
    EXPECT_NEAR(rho.sum(), 1.0, tol);
    EXPECT_GE(rho.minCoeff(), 0.0);
    return;
  }
  // One closed class (transient states, if any, have ρ = 0): ρ is unique.
  EXPECT_LE(MaxAbsDifference(rho, ref.stationary), tol);
  EXPECT_LE(MaxAbsDifference(r.beta_values.direct, ref.beta_values), tol);
  EXPECT_LE(MaxAbsDifference(r.beta_q_projected.direct, ref.beta_q_projected), tol);
  EXPECT_LE(MaxAbsDifference(r.beta_q_sampled.q, ref.beta_q_sampled), tol);
  EXPECT_NEAR(r.contraction.modulus, ref.modulus, tol);
  EXPECT_NEAR(r.contraction.spectral_radius, ref.spectral_radius, tol);
  // The hidden-window chain's marginal is ρ and its conditional law of s_t is the belief.
  EXPECT_LE(MaxAbsDifference(ref.window_marginal, ref.stationary), tol);
  EXPECT_LE(MaxAbsDifference(ref.window_belief, ref.belief), tol);
}

INSTANTIATE_TEST_SUITE_P(RandomGarnets, DenseReferenceTest, ::testing::Range(0, 60));

TEST(VerifyPropertyTest, ProjectionIdentities) {
  // Π² = Π, DΠ symmetric, ||Π||_W = 1, Π 1 = 1 (constants lie in the span of B).
  for (const auto& c : testing::MakeRandomCases(30, 300, 1 << 30, 11)) {
    const auto built = testing::BuildCase(c);
    SCOPED_TRACE(c.Describe());
    const RowMatrix belief = BeliefMatrix(built.mdp, built.space);
    const SparseRowMatrix chain = AugmentedChain(built.mdp, built.space, built.policy);
    StationaryResult st;
    ASSERT_TRUE(StationaryDistribution(chain, {}, &st).ok());
    const BeliefProjection proj(belief, st.distribution);
    const Eigen::Index j = belief.rows();
    Eigen::MatrixXd pi(j, j);
    for (Eigen::Index k = 0; k < j; ++k) pi.col(k) = proj.Apply(Eigen::VectorXd::Unit(j, k));
    const double scale = std::max(1.0, pi.cwiseAbs().maxCoeff());
    EXPECT_LE((pi * pi - pi).cwiseAbs().maxCoeff(), Tolerance(1e-9) * scale);
    const Eigen::MatrixXd dpi = st.distribution.asDiagonal() * pi;
    EXPECT_LE((dpi - dpi.transpose()).cwiseAbs().maxCoeff(), Tolerance(1e-12) * scale);
    // Π 1 = 1 where the weights live (elsewhere the W-seminorm does not see the rows).
    const Eigen::VectorXd ones_error = pi * Eigen::VectorXd::Ones(j) - Eigen::VectorXd::Ones(j);
    for (Eigen::Index k = 0; k < j; ++k)
      if (st.distribution[k] > 0) {
        EXPECT_LE(std::abs(ones_error[k]), Tolerance(1e-9));
      }
    if ((st.distribution.array() > 0).all()) {
      const Eigen::VectorXd root = st.distribution.cwiseSqrt();
      const Eigen::MatrixXd e = root.asDiagonal() * pi * root.cwiseInverse().asDiagonal();
      EXPECT_NEAR(Eigen::JacobiSVD<Eigen::MatrixXd>(e).singularValues()[0], 1.0, Tolerance(1e-9));
    }
  }
}

TEST(VerifyPropertyTest, StationaryWeightsGiveModulusExactlyGamma) {
  // Proposition 3.2 gives <= γ; it is = γ because B 1 = 1 and P̄ 1 = 1.
  int checked = 0;
  for (const auto& c : testing::MakeRandomCases(80, 2000, 1 << 30, 13)) {
    const auto built = testing::BuildCase(c);
    const VerifyResult r = Verify(built, c.alpha);
    SCOPED_TRACE(c.Describe());
    if (!r.stationary.irreducible) continue;
    ++checked;
    EXPECT_TRUE(r.contraction.bounded);
    EXPECT_NEAR(r.contraction.modulus, c.gamma, Tolerance(1e-10));
    EXPECT_LE(r.contraction.spectral_radius, c.gamma * (1 + Tolerance(1e-10)));
    // Operator present: the spectral radius is reached by the constant eigenvector.
    EXPECT_NEAR(r.contraction.spectral_radius, c.gamma, Tolerance(1e-8));
  }
  EXPECT_GE(checked, 40);
}

TEST(VerifyPropertyTest, IterationAndDirectSolveAgreeAndBellmanHolds) {
  for (const auto& c : testing::MakeRandomCases(60, 2000, 1 << 30, 17)) {
    const auto built = testing::BuildCase(c);
    const VerifyResult r = Verify(built, c.alpha);
    SCOPED_TRACE(c.Describe());
    const double scale = 1.0 + r.augmented.values.cwiseAbs().maxCoeff();
    EXPECT_LE(r.augmented.bellman_residual, Tolerance(1e-10) * scale);
    EXPECT_LE(r.stationary.residual_l1, Tolerance(1e-12));
    if (!r.stationary.irreducible) continue;
    EXPECT_TRUE(r.beta_values.converged);
    EXPECT_TRUE(r.beta_q_projected.converged);
    EXPECT_LE(r.beta_values.max_difference, Tolerance(1e-9) * scale);
    EXPECT_LE(r.beta_q_projected.max_difference, Tolerance(1e-9) * scale);
    EXPECT_LE(r.beta_q_sampled.bellman_residual, Tolerance(1e-10) * scale);
    // V̄(s̄) = sum_a π̄ (Q̄ - α log π̄)
    const Eigen::VectorXd v = r.augmented.q.cwiseProduct(built.policy).rowwise().sum() + c.alpha * PolicyEntropy(built.policy);
    EXPECT_LE((v - r.augmented.values).cwiseAbs().maxCoeff(), Tolerance(1e-10) * scale);
  }
}

TEST(VerifyPropertyTest, DelayZeroReducesToThePlainMdp) {
  for (const auto& c0 : testing::MakeRandomCases(30, 10, 1 << 30, 19)) {
    auto c = c0;
    c.delay = 0;
    const auto built = testing::BuildCase(c);
    const VerifyResult r = Verify(built, c.alpha);
    SCOPED_TRACE(c.Describe());
    const double scale = 1.0 + r.augmented.values.cwiseAbs().maxCoeff();
    EXPECT_EQ(r.space.size(), c.n);
    if (!r.stationary.irreducible) continue;
    // B = I: beta values are the values, both beta Q tables are Q̄, no residual.
    EXPECT_LE(MaxAbsDifference(r.beta_values.direct, r.augmented.values), Tolerance(1e-9) * scale);
    EXPECT_LE(MaxAbsDifference(r.beta_q_projected.direct, r.augmented.q), Tolerance(1e-9) * scale);
    EXPECT_LE(MaxAbsDifference(r.beta_q_sampled.q, r.augmented.q), Tolerance(1e-9) * scale);
    EXPECT_LE(r.residual_w_norm, Tolerance(1e-9) * scale);
    EXPECT_LE(r.projection_w_error, Tolerance(1e-9) * scale);
  }
}

TEST(VerifyPropertyTest, SampledAndProjectedFixedPointsDifferOnTheDefaultToy) {
  // The two fixed points coincide at d = 0 but not under delay: the contract's point.
  testing::BuiltCase b;
  ASSERT_TRUE(MakeToyMdp("two-state", 0.9, &b.mdp).ok());
  ASSERT_TRUE(AugmentedSpace::Create(2, 2, 2, &b.space).ok());
  b.policy = SoftmaxPolicy(b.space, 1, 1.0);
  const VerifyResult r = Verify(b, 0.0);
  EXPECT_GT(MaxAbsDifference(r.beta_q_sampled.q, r.beta_q_projected.direct), 5e-3);
}

TEST(VerifyPropertyTest, UniformWeightsCanBreakTheContraction) {
  // Without the stationary weights Proposition 3.2's hypothesis fails; on some Garnets the
  // W-norm of Π_W γP̄ then exceeds γ. Search a fixed set of seeds for one.
  double worst = 0.0;
  for (std::uint64_t seed = 0; seed < 40; ++seed) {
    testing::BuiltCase b;
    ASSERT_TRUE(MakeGarnet(4, 2, 2, seed, 0.9, &b.mdp).ok());
    ASSERT_TRUE(AugmentedSpace::Create(4, 2, 1, &b.space).ok());
    b.policy = SoftmaxPolicy(b.space, seed, 0.3);
    const VerifyResult r = Verify(b, 0.0, WeightKind::kUniform);
    worst = std::max(worst, r.contraction.modulus / 0.9);
  }
  EXPECT_GT(worst, 1.0 + 1e-6);
}

TEST(VerifyTest, StreamedResultFileIsTheSameDocument) {
  // Both engines, and a case with undefined (NaN → null) sampled beta Q-values.
  for (VerifyEngine engine : {VerifyEngine::kExplicit, VerifyEngine::kMatrixFree}) {
    testing::BuiltCase b;
    ASSERT_TRUE(MakeGarnet(6, 3, 2, 5, 0.9, &b.mdp).ok());
    ASSERT_TRUE(AugmentedSpace::Create(6, 3, 2, &b.space).ok());
    b.policy = SoftmaxPolicy(b.space, 5, 1.0);
    b.policy.col(2).setZero();  // action 2 never taken: its sampled beta Q is undefined
    for (Eigen::Index i = 0; i < b.policy.rows(); ++i) b.policy.row(i) /= b.policy.row(i).sum();
    VerifyOptions options;
    options.delay = 2;
    options.alpha = 0.2;
    options.engine = engine;
    VerifyResult r;
    const Status st = RunVerify(b.mdp, b.policy, options, &r);
    ASSERT_TRUE(st.ok()) << st.message();
    ASSERT_TRUE(r.beta_q_sampled.q.array().isNaN().any());
    const auto path = (std::filesystem::temp_directory_path() / "bpql_verify_streamed.json").string();
    ASSERT_TRUE(WriteVerifyResultFile(path, b.mdp, r).ok());
    nlohmann::json doc;
    ASSERT_TRUE(ReadJsonFile(path, &doc).ok());
    EXPECT_EQ(doc, VerifyResultToJson(b.mdp, r)) << r.engine;
    std::filesystem::remove(path);
  }
}

TEST(VerifyTest, RefusesRequestsThatDoNotFitInMemory) {
  testing::BuiltCase b;
  ASSERT_TRUE(MakeGarnet(50, 3, 5, 1, 0.9, &b.mdp).ok());
  AugmentedSpace space;
  ASSERT_TRUE(AugmentedSpace::Create(50, 3, 14, &space).ok());
  const MemoryEstimate e = EstimateVerifyMemory(b.mdp, space);
  const Status st = e.Check(std::uint64_t{24} << 30);
  EXPECT_EQ(st.code(), StatusCode::kResourceExhausted);
  EXPECT_NE(st.message().find("GiB"), std::string::npos);
}

}  // namespace
}  // namespace bpql
