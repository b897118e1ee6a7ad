// The tanh-squashed Gaussian policy of SAC, batched.
//
// The actor network outputs, per sample, the mean mu (rows 0..A-1) and the log standard
// deviation (rows A..2A-1, clamped to [kLogStdMin, kLogStdMax]) of a Gaussian u ~ N(mu, sigma^2)
// on R^A. The agent's (unit) action is t = tanh(u) in (-1, 1)^A; the environment receives
// a = scale * t + offset, which maps (-1, 1) onto the action bounds. The exact density is
//   log pi(a) = sum_i [ log N(u_i; mu_i, sigma_i) - log(1 - tanh(u_i)^2) - log scale_i ],
// with log(1 - tanh(u)^2) = 2 (log 2 - u - softplus(-2u)) evaluated stably.
#pragma once

#include <vector>

#include "bpql/deep/nn/mlp.hpp"

namespace bpql::deep {

inline constexpr float kLogStdMin = -20.0f;
inline constexpr float kLogStdMax = 2.0f;

/// Affine map between unit actions (-1, 1)^A and the environment's bounds.
struct ActionScaling {
  std::vector<double> scale, offset;
  /// Builds the map for bounds low < high (component-wise).
  static ActionScaling FromBounds(const std::vector<double>& low, const std::vector<double>& high);
  /// Sum of log scale_i: the Jacobian term of the rescaling.
  double LogScaleSum() const;
  /// a = scale * t + offset, for one action.
  void ToEnv(const float* unit, double* env) const;
  /// t = (a - offset) / scale, for one action.
  void ToUnit(const double* env, float* unit) const;
};

/// Draws unit actions by reparameterisation: for each column b, u = mu + sigma * noise(:, b),
/// t = tanh(u). Writes t (A x B) and log pi of the rescaled action (1 x B), where
/// `log_scale_sum` is ActionScaling::LogScaleSum() (0 for the density of t itself).
/// `actor_out` is 2A x B; `noise` is A x B of standard normal draws.
void SampleSquashedGaussian(const Matrix& actor_out, const Matrix& noise, float log_scale_sum, Matrix* t,
                            RowVector* log_prob);

/// The deterministic (evaluation) action t = tanh(mu), A x B.
void MeanSquashedAction(const Matrix& actor_out, Matrix* t);

/// Backward pass of SampleSquashedGaussian with the noise held fixed: given dL/dt (A x B) and
/// dL/dlog_prob (1 x B), writes dL/d(actor_out) (2A x B). Entries whose log std is clamped
/// get zero gradient.
void SquashedGaussianBackward(const Matrix& actor_out, const Matrix& noise, const Matrix& t, const Matrix& d_t,
                              const RowVector& d_log_prob, Matrix* d_actor_out);

/// Fills `m` with standard normal draws from `rng`.
void FillNormal(Rng& rng, Matrix* m);

}  // namespace bpql::deep
