#include "bpql/solvers/krylov.hpp"

#include <fmt/format.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <vector>

#include "bpql/support/parallel.hpp"

namespace bpql {

namespace {

// BiCGSTAB's vector work, fused into five passes per iteration and shared by the threads
// (at j ≈ 3·10^6 the eleven separate single-threaded Eigen passes cost as much as the two
// operator products). The passes run over fixed chunks of kChunk entries whatever the thread
// count, with one partial sum per chunk added in chunk order: the reductions give the same
// bits on one thread as on many.
constexpr Eigen::Index kParallelSize = 1 << 15;
constexpr Eigen::Index kChunk = 1 << 14;

// Runs pass(begin, end, sums) over the chunks of [0, size), sums pointing at the chunk's K
// zeroed partials, and returns the K totals.
template <int K, typename Pass>
std::array<double, K> ChunkedPass(Eigen::Index size, std::vector<double>& partials, const Pass& pass) {
  const std::int64_t chunks = (size + kChunk - 1) / kChunk;
  partials.assign(static_cast<std::size_t>(chunks * K), 0.0);
  ParallelFor(chunks, size > kParallelSize ? ParallelThreads() : 1, [&](std::int64_t c, int) {
    const Eigen::Index begin = c * kChunk, end = std::min(size, begin + kChunk);
    pass(begin, end, partials.data() + c * K);
  });
  std::array<double, K> total{};
  for (std::int64_t c = 0; c < chunks; ++c)
    for (int k = 0; k < K; ++k) total[k] += partials[static_cast<std::size_t>(c * K + k)];
  return total;
}

double Dot(const Eigen::VectorXd& x, const Eigen::VectorXd& y, std::vector<double>& partials) {
  const double* a = x.data();
  const double* b = y.data();
  return ChunkedPass<1>(x.size(), partials, [a, b](Eigen::Index begin, Eigen::Index end, double* sums) {
    const double* const a_ = a;
    const double* const b_ = b;
    double sum = 0.0;
#pragma omp simd reduction(+ : sum)
    for (Eigen::Index i = begin; i < end; ++i) sum += a_[i] * b_[i];
    sums[0] = sum;
  })[0];
}

// BiCGSTAB's (re)start pass: r = r0 = b - t (t = A x), p = v = 0; returns r·r.
double RestartPass(Eigen::Index size, std::vector<double>& partials, double* rd, double* r0d, double* pd, double* vw,
                   const double* bd, const double* td) {
  return ChunkedPass<1>(size, partials, [=](Eigen::Index begin, Eigen::Index end, double* sums) {
    double* const r_ = rd;
    double* const r0_ = r0d;
    double* const p_ = pd;
    double* const v_ = vw;
    const double* const b_ = bd;
    const double* const t_ = td;
    double sum = 0.0;
#pragma omp simd reduction(+ : sum)
    for (Eigen::Index i = begin; i < end; ++i) {
      const double ri = b_[i] - t_[i];
      r_[i] = ri;
      r0_[i] = ri;
      p_[i] = 0.0;
      v_[i] = 0.0;
      sum += ri * ri;
    }
    sums[0] = sum;
  })[0];
}

// BiCGSTAB's last pass of an iteration: x += alpha p + omega s, r = s - omega t; returns r·r
// and r0·r.
std::array<double, 2> UpdatePass(Eigen::Index size, std::vector<double>& partials, double alpha, double omega,
                                 double* xd, double* rd, const double* pd, const double* sd, const double* td,
                                 const double* r0d) {
  return ChunkedPass<2>(size, partials, [=](Eigen::Index begin, Eigen::Index end, double* sums) {
    double* const x_ = xd;
    double* const r_ = rd;
    const double* const p_ = pd;
    const double* const s_ = sd;
    const double* const t_ = td;
    const double* const r0_ = r0d;
    const double al = alpha, om = omega;
    double sum_rr = 0.0, sum_r0r = 0.0;
#pragma omp simd reduction(+ : sum_rr, sum_r0r)
    for (Eigen::Index i = begin; i < end; ++i) {
      x_[i] += al * p_[i] + om * s_[i];
      const double ri = s_[i] - om * t_[i];
      r_[i] = ri;
      sum_rr += ri * ri;
      sum_r0r += r0_[i] * ri;
    }
    sums[0] = sum_rr;
    sums[1] = sum_r0r;
  });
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
  std::vector<double> partials;  // one entry per chunk and sum, reused by every pass
  const double target = tolerance * b_norm;
  // The recurrence residual drifts from the true one b - Ax; when it claims convergence
  // (or breaks down) the true residual is recomputed and the method restarted from x.
  constexpr int kRestarts = 8;
  for (int restart = 0; restart <= kRestarts && report->iterations < max_iterations; ++restart) {
    apply(*x, &t);
    td = t.data();
    double* const vw = v.data();
    // Every pass copies the pointers and scalars it uses into locals first: through the
    // lambda's references the compiler must assume the stores may change them, and under
    // `omp simd` it then gathers them lane by lane (three times slower than the whole solve).
    const double rr = RestartPass(size, partials, rd, r0d, pd, vw, bd, td);
    if (std::sqrt(rr) <= target) break;
    double rho = 1.0, alpha = 1.0, omega = 1.0, rho_new = rr;  // r0 = r: r0·r = r·r
    while (report->iterations < max_iterations) {
      ++report->iterations;
      if (rho_new == 0.0 || omega == 0.0) break;
      const double beta = (rho_new / rho) * (alpha / omega);
      rho = rho_new;
      ChunkedPass<0>(size, partials, [=](Eigen::Index begin, Eigen::Index end, double*) {
        double* const p_ = pd;
        const double* const r_ = rd;
        const double* const v_ = vd;
        const double be = beta, om = omega;
#pragma omp simd
        for (Eigen::Index i = begin; i < end; ++i) p_[i] = r_[i] + be * (p_[i] - om * v_[i]);
      });
      apply(p, &v);
      vd = v.data();
      alpha = rho / Dot(r0, v, partials);
      const double ss = ChunkedPass<1>(size, partials, [=](Eigen::Index begin, Eigen::Index end, double* sums) {
        double* const s_ = sd;
        const double* const r_ = rd;
        const double* const v_ = vd;
        const double al = alpha;
        double sum = 0.0;
#pragma omp simd reduction(+ : sum)
        for (Eigen::Index i = begin; i < end; ++i) {
          const double si = r_[i] - al * v_[i];
          s_[i] = si;
          sum += si * si;
        }
        sums[0] = sum;
      })[0];
      if (std::sqrt(ss) <= target) {
        ChunkedPass<0>(size, partials, [=](Eigen::Index begin, Eigen::Index end, double*) {
          double* const x_ = xd;
          const double* const p_ = pd;
          const double al = alpha;
#pragma omp simd
          for (Eigen::Index i = begin; i < end; ++i) x_[i] += al * p_[i];
        });
        break;
      }
      apply(s, &t);
      td = t.data();
      const auto [tt, ts] = ChunkedPass<2>(size, partials, [=](Eigen::Index begin, Eigen::Index end, double* sums) {
        const double* const t_ = td;
        const double* const s_ = sd;
        double sum_tt = 0.0, sum_ts = 0.0;
#pragma omp simd reduction(+ : sum_tt, sum_ts)
        for (Eigen::Index i = begin; i < end; ++i) {
          sum_tt += t_[i] * t_[i];
          sum_ts += t_[i] * s_[i];
        }
        sums[0] = sum_tt;
        sums[1] = sum_ts;
      });
      omega = tt > 0.0 ? ts / tt : 0.0;
      const auto [r_sq, r0r] = UpdatePass(size, partials, alpha, omega, xd, rd, pd, sd, td, r0d);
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
