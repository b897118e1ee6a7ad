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

#include <algorithm>
#include <chrono>
#include <cmath>
#include <memory>
#include <vector>

#include "bpql/delay/policy.hpp"
#include "bpql/operators/matrix_free.hpp"
#include "bpql/solvers/krylov.hpp"
#include "bpql/support/parallel.hpp"
#include "bpql/support/random.hpp"
#include "support/parallel_ranges.hpp"
#include "support/seconds.hpp"
#include "verify/power_modulus.hpp"
#include "verify/verify_engine.hpp"

namespace bpql {

namespace {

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

class MatrixFreeEngine final : public VerifyEnginePhases {
 public:
  explicit MatrixFreeEngine(const VerifyRequest& request)
      : mdp_(request.mdp()), space_(request.space()), policy_(request.policy()), options_(request.options()),
        n_(space_.num_states()), m_(space_.num_actions()), j_(space_.size()), gamma_(mdp_.discount),
        alpha_(options_.alpha) {}

  Status Prepare(VerifyResult*) override {
    ops_ = std::make_unique<AugmentedOperators>(mdp_, space_, policy_);
    return Status::Ok();
  }

  Status StationaryLaw(VerifyResult* r) override {
    return MatrixFreeStationary(*ops_, mdp_, policy_, options_, &r->stationary, &r->krylov_iterations_stationary);
  }

  // One stream of beliefs: R̄ = B R, and the Gram blocks G_a = Bᵀ diag(w ∘ π̄_a) B.
  Status BeliefStream(VerifyResult* r) override {
    const int n = n_, m = m_;
    const Eigen::VectorXd& w = r->weights;
    entropy_ = PolicyEntropy(policy_);
    rewards_.resize(j_, m);
    const int threads = MaxThreads();
    std::vector<std::vector<Eigen::MatrixXd>> gram_parts(threads, std::vector<Eigen::MatrixXd>(m, Eigen::MatrixXd::Zero(n, n)));
    ForEachBeliefBlock(mdp_, space_, [&](int part, std::int64_t first, const RowMatrix& rows, int count) {
      const auto b = rows.topRows(count);
      rewards_.middleRows(first, count).noalias() = b * mdp_.rewards;
      // G_a += Bᵀ diag(w π̄_a) B as a symmetric rank-k update of the rows scaled by sqrt(w π̄_a).
      RowMatrix scaled(count, n);
      for (int a = 0; a < m; ++a) {
        for (int k = 0; k < count; ++k) scaled.row(k) = std::sqrt(w[first + k] * policy_(first + k, a)) * b.row(k);
        gram_parts[part][a].selfadjointView<Eigen::Lower>().rankUpdate(scaled.transpose());
      }
    });
    gram_a_.assign(m, Eigen::MatrixXd::Zero(n, n));
    for (int a = 0; a < m; ++a) {
      for (int t = 0; t < threads; ++t) gram_a_[a] += gram_parts[t][a];
      gram_a_[a] = gram_a_[a].selfadjointView<Eigen::Lower>();  // the rank updates filled the lower half
    }
    Eigen::MatrixXd gram = Eigen::MatrixXd::Zero(n, n);
    for (int a = 0; a < m; ++a) gram += gram_a_[a];
    r->gram = PseudoInverse(gram);
    return Status::Ok();
  }

  // Beta values: M = G⁺ sum_a G_a P_a, c = G⁺(sum_a G_a R(:, a) + α Bᵀ(w ∘ H)), and the
  // projected iteration in its exact n-dimensional form V ← c + γ M V.
  Status BetaValues(VerifyResult* r) override {
    Eigen::VectorXd bt;
    ops_->ApplyBeliefTranspose(Eigen::VectorXd(r->weights.cwiseProduct(entropy_)), &bt);
    return BetaValuesFromGramBlocks(mdp_, gram_a_, r->gram.inverse, bt, alpha_, gamma_, options_.iteration,
                                    &r->beta_values);
  }

