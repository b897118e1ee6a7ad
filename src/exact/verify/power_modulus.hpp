// Private: the power method for the W-norm modulus that the matrix-free and petsc engines share.
#pragma once

#include <cmath>

#include "bpql/support/status.hpp"
#include "bpql/verify/verify.hpp"

namespace bpql {

/// ||A||_W of A = Π_W γP̄_π by the power method on A*A (A* = D⁻¹AᵀD, the W-adjoint, on the
/// support of the weights), from the start vector x: each iteration is one product A x and one
/// A*(A x) (Π_W is W-self-adjoint and idempotent, so Π_W(Ax) = Ax), and the estimate is
/// γ ||Π_W P̄ x||_W with ||x||_W = 1. It stops after `options.modulus_iterations` or at a
/// relative change below `options.modulus_tolerance`, and fills r's modulus, its method,
/// iterations and last change (a lower bound, never reported as exact). The engine supplies the
/// steps on its own storage:
///   Status forward(x, &ax)  y = Π_W P̄ x kept by the engine, ax = ||y||_W;
///   Status adjoint(&x)      x = D⁻¹ P̄ᵀ D y (0 where w = 0);
///   double norm(x)          ||x||_W;
///   void divide(&x, s)      x_i /= s, entry by entry (the same bits on any thread count).
template <typename Vector, typename Forward, typename Adjoint, typename Norm, typename Divide>
Status PowerMethodModulus(const VerifyOptions& options, double gamma, Vector& x, Forward&& forward, Adjoint&& adjoint,
                          Norm&& norm, Divide&& divide, VerifyResult* r) {
  double estimate = 0.0;
  divide(&x, norm(x));
  for (int k = 1; k <= options.modulus_iterations; ++k) {
    double ax = 0.0;
    BPQL_RETURN_IF_ERROR(forward(x, &ax));
    BPQL_RETURN_IF_ERROR(adjoint(&x));
    const double next_estimate = gamma * ax;
    r->modulus_change = estimate > 0 ? std::abs(next_estimate - estimate) / next_estimate : 1.0;
    estimate = next_estimate;
    r->modulus_iterations = k;
    const double length = norm(x);
    if (!(length > 0.0)) break;
    divide(&x, length);
    if (r->modulus_change < options.modulus_tolerance) break;
  }
  r->contraction.modulus = estimate;
  r->contraction.bounded = true;
  r->modulus_exact = false;
  r->modulus_method = "power";
  return Status::Ok();
}

}  // namespace bpql
