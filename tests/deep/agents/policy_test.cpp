#include "bpql/deep/agents/policy.hpp"

#include <algorithm>
#include <cmath>
#include <numbers>

#include <gtest/gtest.h>

namespace bpql::deep {
namespace {

double NormalCdf(double x) { return 0.5 * std::erfc(-x / std::numbers::sqrt2); }

// CDF of a = scale * tanh(mu + sigma * eps) + offset (monotone in eps).
double SquashedCdf(double a, double mu, double sigma, double scale, double offset) {
  return NormalCdf((std::atanh((a - offset) / scale) - mu) / sigma);
}

// exp(log_prob) against the density obtained by differentiating the CDF of the rescaled
// action numerically, for a 2-D action with different bounds per component.
TEST(PolicyTest, LogProbMatchesFiniteDifferenceDensityOfRescaledAction) {
  const ActionScaling scaling = ActionScaling::FromBounds({-2.0, 0.0}, {2.0, 3.0});
  Matrix out(4, 5), noise(2, 5), t(2, 5);
  RowVector lp(5);
  const float mus[5] = {0.0f, 0.7f, -1.2f, 0.3f, 2.0f};
  const float log_stds[5] = {0.0f, -0.5f, 0.4f, -1.5f, 0.2f};
  const float eps[5] = {0.3f, -1.1f, 0.8f, 2.0f, -0.4f};
  for (int b = 0; b < 5; ++b) {
    out(0, b) = mus[b];
    out(1, b) = -mus[b] * 0.5f;
    out(2, b) = log_stds[b];
    out(3, b) = log_stds[(b + 1) % 5];
    noise(0, b) = eps[b];
    noise(1, b) = eps[(b + 2) % 5];
  }
  SampleSquashedGaussian(out, noise, static_cast<float>(scaling.LogScaleSum()), &t, &lp);
  for (int b = 0; b < 5; ++b) {
    double density = 1.0;
    for (int i = 0; i < 2; ++i) {
      const double mu = out(i, b), sigma = std::exp(static_cast<double>(out(2 + i, b)));
      const double u = mu + sigma * noise(i, b);
      const double a = scaling.scale[i] * std::tanh(u) + scaling.offset[i];
      const double h = 1e-5 * scaling.scale[i];
      density *= (SquashedCdf(a + h, mu, sigma, scaling.scale[i], scaling.offset[i]) -
                  SquashedCdf(a - h, mu, sigma, scaling.scale[i], scaling.offset[i])) / (2 * h);
    }
    EXPECT_NEAR(lp[b], std::log(density), 2e-3) << "sample " << b;
  }
}

// Far in the tails, the stable correction still agrees with the exact formula in double.
TEST(PolicyTest, LogProbIsStableForSaturatedActions) {
  Matrix out(2, 1), noise(1, 1), t(1, 1);
  RowVector lp(1);
  out << 6.0f, 0.5f;
  noise << 2.0f;
  SampleSquashedGaussian(out, noise, 0.0f, &t, &lp);
  const double sigma = std::exp(0.5), u = 6.0 + sigma * 2.0;
  const double exact = -0.5 * 4.0 - 0.5 - 0.5 * std::log(2 * std::numbers::pi) -
                       (2.0 * (std::numbers::ln2 - u - std::log1p(std::exp(-2.0 * u))));
  EXPECT_TRUE(std::isfinite(lp[0]));
  EXPECT_NEAR(lp[0], exact, 1e-3 * std::abs(exact));
}

// Far in the tails (|u| up to 40, both clamps of log_std active) the log-probability stays
// finite and equals the same formula in double precision with log1p(-tanh^2) replaced by its
// exact asymptote; the gradient through a clamped log_std is zero.
TEST(PolicyTest, ExtremeActionsKeepExactLogProbAndClampedGradient) {
  const int a_dim = 2, batch = 4;
  Matrix out(2 * a_dim, batch), noise(a_dim, batch), t(a_dim, batch), d_out(2 * a_dim, batch);
  RowVector lp(batch), w = RowVector::Constant(batch, 0.7f);
  const float mus[4] = {-40.0f, -9.0f, 9.0f, 40.0f};
  for (int b = 0; b < batch; ++b) {
    out(0, b) = mus[b];
    out(1, b) = 0.1f * static_cast<float>(b);
    out(2, b) = -25.0f;  // below kLogStdMin
    out(3, b) = 5.0f;    // above kLogStdMax
    noise(0, b) = 0.3f;
    noise(1, b) = -1.2f;
  }
  SampleSquashedGaussian(out, noise, 0.0f, &t, &lp);
  for (int b = 0; b < batch; ++b) {
    double want = 0.0;
    for (int i = 0; i < a_dim; ++i) {
      const double ls = std::clamp(static_cast<double>(out(a_dim + i, b)), double(kLogStdMin), double(kLogStdMax));
      const double eps = noise(i, b), u = out(i, b) + std::exp(ls) * eps;
      // log(1 - tanh(u)^2) = log 4 - 2|u| - 2 log1p(exp(-2|u|)), exact for every u.
      const double log_1mt2 = std::log(4.0) - 2.0 * std::abs(u) - 2.0 * std::log1p(std::exp(-2.0 * std::abs(u)));
      want += -0.5 * eps * eps - ls - 0.5 * std::log(2.0 * std::numbers::pi) - log_1mt2;
    }
    ASSERT_TRUE(std::isfinite(lp[b]));
    EXPECT_NEAR(lp[b], want, 1e-5 * std::max(1.0, std::abs(want))) << b;
  }
  Matrix d_t = Matrix::Ones(a_dim, batch);
  SquashedGaussianBackward(out, noise, t, d_t, w, &d_out);
  for (int b = 0; b < batch; ++b)
    for (int i = 0; i < a_dim; ++i) {
      EXPECT_EQ(d_out(a_dim + i, b), 0.0f) << "clamped log_std must get no gradient";
      EXPECT_TRUE(std::isfinite(d_out(i, b)));
    }
}

// FillNormal's draws have the standard normal's moments and tails. 400,000 draws (odd-sized
// matrices, so the unpaired last entry is covered too): the standard errors are 0.0016 for the
// mean, 0.0022 for the variance, 0.016 for the fourth moment and 3.4e-4 for P(|x| > 1.96);
// each bound is about five of them.
TEST(PolicyTest, FillNormalHasStandardNormalMoments) {
  Rng rng(11);
  Matrix m(7, 57143);  // 400,001 entries
  double sum = 0, sum2 = 0, sum4 = 0;
  long beyond = 0;
  FillNormal(rng, &m);
  const double n = static_cast<double>(m.size());
  for (Eigen::Index i = 0; i < m.size(); ++i) {
    const double x = m.data()[i];
    ASSERT_TRUE(std::isfinite(x));
    sum += x;
    sum2 += x * x;
    sum4 += x * x * x * x;
    beyond += std::abs(x) > 1.959964 ? 1 : 0;
  }
  EXPECT_NEAR(sum / n, 0.0, 0.008);
  EXPECT_NEAR(sum2 / n, 1.0, 0.011);
  EXPECT_NEAR(sum4 / n, 3.0, 0.075);
  EXPECT_NEAR(static_cast<double>(beyond) / n, 0.05, 0.0017);
  // Two fills from one stream differ (the stream advances), and a reseeded stream repeats.
  Matrix again(7, 57143), first(7, 57143);
  FillNormal(rng, &again);
  EXPECT_GT((again - m).cwiseAbs().maxCoeff(), 1.0f);
  Rng replay(11);
  FillNormal(replay, &first);
  EXPECT_EQ(first, m);
}

// L = sum(C .* t) + sum(w .* log_prob) with the noise fixed; backward against central
// differences on the actor outputs (float, step 1e-3, tolerance 2e-3).
TEST(PolicyTest, BackwardMatchesFiniteDifferences) {
  Rng rng(4);
  const int a_dim = 3, batch = 4;
  Matrix out(2 * a_dim, batch), noise(a_dim, batch), c(a_dim, batch), t(a_dim, batch), d_out(2 * a_dim, batch);
  RowVector w(batch), lp(batch);
  FillNormal(rng, &out);
  out.bottomRows(a_dim) *= 0.5f;
  FillNormal(rng, &noise);
  FillNormal(rng, &c);
  for (int b = 0; b < batch; ++b) w[b] = static_cast<float>(rng.Uniform(-1.0, 1.0));
  auto loss = [&](const Matrix& o) {
    Matrix tt(a_dim, batch);
    RowVector l(batch);
    SampleSquashedGaussian(o, noise, 0.3f, &tt, &l);
    return static_cast<double>((c.array() * tt.array()).sum()) + static_cast<double>((w.array() * l.array()).sum());
  };
  SampleSquashedGaussian(out, noise, 0.3f, &t, &lp);
  SquashedGaussianBackward(out, noise, t, c, w, &d_out);
  const float h = 1e-3f;
  for (int b = 0; b < batch; ++b)
    for (int r = 0; r < 2 * a_dim; ++r) {
      Matrix up = out, down = out;
      up(r, b) += h;
      down(r, b) -= h;
      EXPECT_NEAR((loss(up) - loss(down)) / (2 * h), d_out(r, b), 2e-3) << r << "," << b;
    }
}

TEST(PolicyTest, ClampedLogStdHasZeroGradientAndMeanActionIsTanhMu) {
  Matrix out(2, 2), noise(1, 2), t(1, 2), d_out(2, 2), d_t(1, 2);
  RowVector lp(2), w(2);
  out << 0.2f, -0.3f, 5.0f, -25.0f;  // log std 5 and -25: both clamped
  noise << 1.0f, -1.0f;
  d_t << 1.0f, 1.0f;
  w << 1.0f, 1.0f;
  SampleSquashedGaussian(out, noise, 0.0f, &t, &lp);
  SquashedGaussianBackward(out, noise, t, d_t, w, &d_out);
  EXPECT_EQ(d_out(1, 0), 0.0f);
  EXPECT_EQ(d_out(1, 1), 0.0f);
  Matrix mean(1, 2);
  MeanSquashedAction(out, &mean);
  EXPECT_FLOAT_EQ(mean(0, 0), std::tanh(0.2f));
  EXPECT_FLOAT_EQ(mean(0, 1), std::tanh(-0.3f));
}

TEST(PolicyTest, ActionScalingMapsUnitBoxOntoBounds) {
  const ActionScaling s = ActionScaling::FromBounds({-2.0, 1.0}, {2.0, 5.0});
  const float lo[2] = {-1.0f, -1.0f}, hi[2] = {1.0f, 1.0f};
  double a[2];
  s.ToEnv(lo, a);
  EXPECT_DOUBLE_EQ(a[0], -2.0);
  EXPECT_DOUBLE_EQ(a[1], 1.0);
  s.ToEnv(hi, a);
  EXPECT_DOUBLE_EQ(a[0], 2.0);
  EXPECT_DOUBLE_EQ(a[1], 5.0);
  float back[2];
  s.ToUnit(a, back);
  EXPECT_FLOAT_EQ(back[0], 1.0f);
  EXPECT_FLOAT_EQ(back[1], 1.0f);
  EXPECT_NEAR(s.LogScaleSum(), std::log(2.0) + std::log(2.0), 1e-12);
}

}  // namespace
}  // namespace bpql::deep