  // Exact augmented evaluation by BiCGSTAB on (I - γP̄_π)V̄ = R̄soft, then Q̄ and G⁺BᵀD V̄.
  Status Evaluation(VerifyResult* r) override {
    const std::int64_t j = j_;
    const double gamma = gamma_;
    AugmentedEvaluation& ev = r->augmented;
    ev.method_used = SolveMethod::kIterative;
    ev.soft_reward = SoftPolicyReward(rewards_, policy_, alpha_);
    const LinearOperator apply = [&](const Eigen::VectorXd& x, Eigen::VectorXd* y) {
      ops_->ApplyChain(x, y);
      double* yd = y->data();
      const double* xd = x.data();
      ElementwiseFor(j, [=](std::int64_t begin, std::int64_t end) {
        for (std::int64_t i = begin; i < end; ++i) yd[i] = xd[i] - gamma * yd[i];
      });
    };
    KrylovReport report;
    // Start from the belief projection B V_β: it is within ||V̄ - BV_β||_W of the answer,
    // which saves a third of the iterations over starting from R̄soft.
    ops_->ApplyBelief(r->beta_values.direct, &ev.values);
    BPQL_RETURN_IF_ERROR(BiCgStab(apply, ev.soft_reward, options_.krylov_tolerance, options_.krylov_max_iterations,
                                  &ev.values, &report));
    ev.iterations = r->krylov_iterations_values = report.iterations;
    Eigen::VectorXd pv;
    ops_->ApplyChain(ev.values, &pv);
    // The passes after the solve are threaded too (a maximum is exact in any order).
    {
      const double* v = ev.values.data();
      const double* rs = ev.soft_reward.data();
      const double* p = pv.data();
      const int threads = ParallelThreads();
      const std::int64_t ranges = ChunkCount(j, kElementwiseMinRange, threads);
      std::vector<double> range_max(static_cast<std::size_t>(ranges), 0.0);
      ParallelFor(ranges, threads, [&](std::int64_t c, int) {
        double worst = 0.0;
        for (std::int64_t i = j * c / ranges; i < j * (c + 1) / ranges; ++i)
          worst = std::max(worst, std::abs(v[i] - rs[i] - gamma * p[i]));
        range_max[static_cast<std::size_t>(c)] = worst;
      });
      ev.bellman_residual = *std::max_element(range_max.begin(), range_max.end());
    }
    ev.q.resize(j, m_);
    for (int a = 0; a < m_; ++a) {
      ops_->ApplyActionTransition(a, ev.values, &pv);
      const double* p = pv.data();
      const double* rw = rewards_.data();
      double* q = ev.q.data();
      const int m = m_;
      ElementwiseFor(j, [=](std::int64_t begin, std::int64_t end) {
        for (std::int64_t i = begin; i < end; ++i) q[i * m + a] = rw[i * m + a] + gamma * p[i];
      });
    }
    rewards_.resize(0, 0);  // R̄ is not needed past Q̄: free it before the largest work arrays
    Eigen::VectorXd tmp;
    ops_->ApplyBeliefTranspose(Eigen::VectorXd(r->weights.cwiseProduct(ev.values)), &tmp);
    r->beta_values_least_squares = r->gram.inverse * tmp;
    return Status::Ok();
  }

