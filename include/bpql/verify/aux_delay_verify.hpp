// `bpql verify --aux-delay n`: the auxiliary-delay objects (docs/aux-delay.md) computed beside
// a finished verify result, reported as the `aux_delay` object of bpql-verify/1 and a few
// report lines. Nothing here changes the verify result or its document when the option is
// not given.
#pragma once

#include <nlohmann/json.hpp>
#include <string>

#include "bpql/operators/aux_delay.hpp"
#include "bpql/verify/verify.hpp"

namespace bpql {

struct AuxDelayResult {
  int aux_delay = 0;
  AugmentedSpace aux_space;      // the n-delayed augmented space (j_n states)
  int gram_rank = 0;             // rank of G_n = B_nᵀDB_n
  double gram_condition = 0.0;
  AuxBetaValues values;          // V_n (j_n)
  AuxBetaQ q_projected;          // Q_n projected (j_n x m)
  AuxSampledQ q_sampled;         // the sampled n-critic's fixed point (j_n x m)
  AuxContraction contraction;
  double residual_w_norm = 0.0;     // ||V̄ - B_n V_n||_W
  double projection_w_error = 0.0;  // ||V̄ - Π_n V̄||_W
  double q_residual_w_norm = 0.0;   // ||Q̄ - B_n Q_n||_{W π̄}
  double seconds = 0.0;
};

/// Refusals made before any work: InvalidArgument (named "--aux-delay") unless
/// 0 <= aux_delay <= request.space().delay(), or when the request runs on the matrix-free
/// engine (which never forms B_n); ResourceExhausted when the verify estimate plus
/// EstimateAuxDelayMemory exceeds the request's memory limit. Needs request.SetMdp done.
[[nodiscard]] Status CheckAuxDelayRequest(const VerifyRequest& request, int aux_delay, std::int64_t dense_limit);

/// Computes every auxiliary-delay object for the complete request whose RunVerify result is
/// `base` (its weights, ρ, V̄, Q̄ and R̄soft are reused), with the request's solve and iteration
/// options: B_n, Π_n, V_n, Q_n projected and sampled, the contraction numbers (dense, up to
/// `dense_limit` n-delayed states) and the residuals. Calls CheckAuxDelayRequest first.
/// NonFinite when a number that must be finite is not.
[[nodiscard]] Status RunAuxDelay(const VerifyRequest& request, const VerifyResult& base, int aux_delay,
                                 std::int64_t dense_limit, AuxDelayResult* result);

/// The `aux_delay` object of bpql-verify/1: aux_delay, augmented_states (j_n), values,
/// values_iterated, q_projected, q_sampled (null where undefined), q_sampled_weight,
/// residual_w_norm, projection_w_error, q_residual_w_norm, contraction {gamma, modulus,
/// spectral_radius, bounded, computed, skipped} and diagnostics.
nlohmann::json AuxDelayJson(const AuxDelayResult& result);

/// The report lines (appended after VerifyReport's).
std::string AuxDelayReport(const AuxDelayResult& result, double gamma);

}  // namespace bpql
