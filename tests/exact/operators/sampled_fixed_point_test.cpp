// The sampled critic loss's fixed point (include/bpql/operators/sampled_fixed_point.hpp): its defining
// equation under the stationary joint law of (s̄_t, s_t, a_t, s̄_{t+1}, s_{t+1}), enumerated
// here with dense matrices and the index order decoded by hand, and its relation to the
// projected fixed point. (The comparison with the hidden-window dense reference and d = 0
// are in verify_test.cpp.)
#include "bpql/operators/sampled_fixed_point.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <vector>

#include "bpql/operators/evaluation.hpp"
#include "bpql/delay/policy.hpp"
#include "bpql/operators/projection.hpp"
#include "bpql/operators/stationary.hpp"
#include "random_cases.hpp"
#include "test_util.hpp"

namespace bpql {
namespace {

using testing::Tolerance;

struct Prepared {
  testing::BuiltCase built;
  Eigen::VectorXd stationary;
  bool irreducible = false;
};

Prepared Prepare(const testing::RandomCase& c) {
  Prepared p;
  p.built = testing::BuildCase(c);
  const SparseRowMatrix chain = AugmentedChain(p.built.mdp, p.built.space, p.built.policy);
  StationaryResult st;
  if (!StationaryDistribution(chain, {}, &st).ok()) std::abort();
  p.stationary = st.distribution;
  p.irreducible = st.irreducible;
  return p;
}

// The stationary joint law, enumerated: s̄_t = (x, a_1..a_d) ~ ρ, a_t ~ π̄(·|s̄_t),
// s_{t+1-d} = x' ~ P_{a_1}(x, ·), s_t ~ e_{x'} P_{a_2}..P_{a_d}, s_{t+1} ~ P_{a_t}(s_t, ·) and
// s̄_{t+1} = (x', a_2..a_d, a_t) (for d = 0: s_t = x, s̄_{t+1} = s_{t+1}). Returns c(s, a) and
// the expected target sum_a' π̄(a'|s̄_{t+1})(Q(s_{t+1}, a') - α log π̄(a'|s̄_{t+1})) times
// 1{s_t = s, a_t = a}.
struct JointLaw {
  Eigen::MatrixXd weight;       // n x m
  Eigen::MatrixXd target_mass;  // n x m
};

JointLaw Enumerate(const FiniteMdp& mdp, int d, const RowMatrix& policy, const Eigen::VectorXd& rho,
                   const Eigen::MatrixXd& q, double alpha) {
  const int n = mdp.num_states, m = mdp.num_actions;
  std::vector<Eigen::MatrixXd> p(m);
  for (int a = 0; a < m; ++a) p[a] = Eigen::MatrixXd(mdp.P(a));
  long long windows = 1;
  for (int k = 0; k < d; ++k) windows *= m;
  JointLaw law{Eigen::MatrixXd::Zero(n, m), Eigen::MatrixXd::Zero(n, m)};
  auto next_value = [&](long long next, int s2) {
    double v = 0.0;
    for (int a2 = 0; a2 < m; ++a2) {
      const double pi = policy(next, a2);
      if (pi > 0.0) v += pi * (q(s2, a2) - alpha * std::log(pi));
    }
    return v;
  };
  for (long long i = 0; i < rho.size(); ++i) {
    if (rho[i] == 0.0) continue;
    const int x = static_cast<int>(i / windows);
    std::vector<int> acts(d);
    long long w = i % windows;
    for (int k = d - 1; k >= 0; --k) {
      acts[k] = static_cast<int>(w % m);
      w /= m;
    }
    for (int a = 0; a < m; ++a) {
      const double pa = rho[i] * policy(i, a);
      if (pa == 0.0) continue;
      if (d == 0) {
        law.weight(x, a) += pa;
        for (int s2 = 0; s2 < n; ++s2)
          if (p[a](x, s2) > 0.0) law.target_mass(x, a) += pa * p[a](x, s2) * next_value(s2, s2);
        continue;
      }
      for (int x1 = 0; x1 < n; ++x1) {
        const double px = p[acts[0]](x, x1);
        if (px == 0.0) continue;
        Eigen::RowVectorXd beta = Eigen::RowVectorXd::Unit(n, x1);
        long long next_window = 0;
        for (int k = 1; k < d; ++k) {
          beta = beta * p[acts[k]];
          next_window = next_window * m + acts[k];
        }
        next_window = next_window * m + a;
        const long long next = x1 * windows + next_window;
        for (int s = 0; s < n; ++s) {
          const double ws = pa * px * beta[s];
          if (ws == 0.0) continue;
          law.weight(s, a) += ws;
          for (int s2 = 0; s2 < n; ++s2)
            if (p[a](s, s2) > 0.0) law.target_mass(s, a) += ws * p[a](s, s2) * next_value(next, s2);
        }
      }
    }
  }
  return law;
}

TEST(SampledFixedPointTest, SolvesItsDefiningEquationUnderTheStationaryJointLaw) {
  // On defined pairs Q(s,a) = R(s,a) + γ E[sum_a' π̄(a'|s̄')(Q(s',a') - α log π̄) | s_t=s, a_t=a]
  // (tolerance 1e-9 relative); weight = c(s,a) = sum_s̄ ρ π̄(a|s̄) b(s̄)[s] sums to 1; defined is
  // c > 0 and q is NaN exactly where undefined; the reported residual is small.
  int checked = 0, with_undefined = 0;
  for (const auto& c : testing::MakeRandomCases(30, 300, 1 << 30, 73)) {
    const Prepared prep = Prepare(c);
    const auto& b = prep.built;
    SCOPED_TRACE(c.Describe());
    SampledBetaQ r;
    const Status st = SolveBetaQSampled(b.mdp, b.space, b.policy, prep.stationary, c.alpha, &r);
    ASSERT_TRUE(st.ok()) << st.message();
    ASSERT_EQ(r.q.rows(), c.n);
    ASSERT_EQ(r.q.cols(), c.m);
    const JointLaw law = Enumerate(b.mdp, c.delay, b.policy, prep.stationary, r.q, c.alpha);
    EXPECT_LE(testing::MaxAbsDifference(r.weight, law.weight), Tolerance(1e-13));
    EXPECT_NEAR(r.weight.sum(), 1.0, Tolerance(1e-12));
    double scale = 1.0;
    for (int s = 0; s < c.n; ++s)
      for (int a = 0; a < c.m; ++a) {
        EXPECT_EQ(r.defined(s, a), r.weight(s, a) > 0.0);
        EXPECT_EQ(std::isnan(r.q(s, a)), !r.defined(s, a));
        if (law.weight(s, a) == 0.0 || law.weight(s, a) > 1e-12) {
          EXPECT_EQ(r.defined(s, a), law.weight(s, a) > 0.0) << s << "," << a;
        }
        if (r.defined(s, a)) scale = std::max(scale, 1.0 + std::abs(r.q(s, a)));
      }
    with_undefined += r.defined.all() ? 0 : 1;
    for (int s = 0; s < c.n; ++s)
      for (int a = 0; a < c.m; ++a) {
        if (!r.defined(s, a)) continue;
        const double backup = b.mdp.rewards(s, a) + c.gamma * law.target_mass(s, a) / law.weight(s, a);
        EXPECT_NEAR(r.q(s, a), backup, Tolerance(1e-9) * scale) << "pair " << s << "," << a;
      }
    EXPECT_LE(r.bellman_residual, Tolerance(1e-10) * scale);
    ++checked;
  }
  EXPECT_EQ(checked, 30);
  EXPECT_GE(with_undefined, 1);  // some cases have states s_t never occupies
}

// Sampled and projected (weights ρ) beta Q-values on the defined pairs.
double MaxDefinedDifference(const Prepared& prep, double alpha, SampledBetaQ* sampled, BetaQValues* projected) {
  const auto& b = prep.built;
  if (!SolveBetaQSampled(b.mdp, b.space, b.policy, prep.stationary, alpha, sampled).ok()) return INFINITY;
  const RowMatrix belief = BeliefMatrix(b.mdp, b.space);
  ProjectedIterationOptions options;
  options.run_iteration = false;
  if (!SolveBetaQProjected(b.mdp, b.space, belief, AugmentedRewards(b.mdp, belief), b.policy, prep.stationary, alpha,
                           options, projected)
           .ok())
    return INFINITY;
  double worst = 0.0;
  for (Eigen::Index s = 0; s < sampled->q.rows(); ++s)
    for (Eigen::Index a = 0; a < sampled->q.cols(); ++a)
      if (sampled->defined(s, a)) worst = std::max(worst, std::abs(sampled->q(s, a) - projected->direct(s, a)));
  return worst;
}

TEST(SampledFixedPointTest, AgreesWithTheProjectedFixedPointWhenBeliefsAreDeterministic) {
  // Deterministic MDP (branching 1): every belief is one-hot, so regressing on s_t and
  // projecting on b(s̄_t) fit the same averages; tolerance 1e-9 relative on defined pairs.
  for (const auto& c0 : testing::MakeRandomCases(25, 300, 1 << 30, 79)) {
    auto c = c0;
    c.branching = 1;
    const Prepared prep = Prepare(c);
    SCOPED_TRACE(c.Describe());
    SampledBetaQ sampled;
    BetaQValues projected;
    const double difference = MaxDefinedDifference(prep, c.alpha, &sampled, &projected);
    double scale = 1.0;
    for (Eigen::Index s = 0; s < sampled.q.rows(); ++s)
      for (Eigen::Index a = 0; a < sampled.q.cols(); ++a)
        if (sampled.defined(s, a)) scale = std::max(scale, 1.0 + std::abs(sampled.q(s, a)));
    EXPECT_LE(difference, Tolerance(1e-9) * scale);
  }
}

TEST(SampledFixedPointTest, DiffersFromTheProjectedFixedPointUnderStochasticDelay) {
  // With branching >= 2 and d >= 1 the two fixed points differ (by > 1e-6) in most cases.
  int checked = 0, differ = 0;
  for (const auto& c : testing::MakeRandomCases(40, 300, 1 << 30, 83, 2)) {
    if (c.delay == 0) continue;
    const Prepared prep = Prepare(c);
    if (!prep.irreducible) continue;
    SampledBetaQ sampled;
    BetaQValues projected;
    const double difference = MaxDefinedDifference(prep, c.alpha, &sampled, &projected);
    ASSERT_TRUE(std::isfinite(difference)) << c.Describe();
    ++checked;
    differ += difference > 1e-6 ? 1 : 0;
  }
  EXPECT_GE(checked, 10);
  EXPECT_GE(2 * differ, checked) << differ << " of " << checked;
}

}  // namespace
}  // namespace bpql
