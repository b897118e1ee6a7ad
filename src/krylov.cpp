#include "bpql/krylov.hpp"

#include <fmt/format.h>

#include <algorithm>
#include <cmath>

namespace bpql {

namespace {

// BiCGSTAB's vector work, fused into five passes per iteration and shared by the threads
// (at j ≈ 3·10^6 the eleven separate single-threaded Eigen passes cost as much as the two
// operator products). Static schedules keep the reductions reproducible for a fixed number
// of threads.
constexpr Eigen::Index kParallelSize = 1 << 15;

double Dot(const Eigen::VectorXd& x, const Eigen::VectorXd& y) {
  const Eigen::Index size = x.size();
  const double* a = x.data();
  const double* b = y.data();
  double sum = 0.0;
#pragma omp parallel for simd schedule(static) reduction(+ : sum) if (size > kParallelSize)
  for (Eigen::Index i = 0; i < size; ++i) sum += a[i] * b[i];
  return sum;
}

// Common start of both solvers: x sized to b (zero if it was not), a fresh report, and ||b||;
// for b = 0 the answer is x = 0, set here.
double StartSolve(const Eigen::VectorXd& b, Eigen::VectorXd* x, KrylovReport* report) {
  if (x->size() != b.size()) x->setZero(b.size());
  *report = {};
  const double b_norm = b.norm();
  if (b_norm == 0.0) x->setZero();
  return b_norm;
}

}  // namespace

Status BiCgStab(const LinearOperator& apply, const Eigen::VectorXd& b, double tolerance, int max_iterations,
                Eigen::VectorXd* x, KrylovReport* report) {
  const Eigen::Index size = b.size();
  const double b_norm = StartSolve(b, x, report);
  if (b_norm == 0.0) return Status::Ok();
  Eigen::VectorXd r(size), r0(size), p(size), v(size), s(size), t(size);
  double* const xd = x->data();
  double* const rd = r.data();
  double* const r0d = r0.data();
  double* const pd = p.data();
  double* const sd = s.data();
  const double* const bd = b.data();
  // v and t are the operator's outputs: re-read their data after each product, in case it
  // reallocated them.
  const double* vd = v.data();
  const double* td = t.data();
  const bool parallel = size > kParallelSize;
  const double target = tolerance * b_norm;
  // The recurrence residual drifts from the true one b - Ax; when it claims convergence
  // (or breaks down) the true residual is recomputed and the method restarted from x.
  constexpr int kRestarts = 8;
  for (int restart = 0; restart <= kRestarts && report->iterations < max_iterations; ++restart) {
    apply(*x, &t);
    td = t.data();
    double rr = 0.0;
#pragma omp parallel for simd schedule(static) reduction(+ : rr) if (parallel)
    for (Eigen::Index i = 0; i < size; ++i) {
      rd[i] = bd[i] - td[i];
      r0d[i] = rd[i];
      pd[i] = 0.0;
      v[i] = 0.0;
      rr += rd[i] * rd[i];
    }
    if (std::sqrt(rr) <= target) break;
    double rho = 1.0, alpha = 1.0, omega = 1.0, rho_new = rr;  // r0 = r: r0·r = r·r
    while (report->iterations < max_iterations) {
      ++report->iterations;
      if (rho_new == 0.0 || omega == 0.0) break;
      const double beta = (rho_new / rho) * (alpha / omega);
      rho = rho_new;
#pragma omp parallel for simd schedule(static) if (parallel)
      for (Eigen::Index i = 0; i < size; ++i) pd[i] = rd[i] + beta * (pd[i] - omega * vd[i]);
      apply(p, &v);
      vd = v.data();
      alpha = rho / Dot(r0, v);
      double ss = 0.0;
#pragma omp parallel for simd schedule(static) reduction(+ : ss) if (parallel)
      for (Eigen::Index i = 0; i < size; ++i) {
        sd[i] = rd[i] - alpha * vd[i];
        ss += sd[i] * sd[i];
      }
      if (std::sqrt(ss) <= target) {
#pragma omp parallel for simd schedule(static) if (parallel)
        for (Eigen::Index i = 0; i < size; ++i) xd[i] += alpha * pd[i];
        break;
      }
      apply(s, &t);
      td = t.data();
      double tt = 0.0, ts = 0.0;
#pragma omp parallel for simd schedule(static) reduction(+ : tt, ts) if (parallel)
      for (Eigen::Index i = 0; i < size; ++i) {
        tt += td[i] * td[i];
        ts += td[i] * sd[i];
      }
      omega = tt > 0.0 ? ts / tt : 0.0;
      double r_sq = 0.0, r0r = 0.0;
#pragma omp parallel for simd schedule(static) reduction(+ : r_sq, r0r) if (parallel)
      for (Eigen::Index i = 0; i < size; ++i) {
        xd[i] += alpha * pd[i] + omega * sd[i];
        rd[i] = sd[i] - omega * td[i];
        r_sq += rd[i] * rd[i];
        r0r += r0d[i] * rd[i];
      }
      rho_new = r0r;
      if (std::sqrt(r_sq) <= target) break;
    }
  }
  apply(*x, &t);
  report->relative_residual = (b - t).norm() / b_norm;
  if (!(report->relative_residual <= tolerance))
    return Status::NotConverged(fmt::format("BiCGSTAB reached a relative residual of {:.3g} after {} iterations (asked {:g})",
                                            report->relative_residual, report->iterations, tolerance));
  return Status::Ok();
}

Status Gmres(const LinearOperator& apply, const Eigen::VectorXd& b, double tolerance, int max_iterations,
             Eigen::VectorXd* x, KrylovReport* report) {
  const Eigen::Index size = b.size();
  const double b_norm = StartSolve(b, x, report);
  if (b_norm == 0.0) return Status::Ok();
  Eigen::VectorXd ax;
  apply(*x, &ax);
  Eigen::VectorXd r = b - ax;
  double beta = r.norm();
  const int k_max = static_cast<int>(std::min<Eigen::Index>(max_iterations, size));
  Eigen::MatrixXd basis(size, k_max + 1);
  Eigen::MatrixXd hessenberg = Eigen::MatrixXd::Zero(k_max + 1, k_max);
  Eigen::VectorXd cs = Eigen::VectorXd::Zero(k_max), sn = Eigen::VectorXd::Zero(k_max);
  Eigen::VectorXd g = Eigen::VectorXd::Zero(k_max + 1);
  if (beta > tolerance * b_norm) {
    basis.col(0) = r / beta;
    g[0] = beta;
    int k = 0;
    Eigen::VectorXd w;
    for (; k < k_max; ++k) {
      apply(basis.col(k), &w);
      // Modified Gram-Schmidt, twice for orthogonality in finite precision.
      for (int pass = 0; pass < 2; ++pass)
        for (int i = 0; i <= k; ++i) {
          const double h = basis.col(i).dot(w);
          hessenberg(i, k) += h;
          w -= h * basis.col(i);
        }
      hessenberg(k + 1, k) = w.norm();
      if (hessenberg(k + 1, k) > 0.0) basis.col(k + 1) = w / hessenberg(k + 1, k);
      // Apply the previous Givens rotations, then a new one to zero H(k+1, k).
      for (int i = 0; i < k; ++i) {
        const double t = cs[i] * hessenberg(i, k) + sn[i] * hessenberg(i + 1, k);
        hessenberg(i + 1, k) = -sn[i] * hessenberg(i, k) + cs[i] * hessenberg(i + 1, k);
        hessenberg(i, k) = t;
      }
      const double denom = std::hypot(hessenberg(k, k), hessenberg(k + 1, k));
      cs[k] = hessenberg(k, k) / denom;
      sn[k] = hessenberg(k + 1, k) / denom;
      hessenberg(k, k) = denom;
      hessenberg(k + 1, k) = 0.0;
      g[k + 1] = -sn[k] * g[k];
      g[k] = cs[k] * g[k];
      report->iterations = k + 1;
      if (std::abs(g[k + 1]) <= tolerance * b_norm || hessenberg(k, k) == 0.0) {
        ++k;
        break;
      }
    }
    const Eigen::VectorXd y =
        hessenberg.topLeftCorner(k, k).triangularView<Eigen::Upper>().solve(g.head(k));
    *x += basis.leftCols(k) * y;
  }
  apply(*x, &ax);
  report->relative_residual = (b - ax).norm() / b_norm;
  if (!(report->relative_residual <= 10.0 * tolerance))
    return Status::NotConverged(fmt::format("GMRES reached a relative residual of {:.3g} after {} iterations (asked {:g})",
                                            report->relative_residual, report->iterations, tolerance));
  return Status::Ok();
}

}  // namespace bpql
