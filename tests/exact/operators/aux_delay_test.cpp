// The auxiliary-delay operators (include/bpql/operators/aux_delay.hpp) over random Garnets and
// every n in 0..d: Π_n is a W-orthogonal projection; n = 0 reproduces today's beta values,
// beta Q-values (projected and sampled) and contraction numbers, n = d the augmented V̄ and Q̄;
// everything against an independent dense computation (LSTD normal equations, a dense SVD for
// the modulus, and the chain of the full hidden window for the sampled critic); the modulus and
// spectral radius equal γ under stationary positive weights; the projection error falls with n.
#include "bpql/operators/aux_delay.hpp"

#include <gtest/gtest.h>

#include <Eigen/Eigenvalues>
#include <Eigen/SVD>

#include <cmath>
#include <vector>

#include "bpql/delay/aux_belief.hpp"
#include "bpql/delay/policy.hpp"
#include "bpql/operators/sampled_fixed_point.hpp"
#include "bpql/operators/stationary.hpp"
#include "random_cases.hpp"
#include "test_util.hpp"

namespace bpql {
namespace {

using testing::MaxAbsDifference;
using testing::Tolerance;

std::vector<int> Digits(long long value, int base, int count) {
  std::vector<int> out(count);
  for (int k = count - 1; k >= 0; --k, value /= base) out[k] = static_cast<int>(value % base);
  return out;
}

long long Pow(int base, int e) {
  long long r = 1;
  for (int k = 0; k < e; ++k) r *= base;
  return r;
}

// Everything the operators need, from the library's exact (already tested) pieces.
struct Problem {
  testing::BuiltCase c;
  SparseRowMatrix chain;
  StationaryResult stationary;
  RowMatrix belief, rewards;
  AugmentedEvaluation evaluation;
};

Problem MakeProblem(const testing::RandomCase& rc) {
  Problem p;
  p.c = testing::BuildCase(rc);
  p.chain = AugmentedChain(p.c.mdp, p.c.space, p.c.policy);
  if (!StationaryDistribution(p.chain, StationaryOptions{}, &p.stationary).ok()) std::abort();
  p.belief = BeliefMatrix(p.c.mdp, p.c.space);
  p.rewards = AugmentedRewards(p.c.mdp, p.belief);
  if (!EvaluateAugmentedPolicy(p.c.mdp, p.c.space, p.chain, p.rewards, p.c.policy, rc.alpha, LinearSolveOptions{},
                               &p.evaluation)
           .ok())
    std::abort();
  return p;
}

// The dense counterparts, computed without the library's operators.
struct DenseAux {
  Eigen::MatrixXd projection;  // Π_n (j x j)
  Eigen::VectorXd values;      // V_n by LSTD, in range(G_n)
  Eigen::MatrixXd q;           // Q_n by LSTD on pair features
  Eigen::MatrixXd sampled;     // the sampled n-critic from the hidden-window chain, NaN where undefined
  double modulus = 0.0, spectral_radius = 0.0;
};

// Sampled: the hidden window h = (s_{t-d}, ..., s_t; a_{t-d}, ..., a_{t-1}) with stationary law
// ρ(s̄) times its path probability; one step t -> t+1 read off h and its successor.
Eigen::MatrixXd DenseAuxSampled(const Problem& p, const std::vector<Eigen::MatrixXd>& pm, const Eigen::VectorXd& entropy,
                                double alpha, int na, int jn) {
  const FiniteMdp& mdp = p.c.mdp;
  const int n = mdp.num_states, m = mdp.num_actions, d = p.c.space.delay();
  const double gamma = mdp.discount;
  const long long windows = Pow(m, d), aux_windows = Pow(m, na);
  const Eigen::MatrixXd& pol = p.c.policy;
  const long long states = Pow(n, d + 1);
  const int pairs = jn * m;
  Eigen::VectorXd c = Eigen::VectorXd::Zero(pairs), reward = Eigen::VectorXd::Zero(pairs),
                  ent = Eigen::VectorXd::Zero(pairs);
  Eigen::MatrixXd kernel = Eigen::MatrixXd::Zero(pairs, pairs);
  const Eigen::VectorXd& rho = p.stationary.distribution;
  for (long long h = 0; h < states * windows; ++h) {
    const std::vector<int> ss = Digits(h / windows, n, d + 1);
    const std::vector<int> acts = Digits(h % windows, m, d);
    const int xbar = static_cast<int>(ss[0] * windows + h % windows);
    double law = rho[xbar];
    for (int k = 0; k < d; ++k) law *= pm[acts[k]](ss[k], ss[k + 1]);
    if (law == 0.0) continue;
    // ȳ_t = (s_{t-n}, a_{t-n..t-1}): ss[d - na], acts[d - na ..].
    long long suffix = 0;
    for (int k = d - na; k < d; ++k) suffix = suffix * m + acts[k];
    const int ybar = static_cast<int>(ss[d - na] * aux_windows + suffix);
    for (int a = 0; a < m; ++a) {
      const double la = law * pol(xbar, a);
      if (la == 0.0) continue;
      const int row = a * jn + ybar;
      c[row] += la;
      reward[row] += la * mdp.rewards(ss[d], a);
      for (int s_next = 0; s_next < n; ++s_next) {
        const double pr = pm[a](ss[d], s_next);
        if (pr == 0.0) continue;
        std::vector<int> ss2(ss.begin() + 1, ss.end());
        ss2.push_back(s_next);
        std::vector<int> acts2(acts.begin() + (d > 0 ? 1 : 0), acts.end());
        if (d > 0) acts2.push_back(a);
        long long w2 = 0, suffix2 = 0;
        for (int x : acts2) w2 = w2 * m + x;
        for (int k = d - na; k < d; ++k) suffix2 = suffix2 * m + acts2[k];
        const int xbar2 = static_cast<int>(ss2[0] * windows + w2);
        const int ybar2 = static_cast<int>(ss2[d - na] * aux_windows + suffix2);
        ent[row] += la * pr * entropy[xbar2];
        for (int a2 = 0; a2 < m; ++a2) kernel(row, a2 * jn + ybar2) += la * pr * pol(xbar2, a2);
      }
    }
  }
  std::vector<int> defined;
  for (int k = 0; k < pairs; ++k)
    if (c[k] > 0) defined.push_back(k);
  const int kk = static_cast<int>(defined.size());
  Eigen::MatrixXd system = Eigen::MatrixXd::Identity(kk, kk);
  Eigen::VectorXd rhs(kk);
  for (int r1 = 0; r1 < kk; ++r1) {
    const int row = defined[r1];
    rhs[r1] = (reward[row] + gamma * alpha * ent[row]) / c[row];
    for (int r2 = 0; r2 < kk; ++r2) system(r1, r2) -= gamma * kernel(row, defined[r2]) / c[row];
  }
  const Eigen::VectorXd q = system.fullPivLu().solve(rhs);
  Eigen::MatrixXd sampled = Eigen::MatrixXd::Constant(jn, m, std::nan(""));
  for (int r1 = 0; r1 < kk; ++r1) sampled(defined[r1] % jn, defined[r1] / jn) = q[r1];
  return sampled;
}

DenseAux ComputeDenseAux(const Problem& p, const Eigen::MatrixXd& bn, const Eigen::VectorXd& w, double alpha, int na) {
  const FiniteMdp& mdp = p.c.mdp;
  const int n = mdp.num_states, m = mdp.num_actions, d = p.c.space.delay();
  const double gamma = mdp.discount;
  const long long windows = Pow(m, d);
  const int j = static_cast<int>(bn.rows()), jn = static_cast<int>(bn.cols());
  const Eigen::MatrixXd& pol = p.c.policy;
  std::vector<Eigen::MatrixXd> pm(m);
  for (int a = 0; a < m; ++a) pm[a] = Eigen::MatrixXd(mdp.P(a));
  const Eigen::MatrixXd chain(p.chain);
  const Eigen::MatrixXd dmat = w.asDiagonal();
  DenseAux r;
  const Eigen::MatrixXd gram = bn.transpose() * dmat * bn;
  const Eigen::MatrixXd gram_pinv = gram.completeOrthogonalDecomposition().pseudoInverse();
  r.projection = bn * gram_pinv * bn.transpose() * dmat;
  const Eigen::VectorXd& soft = p.evaluation.soft_reward;
  const Eigen::MatrixXd lstd = bn.transpose() * dmat * (bn - gamma * chain * bn);
  r.values = gram_pinv * (gram * lstd.colPivHouseholderQr().solve(bn.transpose() * dmat * soft));
  // Modulus on the support (all weights positive in the cases that use it) and spectral radius.
  const Eigen::MatrixXd op = gamma * r.projection * chain;
  const Eigen::VectorXd root = w.cwiseSqrt();
  const Eigen::MatrixXd scaled = root.asDiagonal() * op * root.cwiseInverse().asDiagonal();
  r.modulus = Eigen::JacobiSVD<Eigen::MatrixXd>(scaled).singularValues()[0];
  r.spectral_radius = Eigen::EigenSolver<Eigen::MatrixXd>(op, false).eigenvalues().cwiseAbs().maxCoeff();
  // Action transitions and entropy, decoded with their own loops.
  std::vector<Eigen::MatrixXd> action(m, Eigen::MatrixXd::Zero(j, j));
  for (int i = 0; i < j; ++i) {
    const int s = static_cast<int>(i / windows);
    const std::vector<int> acts = Digits(i % windows, m, d);
    for (int a = 0; a < m; ++a) {
      long long next = 0;
      for (int k = 1; k < d; ++k) next = next * m + acts[k];
      if (d > 0) next = next * m + a;
      const int first = d == 0 ? a : acts[0];
      for (int s2 = 0; s2 < n; ++s2) action[a](i, static_cast<int>(s2 * windows + next)) += pm[first](s, s2);
    }
  }
  Eigen::VectorXd entropy(j);
  for (int i = 0; i < j; ++i) {
    double h = 0.0;
    for (int a = 0; a < m; ++a)
      if (pol(i, a) > 0) h -= pol(i, a) * std::log(pol(i, a));
    entropy[i] = h;
  }
  // Q_n: LSTD over φ(s̄, a) = B_n(s̄, ·) ⊗ e_a, weights w π̄, then the range(G_a) component.
  {
    const int k = j * m, f = jn * m;
    Eigen::MatrixXd phi = Eigen::MatrixXd::Zero(k, f), next_phi = Eigen::MatrixXd::Zero(k, f);
    Eigen::VectorXd xi(k), target(k);
    for (int i = 0; i < j; ++i)
      for (int a = 0; a < m; ++a) {
        const int row = i * m + a;
        phi.block(row, a * jn, 1, jn) = bn.row(i);
        xi[row] = w[i] * pol(i, a);
        double c = p.rewards(i, a);
        for (int i2 = 0; i2 < j; ++i2) {
          const double pr = action[a](i, i2);
          if (pr == 0.0) continue;
          c += gamma * pr * alpha * entropy[i2];
          for (int a2 = 0; a2 < m; ++a2) next_phi.block(row, a2 * jn, 1, jn) += pr * pol(i2, a2) * bn.row(i2);
        }
        target[row] = c;
      }
    const Eigen::MatrixXd a_mat = phi.transpose() * xi.asDiagonal() * (phi - gamma * next_phi);
    const Eigen::VectorXd theta = a_mat.colPivHouseholderQr().solve(phi.transpose() * xi.asDiagonal() * target);
    r.q = Eigen::Map<const Eigen::MatrixXd>(theta.data(), jn, m);
    for (int a = 0; a < m; ++a) {
      const Eigen::MatrixXd g_a = bn.transpose() * w.cwiseProduct(pol.col(a)).asDiagonal() * bn;
      r.q.col(a) = g_a.completeOrthogonalDecomposition().pseudoInverse() * (g_a * r.q.col(a));
    }
  }
  r.sampled = DenseAuxSampled(p, pm, entropy, alpha, na, jn);
  return r;
}

// Π_n applied to every unit vector: the dense j x j matrix of the library's projection.
Eigen::MatrixXd DenseOf(const AuxProjection& projection, Eigen::Index j) {
  Eigen::MatrixXd out(j, j);
  for (Eigen::Index k = 0; k < j; ++k) out.col(k) = projection.Apply(Eigen::VectorXd::Unit(j, k));
  return out;
}

double Scale(const Eigen::MatrixXd& x) { return 1.0 + x.cwiseAbs().maxCoeff(); }

Eigen::MatrixXd NanToZero(const Eigen::MatrixXd& x) { return x.unaryExpr([](double v) { return std::isnan(v) ? 0.0 : v; }); }

TEST(AuxDelayTest, AgreesWithTodaysObjectsAtZeroTheAugmentedAtDAndTheDenseReferenceBetween) {
  int irreducible = 0, middle = 0;
  ProjectedIterationOptions iteration;
  const LinearSolveOptions solve;
  for (const auto& rc : testing::MakeRandomCases(24, 200, 40000, 57, 2)) {
    SCOPED_TRACE(rc.Describe());
    const Problem p = MakeProblem(rc);
    const FiniteMdp& mdp = p.c.mdp;
    const AugmentedSpace& space = p.c.space;
    const Eigen::VectorXd& rho = p.stationary.distribution;
    const bool positive = p.stationary.irreducible;
    irreducible += positive;
    // Today's objects, for n = 0.
    const BeliefProjection today(p.belief, rho);
    BetaValues beta;
    ASSERT_TRUE(SolveBetaValues(today, p.chain, mdp.discount, p.evaluation.soft_reward, iteration, &beta).ok());
    BetaQValues beta_q;
    ASSERT_TRUE(SolveBetaQProjected(mdp, space, p.belief, p.rewards, p.c.policy, rho, rc.alpha, iteration, &beta_q).ok());
    SampledBetaQ sampled;
    ASSERT_TRUE(SolveBetaQSampled(mdp, space, p.c.policy, rho, rc.alpha, &sampled).ok());
    const ContractionCheck today_contraction = CheckContraction(today, p.chain, mdp.discount, beta.m);
    double previous_error = INFINITY;
    for (int na = 0; na <= rc.delay; ++na) {
      SCOPED_TRACE(fmt::format("aux delay {}", na));
      AugmentedSpace aux;
      SparseRowMatrix bn;
      ASSERT_TRUE(AuxBeliefMatrix(mdp, space, na, &aux, &bn).ok());
      const AuxProjection projection(bn, aux, rho);
      AuxBetaValues values;
      ASSERT_TRUE(SolveAuxBetaValues(projection, p.chain, mdp.discount, p.evaluation.soft_reward, iteration, solve, &values).ok());
      AuxBetaQ q;
      ASSERT_TRUE(SolveAuxBetaQProjected(mdp, space, projection, p.rewards, p.c.policy, rc.alpha, iteration, solve, &q).ok());
      AuxSampledQ sq;
      ASSERT_TRUE(SolveAuxBetaQSampled(mdp, space, aux, p.c.policy, rho, rc.alpha, solve, &sq).ok());
      const AuxContraction contraction = CheckAuxContraction(projection, p.chain, mdp.discount, values.m, 100000);
      ASSERT_TRUE(contraction.computed);
      // The iterated and the direct fixed points agree (the stopping rule bounds the error by 1e-12 relative).
      EXPECT_LT(values.max_difference, Tolerance(1e-9) * (1 + values.direct.cwiseAbs().maxCoeff()));
      EXPECT_LT(q.max_difference, Tolerance(1e-9) * Scale(q.direct));
      // Π_n is idempotent and W-self-adjoint.
      const Eigen::MatrixXd pi = DenseOf(projection, space.size());
      EXPECT_LT((pi * pi - pi).cwiseAbs().maxCoeff(), Tolerance(1e-9) * Scale(pi));
      const Eigen::MatrixXd dpi = rho.asDiagonal() * pi;
      EXPECT_LT((dpi - dpi.transpose()).cwiseAbs().maxCoeff(), Tolerance(1e-12));
      // Nested spans: the projection error does not grow with n.
      const double error = WNorm(p.evaluation.values - projection.Apply(p.evaluation.values), rho);
      EXPECT_LE(error, previous_error + Tolerance(1e-10) * (1 + p.evaluation.values.cwiseAbs().maxCoeff()));
      previous_error = error;
      if (na == 0) {
        EXPECT_LT(MaxAbsDifference(values.direct, beta.direct), Tolerance(1e-10) * Scale(beta.direct));
        EXPECT_LT(MaxAbsDifference(q.direct, beta_q.direct), Tolerance(1e-10) * Scale(beta_q.direct));
        EXPECT_LT(MaxAbsDifference(sq.q, sampled.q), Tolerance(1e-10) * Scale(NanToZero(sampled.q)));
        EXPECT_LT(MaxAbsDifference(sq.weight, sampled.weight), Tolerance(1e-14));
        EXPECT_NEAR(contraction.check.modulus, today_contraction.modulus, Tolerance(1e-10));
        EXPECT_NEAR(contraction.check.spectral_radius, today_contraction.spectral_radius, Tolerance(1e-10));
      }
      if (na == rc.delay && positive) {
        const Eigen::MatrixXd qbar(p.evaluation.q);
        EXPECT_LT(MaxAbsDifference(values.direct, p.evaluation.values), Tolerance(1e-10) * Scale(qbar));
        EXPECT_LT(MaxAbsDifference(q.direct, qbar), Tolerance(1e-10) * Scale(qbar));
        EXPECT_LT(MaxAbsDifference(sq.q, qbar), Tolerance(1e-10) * Scale(qbar));
        EXPECT_LT(error, Tolerance(1e-10) * Scale(qbar));
      }
      if (positive) {
        // Proposition 3.2 with B_n: exactly γ under stationary positive weights.
        EXPECT_TRUE(contraction.check.bounded);
        EXPECT_NEAR(contraction.check.modulus, mdp.discount, Tolerance(1e-9));
        EXPECT_NEAR(contraction.check.spectral_radius, mdp.discount, Tolerance(1e-9));
        // The independent dense computation (LSTD needs a nonsingular Gram: positive weights).
        const DenseAux dense = ComputeDenseAux(p, Eigen::MatrixXd(bn), rho, rc.alpha, na);
        EXPECT_LT((pi - dense.projection).cwiseAbs().maxCoeff(), Tolerance(1e-8) * Scale(pi));
        EXPECT_LT(MaxAbsDifference(values.direct, dense.values), Tolerance(1e-8) * Scale(dense.q));
        EXPECT_LT(MaxAbsDifference(q.direct, dense.q), Tolerance(1e-8) * Scale(dense.q));
        EXPECT_LT(MaxAbsDifference(sq.q, dense.sampled), Tolerance(1e-8) * Scale(dense.q));
        EXPECT_NEAR(contraction.check.modulus, dense.modulus, Tolerance(1e-8));
        EXPECT_NEAR(contraction.check.spectral_radius, dense.spectral_radius, Tolerance(1e-8));
        if (na > 0 && na < rc.delay) ++middle;
      }
    }
  }
  EXPECT_GE(irreducible, 12);
  EXPECT_GE(middle, 5);
}

TEST(AuxDelayTest, OtherWeightsMatchTheDenseModulusWhichMayExceedGamma) {
  // Uniform weights: no stationarity, so Proposition 3.2 does not apply; the exact modulus must
  // still match the dense SVD. Garnet(4, 2, 2), d = 1 exceeds γ at n = 0 (projection_test).
  int exceeded = 0, cases = 0;
  for (const auto& rc : testing::MakeRandomCases(16, 120, 40000, 91, 2)) {
    SCOPED_TRACE(rc.Describe());
    const Problem p = MakeProblem(rc);
    const Eigen::VectorXd w = Eigen::VectorXd::Constant(p.c.space.size(), 1.0 / static_cast<double>(p.c.space.size()));
    for (int na = 0; na <= rc.delay; ++na) {
      AugmentedSpace aux;
      SparseRowMatrix bn;
      ASSERT_TRUE(AuxBeliefMatrix(p.c.mdp, p.c.space, na, &aux, &bn).ok());
      const AuxProjection projection(bn, aux, w);
      AuxBetaValues values;
      ASSERT_TRUE(SolveAuxBetaValues(projection, p.chain, p.c.mdp.discount, p.evaluation.soft_reward,
                                     ProjectedIterationOptions{.run_iteration = false}, LinearSolveOptions{}, &values)
                      .ok());
      const AuxContraction contraction = CheckAuxContraction(projection, p.chain, p.c.mdp.discount, values.m, 100000);
      const DenseAux dense = ComputeDenseAux(p, Eigen::MatrixXd(bn), w, rc.alpha, na);
      EXPECT_NEAR(contraction.check.modulus, dense.modulus, Tolerance(1e-8)) << "aux delay " << na;
      EXPECT_NEAR(contraction.check.spectral_radius, dense.spectral_radius, Tolerance(1e-8)) << "aux delay " << na;
      exceeded += contraction.check.modulus > p.c.mdp.discount * (1 + 1e-6);
      ++cases;
    }
  }
  EXPECT_GE(cases, 16);
  EXPECT_GE(exceeded, 1) << "no case off the hypothesis exceeded gamma: the test would not see a wrong bound";
}

TEST(AuxDelayTest, ContractionAboveTheDenseLimitIsSkippedWithTheReason) {
  testing::RandomCase rc{5, 2, 2, 3, 0.9, 0.0, 1.0, 4};
  const Problem p = MakeProblem(rc);
  AugmentedSpace aux;
  SparseRowMatrix bn;
  ASSERT_TRUE(AuxBeliefMatrix(p.c.mdp, p.c.space, 2, &aux, &bn).ok());
  const AuxProjection projection(bn, aux, p.stationary.distribution);
  AuxBetaValues values;
  ASSERT_TRUE(SolveAuxBetaValues(projection, p.chain, 0.9, p.evaluation.soft_reward, ProjectedIterationOptions{},
                                 LinearSolveOptions{}, &values)
                  .ok());
  const AuxContraction skipped = CheckAuxContraction(projection, p.chain, 0.9, values.m, aux.size() - 1);
  EXPECT_FALSE(skipped.computed);
  EXPECT_NE(skipped.skipped_reason.find(std::to_string(aux.size())), std::string::npos) << skipped.skipped_reason;
}

TEST(AuxDelayTest, MemoryEstimateCountsTheDenseContractionOnlyBelowItsLimit) {
  AugmentedSpace space;
  ASSERT_TRUE(AugmentedSpace::Create(20, 3, 4, &space).ok());
  const MemoryEstimate with = EstimateAuxDelayMemory(space, 2, 4, 1000000);
  const MemoryEstimate without = EstimateAuxDelayMemory(space, 2, 4, 0);
  const double jn = 20.0 * 9;
  EXPECT_GE(static_cast<double>(with.bytes - without.bytes), 8.0 * jn * jn * 8.0);
  EXPECT_NE(with.breakdown.find("auxiliary delay 2"), std::string::npos);
}

}  // namespace
}  // namespace bpql
