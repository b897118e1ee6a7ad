// PolicyHead (src/deep/agents/policy_head.cpp): one action from an actor's output, as every
// agent acts. Checked against the policy's own functions and its law.
#include "deep/agents/policy_head.hpp"  // private header (src/deep)

#include <gtest/gtest.h>

#include <cmath>
#include <vector>

#include "bpql/deep/agents/policy.hpp"
#include "deep/agents/discrete_sac.hpp"

namespace bpql::deep {
namespace {

Matrix ContinuousOutput() {
  Matrix out(6, 1);  // mu (3), then log std (3)
  out << 0.3f, -1.2f, 2.5f, -0.5f, 0.1f, -3.0f;
  return out;
}

TEST(PolicyHeadTest, DeterministicContinuousActionIsTanhOfTheMean) {
  PolicyHead head(3, false, 0.0f);
  Rng rng(1);
  float action[3];
  head.Act(ContinuousOutput(), true, rng, action);
  const Matrix out = ContinuousOutput();
  for (int i = 0; i < 3; ++i) EXPECT_FLOAT_EQ(action[i], std::tanh(out(i, 0))) << i;
  Rng untouched(1);
  EXPECT_EQ(rng.Uniform(), untouched.Uniform()) << "the mean action draws nothing";
}

// A draw is SampleSquashedGaussian with the normals FillNormal takes from the same generator:
// one per component, so that an agent's stream of draws is the same whichever network acts.
TEST(PolicyHeadTest, StochasticContinuousActionIsTheReparameterisedDrawOfTheSameNormals) {
  const float log_scale_sum = 0.7f;
  PolicyHead head(3, false, log_scale_sum);
  Rng rng(7), twin(7);
  for (int trial = 0; trial < 20; ++trial) {
    float action[3];
    head.Act(ContinuousOutput(), false, rng, action);
    Matrix noise = Matrix::Zero(3, 1), t = Matrix::Zero(3, 1);
    RowVector log_prob = RowVector::Zero(1);
    FillNormal(twin, &noise);
    SampleSquashedGaussian(ContinuousOutput(), noise, log_scale_sum, &t, &log_prob);
    for (int i = 0; i < 3; ++i) {
      EXPECT_EQ(action[i], t(i, 0)) << trial << " " << i;
      EXPECT_GT(action[i], -1.0f);
      EXPECT_LT(action[i], 1.0f);
    }
  }
  EXPECT_EQ(rng.Uniform(), twin.Uniform()) << "as many draws as FillNormal's";
}

TEST(PolicyHeadTest, DeterministicDiscreteActionIsTheOneHotArgMax) {
  PolicyHead head(4, true, 0.0f);
  Matrix logits(4, 1);
  logits << 0.1f, 2.0f, 2.0f, -1.0f;
  Rng rng(3);
  float action[4];
  head.Act(logits, true, rng, action);
  EXPECT_EQ(std::vector<float>(action, action + 4), (std::vector<float>{0, 1, 0, 0})) << "the first of equal ones";
}

// Stochastic discrete actions follow softmax(logits): frequencies over 40000 draws within 5
// standard errors of the probabilities, each draw one-hot.
TEST(PolicyHeadTest, StochasticDiscreteActionsFollowTheSoftmaxLaw) {
  PolicyHead head(3, true, 0.0f);
  Matrix logits(3, 1);
  logits << 0.5f, -0.3f, 1.1f;
  Matrix p = Matrix::Zero(3, 1), log_p = Matrix::Zero(3, 1);
  Softmax(logits, &p, &log_p);
  Rng rng(11);
  const int draws = 40000;
  std::vector<int> counts(3, 0);
  for (int k = 0; k < draws; ++k) {
    float action[3];
    head.Act(logits, false, rng, action);
    int ones = 0;
    for (int i = 0; i < 3; ++i) {
      EXPECT_TRUE(action[i] == 0.0f || action[i] == 1.0f);
      if (action[i] == 1.0f) {
        ++ones;
        ++counts[i];
      }
    }
    ASSERT_EQ(ones, 1);
  }
  for (int i = 0; i < 3; ++i) {
    const double q = p(i, 0), se = std::sqrt(q * (1 - q) / draws);
    EXPECT_NEAR(static_cast<double>(counts[i]) / draws, q, 5 * se) << i;
  }
}

}  // namespace
}  // namespace bpql::deep