  // Beta Q-values (projected): GMRES on the nm-dimensional fixed point, matrix-free.
  Status BetaQProjected(VerifyResult* r) override {
    const int n = n_, m = m_;
    const std::int64_t j = j_;
    const double gamma = gamma_;
    std::vector<SymmetricPseudoInverse> ga_pinv;
    for (int a = 0; a < m; ++a) {
      ga_pinv.push_back(PseudoInverse(gram_a_[a]));
      r->beta_q_projected.gram_ranks.push_back(ga_pinv.back().rank);
    }
    // One j x m work array serves B Q, then P̄_a V_Q, then the weighted targets (memory
    // bounds the largest d, so no second or third copy).
    RowMatrix work(j, m);
    Eigen::VectorXd value(j);
    Eigen::MatrixXd projected;
    // F(Q)(:, a) = G_a⁺ Bᵀ D_a P̄_a (sum_a' π̄_a' ∘ B Q(:, a') + c H), the linear part plus c H's.
    // The elementwise passes are fused and threaded: each is a pass over j x m numbers.
    auto project = [&](const Eigen::MatrixXd& q, double entropy_scale, Eigen::MatrixXd* f) {
      ops_->ApplyBelief(q, &work);
      double* wk = work.data();
      const double* pi = policy_.data();
      double* val = value.data();
      const double* h = entropy_.data();
      const double* wt = r->weights.data();
      ElementwiseFor(j, [=](std::int64_t begin, std::int64_t end) {
        for (std::int64_t i = begin; i < end; ++i) {
          double sum = entropy_scale * h[i];
          for (int a = 0; a < m; ++a) sum += wk[i * m + a] * pi[i * m + a];
          val[i] = sum;
        }
      });
      ops_->ApplyAllActionTransitions(value, &work);
      wk = work.data();
      ElementwiseFor(j, [=](std::int64_t begin, std::int64_t end) {
        for (std::int64_t i = begin; i < end; ++i)
          for (int a = 0; a < m; ++a) wk[i * m + a] *= pi[i * m + a] * wt[i];
      });
      ops_->ApplyBeliefTranspose(work, &projected);
      f->resize(n, m);
      for (int a = 0; a < m; ++a) f->col(a) = ga_pinv[a].inverse * projected.col(a);
    };
    // Right-hand side: G_a⁺(G_a R(:, a) + γ Bᵀ D_a P̄_a (α H)).
    Eigen::MatrixXd rhs_q, zero_q = Eigen::MatrixXd::Zero(n, m);
    project(zero_q, alpha_, &rhs_q);
    rhs_q *= gamma;
    for (int a = 0; a < m; ++a) rhs_q.col(a) += ga_pinv[a].inverse * (gram_a_[a] * mdp_.rewards.col(a));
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
    for (int a = 0; a < m; ++a) q_start.col(a) = mdp_.rewards.col(a) + gamma * (mdp_.P(a) * r->beta_values.direct);
    Eigen::VectorXd solution = Eigen::Map<const Eigen::VectorXd>(q_start.data(), n * m);
    KrylovReport report;
    const Eigen::VectorXd rhs_vec = Eigen::Map<const Eigen::VectorXd>(rhs_q.data(), n * m);
    BPQL_RETURN_IF_ERROR(Gmres(apply, rhs_vec, options_.krylov_tolerance, std::min(n * m, options_.krylov_max_iterations),
                               &solution, &report));
    r->krylov_iterations_beta_q = report.iterations;
    BetaQValues& bq = r->beta_q_projected;
    bq.direct = Eigen::Map<const Eigen::MatrixXd>(solution.data(), n, m);
    // One application of the projected operator: its fixed-point residual stands in for the
    // iteration-versus-direct difference of the explicit engine.
    Eigen::MatrixXd f;
    project(bq.direct, alpha_, &f);
    Eigen::MatrixXd backup = gamma * f;
    for (int a = 0; a < m; ++a) backup.col(a) += ga_pinv[a].inverse * (gram_a_[a] * mdp_.rewards.col(a));
    bq.iterated = backup;
    bq.iterations = report.iterations;
    bq.converged = true;
    bq.max_difference = (backup - bq.direct).cwiseAbs().maxCoeff();
    return Status::Ok();
  }

