// GCC 12 warns inside its own AVX-512 intrinsics header (the deliberate `__Y = __Y` of
// _mm512_undefined_epi32) once Eigen's vectorised sin/cos is inlined into FillNormal. The
// warning is located in that header, so it is silenced for the included headers only.
#pragma GCC diagnostic push
#pragma GCC diagnostic ignored "-Wuninitialized"
#include "bpql/deep/agents/policy.hpp"

#include <algorithm>
#include <cstdint>
#include <cmath>
#include <numbers>
#pragma GCC diagnostic pop

namespace bpql::deep {

ActionScaling ActionScaling::FromBounds(const std::vector<double>& low, const std::vector<double>& high) {
  ActionScaling s;
  for (std::size_t i = 0; i < low.size(); ++i) {
    s.scale.push_back(0.5 * (high[i] - low[i]));
    s.offset.push_back(0.5 * (high[i] + low[i]));
  }
  return s;
}

double ActionScaling::LogScaleSum() const {
  double sum = 0.0;
  for (double v : scale) sum += std::log(v);
  return sum;
}

void ActionScaling::ToEnv(const float* unit, double* env) const {
  for (std::size_t i = 0; i < scale.size(); ++i) env[i] = scale[i] * static_cast<double>(unit[i]) + offset[i];
}

void ActionScaling::ToUnit(const double* env, float* unit) const {
  for (std::size_t i = 0; i < scale.size(); ++i) unit[i] = static_cast<float>((env[i] - offset[i]) / scale[i]);
}

void SampleSquashedGaussian(const Matrix& actor_out, const Matrix& noise, float log_scale_sum, Matrix* t,
                            RowVector* log_prob) {
  // Whole-array expressions (Eigen vectorises exp, tanh and log1p). The scratch is per thread
  // and only grows: acting (batch 1) and updating (batch 256) alternate in training, and a
  // resize per call would allocate every step.
  const Eigen::Index a_dim = noise.rows(), batch = noise.cols();
  const float half_log_2pi = 0.5f * std::log(2.0f * std::numbers::pi_v<float>);
  thread_local Eigen::ArrayXf scratch;
  if (scratch.size() < 2 * a_dim * batch) scratch.resize(2 * a_dim * batch);
  Eigen::Map<Eigen::ArrayXXf> log_std(scratch.data(), a_dim, batch), u(scratch.data() + a_dim * batch, a_dim, batch);
  const auto eps = noise.array();
  log_std = actor_out.bottomRows(a_dim).array().max(kLogStdMin).min(kLogStdMax);
  u = actor_out.topRows(a_dim).array() + log_std.exp() * eps;
  t->array() = u.tanh();
  // log(1 - tanh(u)^2) = 2 (log 2 - u - softplus(-2u)), with softplus(x) = max(x, 0) +
  // log1p(exp(-|x|)) free of overflow and cancellation for large |u|.
  log_std = -0.5f * eps.square() - log_std - half_log_2pi -
            2.0f * (std::numbers::ln2_v<float> - u - ((-2.0f * u).max(0.0f) + (-2.0f * u.abs()).exp().log1p()));
  log_prob->array() = log_std.colwise().sum() - log_scale_sum;
}

void MeanSquashedAction(const Matrix& actor_out, Matrix* t) {
  const Eigen::Index a_dim = actor_out.rows() / 2;
  *t = actor_out.topRows(a_dim).array().tanh().matrix();
}

void SquashedGaussianBackward(const Matrix& actor_out, const Matrix& noise, const Matrix& t, const Matrix& d_t,
                              const RowVector& d_log_prob, Matrix* d_actor_out) {
  const Eigen::Index a_dim = noise.rows();
  const auto raw = actor_out.bottomRows(a_dim).array();
  const auto ti = t.array();
  const auto w = d_log_prob.array();
  // d log_prob / du = 2 tanh(u); d t / du = 1 - tanh(u)^2; u = mu + exp(log_std) * eps.
  auto d_u = d_actor_out->topRows(a_dim).array();
  d_u = (2.0f * ti).rowwise() * w + d_t.array() * (1.0f - ti.square());
  // d / d log_std = -w + d_u exp(log_std) eps, and 0 where the clamp is active.
  const auto clamped = raw < kLogStdMin || raw > kLogStdMax;
  d_actor_out->bottomRows(a_dim).array() =
      clamped.select(0.0f, (d_u * raw.max(kLogStdMin).min(kLogStdMax).exp() * noise.array()).rowwise() - w);
}

void FillNormal(Rng& rng, Matrix* m) {
  // Box-Muller in float, vectorised by Eigen: the rng only supplies the uniforms (serially,
  // so the stream is the same on any thread count); log, sqrt, sin and cos run on whole
  // arrays. A 24-bit u1 in (0, 1) bounds |x| by 5.9, a tail of probability 4e-9.
  const Eigen::Index n = m->size(), pairs = (n + 1) / 2;
  thread_local Eigen::ArrayXf u1, u2, r, theta;
  if (u1.size() < pairs) {
    u1.resize(pairs);
    u2.resize(pairs);
    r.resize(pairs);
    theta.resize(pairs);
  }
  for (Eigen::Index i = 0; i < pairs; ++i) {
    const std::uint64_t bits = rng.Next();
    // Two 24-bit uniforms from one draw; u1 at the centre of its cell, never 0.
    u1[i] = (static_cast<float>(bits >> 40) + 0.5f) * 0x1.0p-24f;
    u2[i] = static_cast<float>((bits >> 16) & 0xFFFFFF) * 0x1.0p-24f;
  }
  auto head = [pairs](Eigen::ArrayXf& a) { return a.head(pairs); };
  head(r) = (-2.0f * head(u1).log()).sqrt();
  head(theta) = (2.0f * std::numbers::pi_v<float>)*head(u2);
  // The cosine halves of the pairs fill the first half of m, the sine halves the second.
  const Eigen::Index even = n / 2;
  Eigen::Map<Eigen::ArrayXf>(m->data(), even) = r.head(even) * theta.head(even).cos();
  Eigen::Map<Eigen::ArrayXf>(m->data() + even, even) = r.head(even) * theta.head(even).sin();
  if (n % 2 == 1) m->data()[n - 1] = r[even] * std::cos(theta[even]);
}

}  // namespace bpql::deep
