#include "bpql/krylov.hpp"

#include <fmt/format.h>

#include <cmath>

namespace bpql {

Status BiCgStab(const LinearOperator& apply, const Eigen::VectorXd& b, double tolerance, int max_iterations,
                Eigen::VectorXd* x, KrylovReport* report) {
  const Eigen::Index size = b.size();
  if (x->size() != size) x->setZero(size);
  const double b_norm = b.norm();
  *report = {};
  if (b_norm == 0.0) {
    x->setZero();
    return Status::Ok();
  }
  Eigen::VectorXd r(size), r0(size), p(size), v(size), s(size), t(size);
  const double target = tolerance * b_norm;
  // The recurrence residual drifts from the true one b - Ax; when it claims convergence
  // (or breaks down) the true residual is recomputed and the method restarted from x.
  constexpr int kRestarts = 8;
  for (int restart = 0; restart <= kRestarts && report->iterations < max_iterations; ++restart) {
    apply(*x, &t);
    r = b - t;
    if (r.norm() <= target) break;
    r0 = r;
    p.setZero();
    v.setZero();
    double rho = 1.0, alpha = 1.0, omega = 1.0;
    while (report->iterations < max_iterations) {
      ++report->iterations;
      const double rho_new = r0.dot(r);
      if (rho_new == 0.0 || omega == 0.0) break;
      const double beta = (rho_new / rho) * (alpha / omega);
      rho = rho_new;
      p = r + beta * (p - omega * v);
      apply(p, &v);
      alpha = rho / r0.dot(v);
      s = r - alpha * v;
      if (s.norm() <= target) {
        *x += alpha * p;
        break;
      }
      apply(s, &t);
      const double tt = t.squaredNorm();
      omega = tt > 0.0 ? t.dot(s) / tt : 0.0;
      *x += alpha * p + omega * s;
      r = s - omega * t;
      if (r.norm() <= target) break;
    }
  }
  apply(*x, &t);
  report->relative_residual = (b - t).norm() / b_norm;
  if (!(report->relative_residual <= tolerance))
    return Status::NotConverged(fmt::format("BiCGSTAB reached a relative residual of {:.3g} after {} iterations (asked {:g})",
                                            report->relative_residual, report->iterations, tolerance));
  return Status::Ok();
}

}  // namespace bpql