  // Beta Q-values (sampled) from statistics over s̄_{t+1}: partial beliefs of delay d - 1.
  Status BetaQSampled(VerifyResult* r) override {
    const int n = n_, m = m_;
    AugmentedSpace shorter;
    BPQL_RETURN_IF_ERROR(AugmentedSpace::Create(n, m, space_.delay() - 1, &shorter));
    const Eigen::VectorXd& rho = r->stationary.distribution;
    const int threads = MaxThreads();
    std::vector<std::vector<Eigen::MatrixXd>> acc(threads, std::vector<Eigen::MatrixXd>(m, Eigen::MatrixXd::Zero(n, m)));
    std::vector<Eigen::MatrixXd> weight_part(threads, Eigen::MatrixXd::Zero(n, m)),
        entropy_part(threads, Eigen::MatrixXd::Zero(n, m));
    ForEachBeliefBlock(mdp_, shorter, [&](int part, std::int64_t first, const RowMatrix& rows, int count) {
      // Partial belief u = (x', a_2..a_d) precedes s̄_{t+1} = u * m + a for every last action a.
      const auto beta = rows.topRows(count);
      Eigen::VectorXd omega(count), omega_h(count);
      RowMatrix omega_pi(count, m);
      for (int a = 0; a < m; ++a) {
        for (int k = 0; k < count; ++k) {
          const std::int64_t next = (first + k) * m + a;
          omega[k] = rho[next];
          omega_h[k] = rho[next] * entropy_[next];
          omega_pi.row(k) = rho[next] * policy_.row(next);
        }
        weight_part[part].col(a).noalias() += beta.transpose() * omega;
        entropy_part[part].col(a).noalias() += beta.transpose() * omega_h;
        acc[part][a].noalias() += beta.transpose() * omega_pi;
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
    return SolveBetaQSampledFromStatistics(mdp_, false, weight, accumulated, entropy_next, policy_, alpha_,
                                           &r->beta_q_sampled);
  }

  // Contraction: exact spectral radius from M; the W-norm by the power method on A*A,
  // A = Π_W γP̄_π, A* its W-adjoint D⁻¹AᵀD (on the support of w).
  Status Contraction(VerifyResult* r) override {
    const std::int64_t j = j_;
    const double gamma = gamma_;
    const Eigen::VectorXd& w = r->weights;
    r->contraction.gamma = gamma;
    r->contraction.spectral_radius = ProjectedSpectralRadius(r->beta_values.m, gamma);
    const auto modulus_start = std::chrono::steady_clock::now();
    // Three j-vectors in all: memory bounds the largest d.
    Eigen::VectorXd x(j), y(j), scratch(j), coeff(n_), bx;
    Rng rng(12345);
    for (auto& e : x) e = rng.Uniform(0.5, 1.5);
    // The elementwise passes between the products are threaded (each entry in one order: the
    // same bits on any thread count); the W-norms stay serial sums for the same reason.
    const auto weighted = [&](const Eigen::VectorXd& from, Eigen::VectorXd* to) {
      const double* wd = w.data();
      const double* f = from.data();
      double* t = to->data();
      ElementwiseFor(j, [=](std::int64_t begin, std::int64_t end) {
        for (std::int64_t i = begin; i < end; ++i) t[i] = wd[i] * f[i];
      });
    };
    const auto forward = [&](const Eigen::VectorXd& v, double* ax) {
      ops_->ApplyChain(v, &y);  // P̄ x
      weighted(y, &scratch);
      ops_->ApplyBeliefTranspose(scratch, &bx);
      coeff = r->gram.inverse * bx;
      ops_->ApplyBelief(coeff, &y);  // Π_W P̄ x = A x / γ
      *ax = WNorm(y, w);
      return Status::Ok();
    };
    const auto adjoint = [&](Eigen::VectorXd* v) {
      weighted(y, &scratch);
      ops_->ApplyChainTranspose(scratch, v);
      const double* wd = w.data();
      double* xd = v->data();
      ElementwiseFor(j, [=](std::int64_t begin, std::int64_t end) {
        for (std::int64_t i = begin; i < end; ++i) xd[i] = wd[i] > 0.0 ? xd[i] / wd[i] : 0.0;
      });
      return Status::Ok();
    };
    const auto norm = [&](const Eigen::VectorXd& v) { return WNorm(v, w); };
    const auto divide = [&](Eigen::VectorXd* v, double by) {
      double* xd = v->data();
      ElementwiseFor(j, [=](std::int64_t begin, std::int64_t end) {
        for (std::int64_t i = begin; i < end; ++i) xd[i] /= by;
      });
    };
    BPQL_RETURN_IF_ERROR(PowerMethodModulus(options_, gamma, x, forward, adjoint, norm, divide, r));
    r->seconds_modulus = Seconds(modulus_start);
    return Status::Ok();
  }

  // Residuals of equations (11) and (12) and the projection error.
  Status Residuals(VerifyResult* r) override {
    const Eigen::VectorXd& w = r->weights;
    const AugmentedEvaluation& ev = r->augmented;
    Eigen::VectorXd fitted, projected;
    ops_->ApplyBelief(r->beta_values.direct, &fitted);
    r->residual_w_norm = WNorm(ev.values - fitted, w);
    ops_->ApplyBelief(r->beta_values_least_squares, &projected);
    r->projection_w_error = WNorm(ev.values - projected, w);
    RowMatrix q_residual;
    ops_->ApplyBelief(r->beta_q_projected.direct, &q_residual);
    q_residual = ev.q - q_residual;  // coefficient-wise: no aliasing
    r->q_residual_w_norm = WPolicyNorm(q_residual, w, policy_);
    return Status::Ok();
  }

  const char* PhaseLabel(VerifyPhase phase) const override {
    switch (phase) {
      case VerifyPhase::kPrepare: return "operators";
      case VerifyPhase::kStationary: return "stationary (classes + Krylov)";
      case VerifyPhase::kBeliefStream: return "belief stream (R-bar, Gram)";
      case VerifyPhase::kBetaValues: return "beta values";
      case VerifyPhase::kEvaluation: return "augmented values (Krylov)";
      case VerifyPhase::kBetaQProjected: return "beta Q projected (Krylov)";
      case VerifyPhase::kBetaQSampled: return "beta Q sampled";
      case VerifyPhase::kContraction: return "contraction (power method)";
      case VerifyPhase::kResiduals: return "residuals";
    }
    return nullptr;
  }
  std::string DescribeThreads() const override { return DescribeParallelThreads(); }

 private:
  const FiniteMdp& mdp_;
  const AugmentedSpace& space_;
  const RowMatrix& policy_;
  const VerifyOptions& options_;
  const int n_, m_;
  const std::int64_t j_;
  const double gamma_, alpha_;
  std::unique_ptr<AugmentedOperators> ops_;
  Eigen::VectorXd entropy_;          // H(s̄) = -sum_a π̄ log π̄
  RowMatrix rewards_;                // R̄ (j x m), freed once Q̄ is formed
  std::vector<Eigen::MatrixXd> gram_a_;  // G_a = BᵀD_aB
};

Status TakesPositiveDelay(int delay) {
  return delay >= 1 ? Status::Ok() : Status::InvalidArgument("--engine matrix-free: needs --delay >= 1");
}

MemoryEstimate EstimateMatrixFree(int, const AugmentedSpace& space, const VerifyOptions&) {
  const double j = static_cast<double>(space.size());
  const double m = space.num_actions();
  const double threads = std::max(1, ParallelThreads());
  // The shared dense n x n work, plus one partial G_a per action and thread of the belief stream.
  const double dense_nn = DenseWorkBytes(space, threads * m);
  // Bytes per augmented state at the peak (the projected beta-Q solve): j x m arrays for the
  // policy, R̄, Q̄, one work array and the k-column trees (2m), j-vectors for ρ, the weights,
  // H, R̄soft, V̄, V_Q, the two one-column trees and the class labels (4 bytes).
  const double per_state = 8.0 * (6.0 * m + 8.0) + 4.0;
  MemoryEstimate e;
  e.bytes = SaturatedBytes(j * per_state + dense_nn);
  e.breakdown = fmt::format("matrix-free, j = {} augmented states at {:.0f} bytes each, dense n x n work {}", space.size(),
                            per_state, FormatBytes(SaturatedBytes(dense_nn)));
  return e;
}

std::unique_ptr<VerifyEnginePhases> CreateMatrixFree(const VerifyRequest& request) {
  return std::make_unique<MatrixFreeEngine>(request);
}

}  // namespace

const VerifyEngineEntry& MatrixFreeEngineEntry() {
  static const VerifyEngineEntry entry{VerifyEngine::kMatrixFree, "matrix-free", &TakesPositiveDelay,
                                       &EstimateMatrixFree, &CreateMatrixFree};
  return entry;
}

}  // namespace bpql
