// The matrix-free engine of `bpql verify`, for augmented spaces too large to form B or P̄_π.
//
// Two identities keep it O(j) in memory and near O(j b) in time:
//  * the belief of the next augmented state is the current belief moved by the action,
//    so (P̄_π B)(s̄) = sum_a π̄(a|s̄) b(s̄) P_a and M = G⁺BᵀDP̄_πB = G⁺ sum_a G_a P_a with the
//    per-action Gram blocks G_a = BᵀD_aB, D_a = diag(w ∘ π̄_a), from one stream of beliefs;
//  * given s̄_{t+1} = (x', a_2..a_d, a), the hidden s_t has law e_{x'}P_{a_2}..P_{a_d} (the
//    belief of delay d-1) and a_t = a, so the sampled critic's statistics are sums over
//    s̄_{t+1} weighted by ρ(s̄_{t+1}) (stationarity), O(j n m) instead of O(j b n m²).
#include <fmt/format.h>

#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>

#include "bpql/solvers/krylov.hpp"
#include "bpql/support/random.hpp"
#include "bpql/operators/matrix_free.hpp"
#include "bpql/support/parallel.hpp"
#include "bpql/delay/policy.hpp"
#include "support/seconds.hpp"
#include "bpql/verify/verify.hpp"

namespace bpql {

namespace {


// Records the time of a phase, and prints it on stderr as progress when asked (or when
// BPQL_VERIFY_TIMING is set).
void Phase(const char* name, std::chrono::steady_clock::time_point* since, VerifyResult* result, bool progress) {
  static const bool enabled = std::getenv("BPQL_VERIFY_TIMING") != nullptr;
  const double seconds = Seconds(*since);
  result->phase_seconds.emplace_back(name, seconds);
  if (enabled || progress) std::fprintf(stderr, "bpql verify: %-30s done in %8.3f s\n", name, seconds);
  *since = std::chrono::steady_clock::now();
}

// Runs f(begin, end) over chunks of [0, size) on the runtime's threads: for the elementwise
// passes over j (or j x m) numbers between operator products.
template <typename F>
void ElementwiseFor(std::int64_t size, const F& f) {
  constexpr std::int64_t kMinChunk = 1 << 14;
  const int threads = size > 4 * kMinChunk ? ParallelThreads() : 1;
  const std::int64_t chunks = ChunkCount(size, kMinChunk, threads);
  ParallelFor(chunks, threads, [&](std::int64_t c, int) { f(size * c / chunks, size * (c + 1) / chunks); });
}

// ρ: one closed class → BiCGSTAB on (I - P̄ᵀ + 11ᵀ/j)ρ = 1/j, nonsingular exactly then;
// several → the lazy chain from uniform, as in the explicit engine.
Status MatrixFreeStationary(const AugmentedOperators& ops, const FiniteMdp& mdp, const RowMatrix& policy,
                            const VerifyOptions& options, StationaryResult* out, int* krylov_iterations) {
  const AugmentedSpace& space = ops.space();
  const double j = static_cast<double>(space.size());
  out->classes = AnalyzeAugmentedChainClasses(mdp, space, policy);
  out->method_used = SolveMethod::kIterative;
  Eigen::VectorXd rho = Eigen::VectorXd::Constant(space.size(), 1.0 / j), flow;
  if (out->classes.num_closed_classes() == 1) {
    const LinearOperator apply = [&](const Eigen::VectorXd& x, Eigen::VectorXd* y) {
      ops.ApplyChainTranspose(x, y);
      const double shift = x.sum() / j;
      double* yd = y->data();
      const double* xd = x.data();
      const std::int64_t size = space.size();
      ElementwiseFor(size, [=](std::int64_t begin, std::int64_t end) {
        for (std::int64_t i = begin; i < end; ++i) yd[i] = xd[i] - yd[i] + shift;
      });
    };
    const Eigen::VectorXd rhs = Eigen::VectorXd::Constant(space.size(), 1.0 / j);
    KrylovReport report;
    BPQL_RETURN_IF_ERROR(BiCgStab(apply, rhs, options.krylov_tolerance, options.krylov_max_iterations, &rho, &report));
    *krylov_iterations = report.iterations;
    out->iterations = report.iterations;
    // Transient states have exactly zero mass; clip rounding below zero.
    for (Eigen::Index i = 0; i < rho.size(); ++i)
      if (out->classes.closed_class_of[i] < 0 || rho[i] < 0.0) rho[i] = 0.0;
  } else {
    Eigen::VectorXd next;
    int k = 0;
    for (; k < options.stationary.max_iterations; ++k) {
      ops.ApplyChainTranspose(rho, &next);
      next = 0.5 * (next + rho);
      next /= next.sum();
      const double change = (next - rho).lpNorm<1>();
      rho.swap(next);
      if (change <= options.stationary.tolerance) break;
    }
    out->iterations = k + 1;
  }
  rho /= rho.sum();
  ops.ApplyChainTranspose(rho, &flow);
  out->residual_l1 = (flow - rho).lpNorm<1>();
  out->distribution = std::move(rho);
  out->irreducible = out->classes.num_closed_classes() == 1 && out->classes.num_transient == 0 &&
                     (out->distribution.array() > 0.0).all();
  return Status::Ok();
}

}  // namespace

Status RunVerifyMatrixFree(const FiniteMdp& mdp, const RowMatrix& policy, const VerifyOptions& options,
                           VerifyResult* result) {
  const auto start = std::chrono::steady_clock::now();
  VerifyResult out;
  out.engine = "matrix-free";
  out.threads = DescribeParallelThreads();
  BPQL_RETURN_IF_ERROR(AugmentedSpace::Create(mdp.num_states, mdp.num_actions, options.delay, &out.space));
  const AugmentedSpace& space = out.space;
  if (space.delay() < 1) return Status::InvalidArgument("the matrix-free engine needs a delay d >= 1");
  BPQL_RETURN_IF_ERROR(EstimateVerifyMemory(mdp, space, VerifyEngine::kMatrixFree).Check(options.memory_limit_bytes));
  BPQL_RETURN_IF_ERROR(ValidatePolicy(policy, space, "policy"));
  if (!(options.alpha >= 0.0) || !std::isfinite(options.alpha))
    return Status::InvalidArgument(fmt::format("--alpha: {} must be finite and >= 0", options.alpha));
  const int n = space.num_states(), m = space.num_actions();
  const std::int64_t j = space.size();
  const double gamma = mdp.discount, alpha = options.alpha;
  out.gamma = gamma;
  out.alpha = alpha;
  auto phase = std::chrono::steady_clock::now();
  const AugmentedOperators ops(mdp, space, policy);
  Phase("operators", &phase, &out, options.progress);
  BPQL_RETURN_IF_ERROR(MatrixFreeStationary(ops, mdp, policy, options, &out.stationary, &out.krylov_iterations_stationary));
  Phase("stationary (classes + Krylov)", &phase, &out, options.progress);
  switch (options.weight_kind) {
    case WeightKind::kStationary: out.weights = out.stationary.distribution; break;
    case WeightKind::kUniform: out.weights = Eigen::VectorXd::Constant(j, 1.0 / static_cast<double>(j)); break;
    case WeightKind::kFile:
      if (options.file_weights.size() != j)
        return Status::InvalidArgument(fmt::format("{}: {} weights for {} augmented states", options.weight_source,
                                                   options.file_weights.size(), j));
      out.weights = options.file_weights;
      break;
  }
  out.weight_source = options.weight_source;
  const Eigen::VectorXd& w = out.weights;
  const Eigen::VectorXd entropy = PolicyEntropy(policy);

  // One stream of beliefs: R̄ = B R, and the Gram blocks G_a = Bᵀ diag(w ∘ π̄_a) B.
  RowMatrix rewards(j, m);
  const int threads = MaxThreads();
  std::vector<std::vector<Eigen::MatrixXd>> gram_parts(threads, std::vector<Eigen::MatrixXd>(m, Eigen::MatrixXd::Zero(n, n)));
  ForEachBeliefBlock(mdp, space, [&](int tid, std::int64_t first, const RowMatrix& rows, int count) {
    const auto b = rows.topRows(count);
    rewards.middleRows(first, count).noalias() = b * mdp.rewards;
    // G_a += Bᵀ diag(w π̄_a) B as a symmetric rank-k update of the rows scaled by sqrt(w π̄_a).
    RowMatrix scaled(count, n);
    for (int a = 0; a < m; ++a) {
      for (int r = 0; r < count; ++r) scaled.row(r) = std::sqrt(w[first + r] * policy(first + r, a)) * b.row(r);
      gram_parts[tid][a].selfadjointView<Eigen::Lower>().rankUpdate(scaled.transpose());
    }
  });
  std::vector<Eigen::MatrixXd> gram_a(m, Eigen::MatrixXd::Zero(n, n));
  for (int a = 0; a < m; ++a) {
    for (int t = 0; t < threads; ++t) gram_a[a] += gram_parts[t][a];
    gram_a[a] = gram_a[a].selfadjointView<Eigen::Lower>();  // the rank updates filled the lower half
  }
  Eigen::MatrixXd gram = Eigen::MatrixXd::Zero(n, n);
  for (int a = 0; a < m; ++a) gram += gram_a[a];
  Phase("belief stream (R-bar, Gram)", &phase, &out, options.progress);
  out.gram = PseudoInverse(gram);
  const Eigen::MatrixXd& g_pinv = out.gram.inverse;

  // Beta values: M = G⁺ sum_a G_a P_a, c = G⁺(sum_a G_a R(:, a) + α Bᵀ(w ∘ H)).
  Eigen::VectorXd bt;
  ops.ApplyBeliefTranspose(Eigen::VectorXd(w.cwiseProduct(entropy)), &bt);
  Eigen::MatrixXd moved = Eigen::MatrixXd::Zero(n, n);
  Eigen::VectorXd weighted_reward = alpha * bt;
  for (int a = 0; a < m; ++a) {
    moved += gram_a[a] * mdp.P(a);
    weighted_reward += gram_a[a] * mdp.rewards.col(a);
  }
  BetaValues& bv = out.beta_values;
  bv.m = g_pinv * moved;
  const Eigen::VectorXd c = g_pinv * weighted_reward;
  {
    Eigen::FullPivLU<Eigen::MatrixXd> lu(Eigen::MatrixXd::Identity(n, n) - gamma * bv.m);
    if (!lu.isInvertible()) return Status::NumericalError("beta values: I - γ G⁺BᵀD P̄ B is singular");
    bv.direct = lu.solve(c);
    // The projected iteration in its exact n-dimensional form V ← c + γ M V.
    bv.iterated = Eigen::VectorXd::Zero(n);
    for (int k = 1; k <= options.iteration.max_iterations; ++k) {
      Eigen::VectorXd next = c + gamma * (bv.m * bv.iterated);
      const double change = (next - bv.iterated).lpNorm<Eigen::Infinity>();
      const double scale = bv.iterated.lpNorm<Eigen::Infinity>();
      bv.iterated.swap(next);
      bv.iterations = k;
      if (!std::isfinite(change)) break;
      if (ProjectedIterationConverged(change, scale, options.iteration.tolerance, gamma)) {
        bv.converged = true;
        break;
      }
    }
    bv.max_difference = (bv.direct - bv.iterated).lpNorm<Eigen::Infinity>();
  }
  Phase("beta values", &phase, &out, options.progress);
  // Exact augmented evaluation by BiCGSTAB on (I - γP̄_π)V̄ = R̄soft.
  AugmentedEvaluation& ev = out.augmented;
  ev.method_used = SolveMethod::kIterative;
  ev.soft_reward = SoftPolicyReward(rewards, policy, alpha);
  {
    const LinearOperator apply = [&](const Eigen::VectorXd& x, Eigen::VectorXd* y) {
      ops.ApplyChain(x, y);
      double* yd = y->data();
      const double* xd = x.data();
      ElementwiseFor(j, [=](std::int64_t begin, std::int64_t end) {
        for (std::int64_t i = begin; i < end; ++i) yd[i] = xd[i] - gamma * yd[i];
      });
    };
    KrylovReport report;
    // Start from the belief projection B V_β: it is within ||V̄ - BV_β||_W of the answer,
    // which saves a third of the iterations over starting from R̄soft.
    ops.ApplyBelief(bv.direct, &ev.values);
    BPQL_RETURN_IF_ERROR(BiCgStab(apply, ev.soft_reward, options.krylov_tolerance, options.krylov_max_iterations,
                                  &ev.values, &report));
    ev.iterations = out.krylov_iterations_values = report.iterations;
    Eigen::VectorXd pv;
    ops.ApplyChain(ev.values, &pv);
    ev.bellman_residual = (ev.values - ev.soft_reward - gamma * pv).lpNorm<Eigen::Infinity>();
    ev.q.resize(j, m);
    for (int a = 0; a < m; ++a) {
      ops.ApplyActionTransition(a, ev.values, &pv);
      ev.q.col(a) = rewards.col(a) + gamma * pv;
    }
  }
  rewards.resize(0, 0);  // R̄ is not needed past Q̄: free it before the largest work arrays

  Phase("augmented values (Krylov)", &phase, &out, options.progress);
  Eigen::VectorXd tmp;
  ops.ApplyBeliefTranspose(Eigen::VectorXd(w.cwiseProduct(ev.values)), &tmp);
  out.beta_values_least_squares = g_pinv * tmp;

  // Beta Q-values (projected): BiCGSTAB on the nm-dimensional fixed point, matrix-free.
  {
    std::vector<SymmetricPseudoInverse> ga_pinv;
    for (int a = 0; a < m; ++a) {
      ga_pinv.push_back(PseudoInverse(gram_a[a]));
      out.beta_q_projected.gram_ranks.push_back(ga_pinv.back().rank);
    }
    // One j x m work array serves B Q, then P̄_a V_Q, then the weighted targets (memory
    // bounds the largest d, so no second or third copy).
    RowMatrix work(j, m);
    Eigen::VectorXd value(j);
    Eigen::MatrixXd projected;
    // F(Q)(:, a) = G_a⁺ Bᵀ D_a P̄_a (sum_a' π̄_a' ∘ B Q(:, a') + c H), the linear part plus c H's.
    // The elementwise passes are fused and threaded: each is a pass over j x m numbers.
    auto project = [&](const Eigen::MatrixXd& q, double entropy_scale, Eigen::MatrixXd* f) {
      ops.ApplyBelief(q, &work);
      double* wk = work.data();
      const double* pi = policy.data();
      double* val = value.data();
      const double* h = entropy.data();
      const double* wt = w.data();
      ElementwiseFor(j, [=](std::int64_t begin, std::int64_t end) {
        for (std::int64_t i = begin; i < end; ++i) {
          double sum = entropy_scale * h[i];
          for (int a = 0; a < m; ++a) sum += wk[i * m + a] * pi[i * m + a];
          val[i] = sum;
        }
      });
      ops.ApplyAllActionTransitions(value, &work);
      wk = work.data();
      ElementwiseFor(j, [=](std::int64_t begin, std::int64_t end) {
        for (std::int64_t i = begin; i < end; ++i)
          for (int a = 0; a < m; ++a) wk[i * m + a] *= pi[i * m + a] * wt[i];
      });
      ops.ApplyBeliefTranspose(work, &projected);
      f->resize(n, m);
      for (int a = 0; a < m; ++a) f->col(a) = ga_pinv[a].inverse * projected.col(a);
    };
    // Right-hand side: G_a⁺(G_a R(:, a) + γ Bᵀ D_a P̄_a (α H)).
    Eigen::MatrixXd rhs_q, zero_q = Eigen::MatrixXd::Zero(n, m);
    project(zero_q, alpha, &rhs_q);
    rhs_q *= gamma;
    for (int a = 0; a < m; ++a) rhs_q.col(a) += ga_pinv[a].inverse * (gram_a[a] * mdp.rewards.col(a));
    const LinearOperator apply = [&](const Eigen::VectorXd& x, Eigen::VectorXd* y) {
      const Eigen::Map<const Eigen::MatrixXd> q(x.data(), n, m);
      Eigen::MatrixXd f;
      project(q, 0.0, &f);
      *y = x - gamma * Eigen::Map<const Eigen::VectorXd>(f.data(), n * m);
    };
    // Start from the one-step look-ahead of the beta values, Q(:, a) = R(:, a) + γ P_a V_β:
    // close to the fixed point, and free. GMRES (one product per iteration) on this small
    // system whose every product is expensive.
    Eigen::MatrixXd q_start(n, m);
    for (int a = 0; a < m; ++a) q_start.col(a) = mdp.rewards.col(a) + gamma * (mdp.P(a) * bv.direct);
    Eigen::VectorXd solution = Eigen::Map<const Eigen::VectorXd>(q_start.data(), n * m);
    KrylovReport report;
    const Eigen::VectorXd rhs_vec = Eigen::Map<const Eigen::VectorXd>(rhs_q.data(), n * m);
    BPQL_RETURN_IF_ERROR(Gmres(apply, rhs_vec, options.krylov_tolerance, std::min(n * m, options.krylov_max_iterations),
                               &solution, &report));
    out.krylov_iterations_beta_q = report.iterations;
    out.beta_q_projected.direct = Eigen::Map<const Eigen::MatrixXd>(solution.data(), n, m);
    // One application of the projected operator: its fixed-point residual stands in for the
    // iteration-versus-direct difference of the explicit engine.
    Eigen::MatrixXd f;
    project(out.beta_q_projected.direct, alpha, &f);
    Eigen::MatrixXd backup = gamma * f;
    for (int a = 0; a < m; ++a) backup.col(a) += ga_pinv[a].inverse * (gram_a[a] * mdp.rewards.col(a));
    out.beta_q_projected.iterated = backup;
    out.beta_q_projected.iterations = report.iterations;
    out.beta_q_projected.converged = true;
    out.beta_q_projected.max_difference = (backup - out.beta_q_projected.direct).cwiseAbs().maxCoeff();
  }

  Phase("beta Q projected (Krylov)", &phase, &out, options.progress);
  // Beta Q-values (sampled) from statistics over s̄_{t+1}: partial beliefs of delay d - 1.
  {
    const auto sampled_start = std::chrono::steady_clock::now();
    AugmentedSpace shorter;
    BPQL_RETURN_IF_ERROR(AugmentedSpace::Create(n, m, space.delay() - 1, &shorter));
    const Eigen::VectorXd& rho = out.stationary.distribution;
    std::vector<std::vector<Eigen::MatrixXd>> acc(threads, std::vector<Eigen::MatrixXd>(m, Eigen::MatrixXd::Zero(n, m)));
    std::vector<Eigen::MatrixXd> weight_part(threads, Eigen::MatrixXd::Zero(n, m)),
        entropy_part(threads, Eigen::MatrixXd::Zero(n, m));
    ForEachBeliefBlock(mdp, shorter, [&](int tid, std::int64_t first, const RowMatrix& rows, int count) {
      // Partial belief u = (x', a_2..a_d) precedes s̄_{t+1} = u * m + a for every last action a.
      const auto beta = rows.topRows(count);
      Eigen::VectorXd omega(count), omega_h(count);
      RowMatrix omega_pi(count, m);
      for (int a = 0; a < m; ++a) {
        for (int r = 0; r < count; ++r) {
          const std::int64_t next = (first + r) * m + a;
          omega[r] = rho[next];
          omega_h[r] = rho[next] * entropy[next];
          omega_pi.row(r) = rho[next] * policy.row(next);
        }
        weight_part[tid].col(a).noalias() += beta.transpose() * omega;
        entropy_part[tid].col(a).noalias() += beta.transpose() * omega_h;
        acc[tid][a].noalias() += beta.transpose() * omega_pi;
      }
    });
    std::vector<Eigen::MatrixXd> accumulated(m, Eigen::MatrixXd::Zero(n, m));
    Eigen::MatrixXd weight = Eigen::MatrixXd::Zero(n, m), entropy_next = Eigen::MatrixXd::Zero(n, m);
    for (int t = 0; t < threads; ++t) {
      weight += weight_part[t];
      entropy_next += entropy_part[t];
      for (int a = 0; a < m; ++a) accumulated[a] += acc[t][a];
    }
    // Mass below rounding of a stationary law that is exactly zero elsewhere: not a pair.
    for (Eigen::Index k = 0; k < weight.size(); ++k)
      if (weight.data()[k] < 1e-300) weight.data()[k] = 0.0;
    BPQL_RETURN_IF_ERROR(SolveBetaQSampledFromStatistics(mdp, false, weight, accumulated, entropy_next, policy, alpha,
                                                         &out.beta_q_sampled));
    out.seconds_sampled = Seconds(sampled_start);
  }

  Phase("beta Q sampled", &phase, &out, options.progress);
  // Contraction: exact spectral radius from M; the W-norm by the power method on A*A,
  // A = Π_W γP̄_π, A* its W-adjoint D⁻¹AᵀD (on the support of w).
  {
    const Eigen::EigenSolver<Eigen::MatrixXd> eig(bv.m, false);
    out.contraction.gamma = gamma;
    out.contraction.spectral_radius = gamma * eig.eigenvalues().cwiseAbs().maxCoeff();
    const auto modulus_start = std::chrono::steady_clock::now();
    // Three j-vectors in all: memory bounds the largest d.
    Eigen::VectorXd x(j), y(j), scratch(j), coeff(n), bx;
    Rng rng(12345);
    for (auto& e : x) e = rng.Uniform(0.5, 1.5);
    auto w_norm = [&](const Eigen::VectorXd& v) { return std::sqrt(std::max(0.0, v.dot(w.cwiseProduct(v)))); };
    double estimate = 0.0;
    x /= w_norm(x);
    for (int k = 1; k <= options.modulus_iterations; ++k) {
      ops.ApplyChain(x, &y);  // P̄ x
      scratch = w.cwiseProduct(y);
      ops.ApplyBeliefTranspose(scratch, &bx);
      coeff = g_pinv * bx;
      ops.ApplyBelief(coeff, &y);  // Π_W P̄ x = A x / γ
      const double ax = w_norm(y);
      // A*(Ax) = γ D⁻¹ P̄ᵀ D Π_W (Ax); Π_W is W-self-adjoint and idempotent, so Π_W(Ax) = Ax.
      scratch = w.cwiseProduct(y);
      ops.ApplyChainTranspose(scratch, &x);
      for (std::int64_t i = 0; i < j; ++i) x[i] = w[i] > 0.0 ? x[i] / w[i] : 0.0;
      const double next_estimate = gamma * ax;
      out.modulus_change = estimate > 0 ? std::abs(next_estimate - estimate) / next_estimate : 1.0;
      estimate = next_estimate;
      out.modulus_iterations = k;
      const double norm = w_norm(x);
      if (!(norm > 0.0)) break;
      x /= norm;
      if (out.modulus_change < options.modulus_tolerance) break;
    }
    out.contraction.modulus = estimate;
    out.contraction.bounded = true;
    out.modulus_exact = false;
    out.seconds_modulus = Seconds(modulus_start);
  }

  Phase("contraction (power method)", &phase, &out, options.progress);
  // Residuals of equations (11) and (12) and the projection error.
  {
    Eigen::VectorXd fitted, projected;
    ops.ApplyBelief(bv.direct, &fitted);
    auto w_norm = [&](const Eigen::VectorXd& v) { return std::sqrt(std::max(0.0, v.dot(w.cwiseProduct(v)))); };
    out.residual_w_norm = w_norm(ev.values - fitted);
    ops.ApplyBelief(out.beta_values_least_squares, &projected);
    out.projection_w_error = w_norm(ev.values - projected);
    RowMatrix bq;
    ops.ApplyBelief(out.beta_q_projected.direct, &bq);
    double q_sq = 0.0;
    for (std::int64_t i = 0; i < j; ++i)
      for (int a = 0; a < m; ++a) {
        const double r = ev.q(i, a) - bq(i, a);
        q_sq += w[i] * policy(i, a) * r * r;
      }
    out.q_residual_w_norm = std::sqrt(q_sq);
  }
  Phase("residuals", &phase, &out, options.progress);
  if (std::getenv("BPQL_VERIFY_TIMING") != nullptr) {
    const ParallelCounters pc = GetParallelCounters();
    std::fprintf(stderr,
                 "bpql verify: %s: %lld shared loops (%lld alone during %lld fall-backs), chunks %lld by workers and "
                 "%lld by the caller, %lld blocking waits\n",
                 out.threads.c_str(), static_cast<long long>(pc.loops), static_cast<long long>(pc.solo_loops),
                 static_cast<long long>(pc.fallbacks), static_cast<long long>(pc.worker_chunks),
                 static_cast<long long>(pc.caller_chunks), static_cast<long long>(pc.blocked_waits));
  }
  out.seconds_total = Seconds(start);
  *result = std::move(out);
  return Status::Ok();
}

}  // namespace bpql
