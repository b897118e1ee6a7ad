#include "bpql/deep/policy.hpp"

#include <algorithm>
#include <cmath>
#include <numbers>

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

namespace {
// log(1 - tanh(u)^2) without cancellation for large |u|.
inline float LogOneMinusTanhSquared(float u) {
  const float x = -2.0f * u;
  const float softplus = x > 20.0f ? x : std::log1p(std::exp(x));
  return 2.0f * (std::numbers::ln2_v<float> - u - softplus);
}
}  // namespace

void SampleSquashedGaussian(const Matrix& actor_out, const Matrix& noise, float log_scale_sum, Matrix* t,
                            RowVector* log_prob) {
  const Eigen::Index a_dim = noise.rows(), batch = noise.cols();
  const float half_log_2pi = 0.5f * std::log(2.0f * std::numbers::pi_v<float>);
  for (Eigen::Index b = 0; b < batch; ++b) {
    float lp = -log_scale_sum;
    for (Eigen::Index i = 0; i < a_dim; ++i) {
      const float mu = actor_out(i, b);
      const float log_std = std::clamp(actor_out(a_dim + i, b), kLogStdMin, kLogStdMax);
      const float eps = noise(i, b);
      const float u = mu + std::exp(log_std) * eps;
      (*t)(i, b) = std::tanh(u);
      lp += -0.5f * eps * eps - log_std - half_log_2pi - LogOneMinusTanhSquared(u);
    }
    (*log_prob)[b] = lp;
  }
}

void MeanSquashedAction(const Matrix& actor_out, Matrix* t) {
  const Eigen::Index a_dim = actor_out.rows() / 2;
  *t = actor_out.topRows(a_dim).array().tanh().matrix();
}

void SquashedGaussianBackward(const Matrix& actor_out, const Matrix& noise, const Matrix& t, const Matrix& d_t,
                              const RowVector& d_log_prob, Matrix* d_actor_out) {
  const Eigen::Index a_dim = noise.rows(), batch = noise.cols();
  for (Eigen::Index b = 0; b < batch; ++b) {
    const float w = d_log_prob[b];
    for (Eigen::Index i = 0; i < a_dim; ++i) {
      const float raw = actor_out(a_dim + i, b);
      const float log_std = std::clamp(raw, kLogStdMin, kLogStdMax);
      const float ti = t(i, b);
      // d log_prob / du = 2 tanh(u); d t / du = 1 - tanh(u)^2; u = mu + exp(log_std) * eps.
      const float d_u = w * 2.0f * ti + d_t(i, b) * (1.0f - ti * ti);
      (*d_actor_out)(i, b) = d_u;
      const bool clamped = raw < kLogStdMin || raw > kLogStdMax;
      (*d_actor_out)(a_dim + i, b) = clamped ? 0.0f : -w + d_u * std::exp(log_std) * noise(i, b);
    }
  }
}

void FillNormal(Rng& rng, Matrix* m) {
  float* p = m->data();
  for (Eigen::Index i = 0; i < m->size(); ++i) p[i] = static_cast<float>(rng.Normal());
}

}  // namespace bpql::deep
