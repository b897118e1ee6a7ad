// The petsc engine's phases (VerifyEnginePhases) but the contraction: the chain's classes and
// stationary law, the belief stream, beta values, the augmented evaluation, the projected and
// sampled beta Q and the residuals.
#include <petscksp.h>

#include <fmt/format.h>

#include <algorithm>
#include <cmath>
#include <utility>

#include "bpql/delay/policy.hpp"
#include "verify/petsc_engine_class.hpp"

namespace bpql::petsc_engine_detail {

Status PetscEngine::StationaryLaw(VerifyResult* r) {
  StationaryResult* out = &r->stationary;
  const double j = static_cast<double>(j_);
  BPQL_RETURN_IF_ERROR(FindClasses(out));
  out->method_used = SolveMethod::kIterative;
  Eigen::VectorXd rho = Eigen::VectorXd::Constant(jl_, 1.0 / j), flow(jl_);
  if (out->classes.num_closed_classes() == 1) {
    const auto apply = [this, j](Vec x, Vec y) -> PetscErrorCode {
      PetscCall(ChainTranspose(x, y));
      PetscScalar sum = 0.0;
      PetscCall(VecSum(x, &sum));
      PetscCall(VecAYPX(y, -1.0, x));  // y = x - P̄ᵀx
      PetscCall(VecShift(y, sum / j));
      return 0;
    };
    Eigen::VectorXd rhs = Eigen::VectorXd::Constant(jl_, 1.0 / j);
    WrappedVec b(rhs.data(), jl_, j_), x(rho.data(), jl_, j_);
    BPQL_RETURN_IF_ERROR(SolveShell("stationary law", jl_, j_, apply, b, x, KSPBCGS, 0, options_,
                                    &r->krylov_iterations_stationary));
    out->iterations = r->krylov_iterations_stationary;
    for (std::int64_t i = 0; i < jl_; ++i)
      if (!InClosedClass(out->classes, lo_ + i) || rho[i] < 0.0) rho[i] = 0.0;
  } else {
    Eigen::VectorXd next(jl_);
    WrappedVec x(rho.data(), jl_, j_), y(next.data(), jl_, j_);
    int k = 0;
    for (; k < options_.stationary.max_iterations; ++k) {
      BPQL_PETSC_TRY(ChainTranspose(x, y));
      next = 0.5 * (next + rho);
      next /= GlobalSum(next.sum());
      const double change = GlobalSum((next - rho).lpNorm<1>());
      rho = next;
      if (change <= options_.stationary.tolerance) break;
    }
    out->iterations = k + 1;
  }
  rho /= GlobalSum(rho.sum());
  {
    WrappedVec x(rho.data(), jl_, j_), y(flow.data(), jl_, j_);
    BPQL_PETSC_TRY(ChainTranspose(x, y));
  }
  out->residual_l1 = GlobalSum((flow - rho).lpNorm<1>());
  const double positive = GlobalSum((rho.array() > 0.0).all() ? 0.0 : 1.0);
  out->irreducible = out->classes.num_closed_classes() == 1 && out->classes.num_transient == 0 && positive == 0.0;
  if (split_) {
    // Each rank keeps its rows of ρ and chooses its rows of the weights (RunVerify does not).
    r->rows_split = true;
    r->rows_first = clo_;
    switch (options_.weight_kind) {
      case WeightKind::kUniform: r->weights = Eigen::VectorXd::Constant(jl_, 1.0 / j); break;
      case WeightKind::kFile:
        r->weights.resize(jl_);
        for (std::int64_t i = 0; i < jl_; ++i) r->weights[i] = options_.file_weights[PetscContractIndex(space_, lo_ + i)];
        break;
      case WeightKind::kStationary: r->weights = rho; break;
    }
    out->distribution = std::move(rho);
    return Status::Ok();
  }
  // Gathered: every rank keeps the whole law in the contract's order (RunVerify's weights
  // need it).
  Eigen::VectorXd contract(cl_);
  BPQL_RETURN_IF_ERROR(PermuteRows(space_, rho.data(), lo_, hi_, contract.data(), clo_, chi_, 1, true));
  BPQL_RETURN_IF_ERROR(AllGather(contract, 1, &out->distribution));
  rho_local_ = std::move(rho);
  return Status::Ok();
}

Status PetscEngine::BeliefStream(VerifyResult* r) {
  const int n = n_, m = m_;
  if (split_) {
    weights_ = &r->weights;
    rho_ = &r->stationary.distribution;
  } else {
    weights_local_.resize(jl_);
    for (std::int64_t i = 0; i < jl_; ++i) weights_local_[i] = r->weights[PetscContractIndex(space_, lo_ + i)];
    weights_ = &weights_local_;
    rho_ = &rho_local_;
  }
  const Eigen::VectorXd& wl = *weights_;
  const RowMatrix& pi = *policy_local_;
  entropy_local_ = PolicyEntropy(pi);
  Eigen::MatrixXd parts = Eigen::MatrixXd::Zero(n, n * m);  // [G_0 .. G_{m-1}], lower halves
  RowMatrix scaled;
  ForEachLocalBelief(space_.delay(), [&](std::int64_t first, const RowMatrix& rows, int offset, int count) {
    const auto b = rows.middleRows(offset, count);
    const std::int64_t at = first - lo_;
    scaled.resize(count, n);
    for (int a = 0; a < m; ++a) {
      for (int k = 0; k < count; ++k)
        scaled.row(k) = std::sqrt(wl[at + k] * pi(at + k, a)) * b.row(k);
      parts.middleCols(a * n, n).selfadjointView<Eigen::Lower>().rankUpdate(scaled.transpose());
    }
  });
  AllreduceSum(&parts);  // the one all-reduce of the m Gram blocks
  gram_a_.assign(m, Eigen::MatrixXd::Zero(n, n));
  Eigen::MatrixXd gram = Eigen::MatrixXd::Zero(n, n);
  for (int a = 0; a < m; ++a) {
    gram_a_[a] = parts.middleCols(a * n, n).selfadjointView<Eigen::Lower>();
    gram += gram_a_[a];
  }
  r->gram = PseudoInverse(gram);
  return Status::Ok();
}

Status PetscEngine::BetaValues(VerifyResult* r) {
  const Eigen::VectorXd bt = BeliefTranspose(weights_->cwiseProduct(entropy_local_));
  BPQL_RETURN_IF_ERROR(AssembledStatus());
  return BetaValuesFromGramBlocks(mdp_, gram_a_, r->gram.inverse, bt, alpha_, gamma_, options_.iteration,
                                  &r->beta_values);
}

Status PetscEngine::Evaluation(VerifyResult* r) {
  AugmentedEvaluation& ev = r->augmented;
  ev.method_used = SolveMethod::kIterative;
  const Eigen::VectorXd& wl = *weights_;
  // R̄ = B R (this rank's rows) for R̄soft, then dropped during the solve and built again for
  // Q̄: j_local m numbers fewer at the solve's peak for one more product with B.
  Eigen::VectorXd soft;
  {
    RowMatrix rewards;
    BeliefColumns(mdp_.rewards, &rewards);
    soft = SoftPolicyReward(rewards, *policy_local_, alpha_);
  }
  values_local_ = Belief(r->beta_values.direct);
  const double gamma = gamma_;
  const auto apply = [this, gamma](Vec x, Vec y) -> PetscErrorCode {
    PetscCall(Chain(x, y));
    PetscCall(VecAYPX(y, -gamma, x));  // y = x - γ P̄x
    return 0;
  };
  {
    WrappedVec b(soft.data(), jl_, j_), x(values_local_.data(), jl_, j_);
    BPQL_RETURN_IF_ERROR(
        SolveShell("augmented values", jl_, j_, apply, b, x, KSPBCGS, 0, options_, &r->krylov_iterations_values));
  }
  ev.iterations = r->krylov_iterations_values;
  Eigen::VectorXd pv(jl_);
  {
    WrappedVec x(values_local_.data(), jl_, j_), y(pv.data(), jl_, j_);
    BPQL_PETSC_TRY(Chain(x, y));
  }
  ev.bellman_residual = GlobalMax((values_local_ - soft - gamma * pv).lpNorm<Eigen::Infinity>());
  Eigen::VectorXd().swap(soft);
  Eigen::VectorXd().swap(pv);
  q_local_.resize(jl_, m_);
  BPQL_PETSC_TRY(AllActionTransitions(values_local_, &q_local_));
  {
    RowMatrix rewards;
    BeliefColumns(mdp_.rewards, &rewards);
    q_local_ = rewards + gamma * q_local_;
  }
  r->beta_values_least_squares = r->gram.inverse * BeliefTranspose(wl.cwiseProduct(values_local_));
  BPQL_RETURN_IF_ERROR(AssembledStatus());
  if (split_) {
    // The result holds this rank's rows (Values/Qs read them from there from now on).
    ev.values = std::move(values_local_);
    ev.q = std::move(q_local_);
    return Status::Ok();
  }
  Eigen::VectorXd contract(cl_), q_contract(cl_ * m_);
  BPQL_RETURN_IF_ERROR(PermuteRows(space_, values_local_.data(), lo_, hi_, contract.data(), clo_, chi_, 1, true));
  BPQL_RETURN_IF_ERROR(PermuteRows(space_, q_local_.data(), lo_, hi_, q_contract.data(), clo_, chi_, m_, true));
  BPQL_RETURN_IF_ERROR(Gather(contract, 1, &ev.values));
  Eigen::VectorXd q_flat;
  BPQL_RETURN_IF_ERROR(Gather(q_contract, m_, &q_flat));
  if (rank_ == 0) ev.q = Eigen::Map<const RowMatrix>(q_flat.data(), j_, m_);
  return Status::Ok();
}

Status PetscEngine::BetaQProjected(VerifyResult* r) {
  const int n = n_, m = m_;
  const double gamma = gamma_;
  std::vector<SymmetricPseudoInverse> ga_pinv;
  for (int a = 0; a < m; ++a) {
    ga_pinv.push_back(PseudoInverse(gram_a_[a]));
    r->beta_q_projected.gram_ranks.push_back(ga_pinv.back().rank);
  }
  RowMatrix work(jl_, m);
  Eigen::VectorXd value(jl_);
  const Eigen::VectorXd& wl = *weights_;
  const RowMatrix& pi = *policy_local_;
  // F(Q)(:, a) = G_a⁺ Bᵀ D_a P̄_a (sum_a' π̄_a' ∘ B Q(:, a') + c H).
  auto project = [&](const Eigen::MatrixXd& q, double entropy_scale, Eigen::MatrixXd* f) -> PetscErrorCode {
    BeliefColumns(q, &work);
    for (std::int64_t i = 0; i < jl_; ++i) value[i] = entropy_scale * entropy_local_[i] + work.row(i).dot(pi.row(i));
    PetscCall(AllActionTransitions(value, &work));
    for (std::int64_t i = 0; i < jl_; ++i) work.row(i) = work.row(i).cwiseProduct(pi.row(i)) * wl[i];
    const Eigen::MatrixXd projected = BeliefTransposeColumns(work);
    PetscCall(assembled_error_);
    f->resize(n, m);
    for (int a = 0; a < m; ++a) f->col(a) = ga_pinv[a].inverse * projected.col(a);
    return 0;
  };
  Eigen::MatrixXd rhs_q, zero_q = Eigen::MatrixXd::Zero(n, m);
  BPQL_PETSC_TRY(project(zero_q, alpha_, &rhs_q));
  rhs_q *= gamma;
  for (int a = 0; a < m; ++a) rhs_q.col(a) += ga_pinv[a].inverse * (gram_a_[a] * mdp_.rewards.col(a));
  Eigen::MatrixXd q_start(n, m);
  for (int a = 0; a < m; ++a) q_start.col(a) = mdp_.rewards.col(a) + gamma * (mdp_.P(a) * r->beta_values.direct);
  // The nm-vector is a distributed Vec (KSP's), gathered whole on every rank for a product.
  const std::int64_t size = static_cast<std::int64_t>(n) * m;
  std::int64_t first = 0, last = 0;
  DefaultRange(size, rank_, ranks_, &first, &last);
  Eigen::VectorXd rhs_local = Eigen::Map<const Eigen::VectorXd>(rhs_q.data(), size).segment(first, last - first);
  Eigen::VectorXd x_local = Eigen::Map<const Eigen::VectorXd>(q_start.data(), size).segment(first, last - first);
  Eigen::VectorXd whole(size);
  const auto gather_whole = [&](Vec x) -> PetscErrorCode {
    const PetscScalar* xa = nullptr;
    PetscCall(VecGetArrayRead(x, &xa));
    Eigen::VectorXd part = Eigen::Map<const Eigen::VectorXd>(xa, last - first);
    PetscCall(VecRestoreArrayRead(x, &xa));
    return AllGather(part, 1, &whole).ok() ? 0 : PETSC_ERR_LIB;
  };
  const auto apply = [&](Vec x, Vec y) -> PetscErrorCode {
    PetscCall(gather_whole(x));
    Eigen::MatrixXd f;
    PetscCall(project(Eigen::Map<const Eigen::MatrixXd>(whole.data(), n, m), 0.0, &f));
    const Eigen::VectorXd out = whole - gamma * Eigen::Map<const Eigen::VectorXd>(f.data(), size);
    PetscScalar* ya = nullptr;
    PetscCall(VecGetArray(y, &ya));
    Eigen::Map<Eigen::VectorXd>(ya, last - first) = out.segment(first, last - first);
    PetscCall(VecRestoreArray(y, &ya));
    return 0;
  };
  {
    Vec b = nullptr, x = nullptr;
    BPQL_PETSC_TRY(VecCreateMPIWithArray(PETSC_COMM_WORLD, 1, static_cast<PetscInt>(last - first),
                                         static_cast<PetscInt>(size), rhs_local.data(), &b));
    BPQL_PETSC_TRY(VecCreateMPIWithArray(PETSC_COMM_WORLD, 1, static_cast<PetscInt>(last - first),
                                         static_cast<PetscInt>(size), x_local.data(), &x));
    const Status solved = SolveShell("beta Q projected", last - first, size, apply, b, x, KSPGMRES,
                                     static_cast<int>(std::min<std::int64_t>(size, options_.krylov_max_iterations)),
                                     options_, &r->krylov_iterations_beta_q);
    if (solved.ok()) {
      const PetscErrorCode error = gather_whole(x);
      VecDestroy(&b);
      VecDestroy(&x);
      BPQL_PETSC_TRY(error);
    } else {
      VecDestroy(&b);
      VecDestroy(&x);
      return solved;
    }
  }
  BetaQValues& bq = r->beta_q_projected;
  bq.direct = Eigen::Map<const Eigen::MatrixXd>(whole.data(), n, m);
  Eigen::MatrixXd f;
  BPQL_PETSC_TRY(project(bq.direct, alpha_, &f));
  Eigen::MatrixXd backup = gamma * f;
  for (int a = 0; a < m; ++a) backup.col(a) += ga_pinv[a].inverse * (gram_a_[a] * mdp_.rewards.col(a));
  bq.iterated = backup;
  bq.iterations = r->krylov_iterations_beta_q;
  bq.converged = true;
  bq.max_difference = (backup - bq.direct).cwiseAbs().maxCoeff();
  return Status::Ok();
}

Status PetscEngine::BetaQSampled(VerifyResult* r) {
  const int n = n_, m = m_;
  Eigen::MatrixXd stats = Eigen::MatrixXd::Zero(n, m * (m + 2));  // [weight | entropy | acc_0 .. acc_{m-1}]
  const std::int64_t newest = j_ / m;                            // the weight of a_d in the layout
  ForEachLocalBelief(space_.delay() - 1, [&](std::int64_t first, const RowMatrix& rows, int offset, int count) {
    for (int k = 0; k < count; ++k) {
      const std::int64_t i = first + k - lo_;
      const int a = static_cast<int>((first + k) / newest);
      const double rho = (*rho_)[i];
      if (rho == 0.0) continue;
      const auto beta = rows.row(offset + k).transpose();
      stats.col(a) += rho * beta;
      stats.col(m + a) += (rho * entropy_local_[i]) * beta;
      stats.middleCols(2 * m + a * m, m) += beta * (rho * policy_local_->row(i));
    }
  });
  AllreduceSum(&stats);
  Eigen::MatrixXd weight = stats.leftCols(m), entropy_next = stats.middleCols(m, m);
  std::vector<Eigen::MatrixXd> accumulated(m);
  for (int a = 0; a < m; ++a) accumulated[a] = stats.middleCols(2 * m + a * m, m);
  for (Eigen::Index k = 0; k < weight.size(); ++k)
    if (weight.data()[k] < 1e-300) weight.data()[k] = 0.0;
  return SolveBetaQSampledFromStatistics(mdp_, false, weight, accumulated, entropy_next, policy_, alpha_,
                                         &r->beta_q_sampled);
}

Status PetscEngine::Residuals(VerifyResult* r) {
  const Eigen::VectorXd& w = *weights_;
  const Eigen::VectorXd& values = Values(*r);
  const auto wnorm = [&](const Eigen::VectorXd& v) { return std::sqrt(std::max(0.0, GlobalSum(v.dot(w.cwiseProduct(v))))); };
  r->residual_w_norm = wnorm(values - Belief(r->beta_values.direct));
  r->projection_w_error = wnorm(values - Belief(r->beta_values_least_squares));
  {
    RowMatrix fitted(jl_, m_);
    BeliefColumns(r->beta_q_projected.direct, &fitted);
    fitted = Qs(*r) - fitted;
    const double local = WPolicyNorm(fitted, w, *policy_local_);
    r->q_residual_w_norm = std::sqrt(GlobalSum(local * local));
  }
  BPQL_RETURN_IF_ERROR(AssembledStatus());
  DestroyAssembled();  // the last products: freed before the permutation's copies
  if (split_) BPQL_RETURN_IF_ERROR(FinishSplit(r));
  return Status::Ok();
}

const char* PetscEngine::PhaseLabel(VerifyPhase phase) const {
  switch (phase) {
    case VerifyPhase::kPrepare:
      return options_.petsc_operators == PetscOperators::kAssembled ? "operators (scatter, assembled)"
                                                                    : "operators (scatter)";
    case VerifyPhase::kStationary: return "stationary (classes + KSP)";
    case VerifyPhase::kBeliefStream: return "belief stream (R-bar, Gram)";
    case VerifyPhase::kBetaValues: return "beta values";
    case VerifyPhase::kEvaluation: return "augmented values (KSP)";
    case VerifyPhase::kBetaQProjected: return "beta Q projected (KSP)";
    case VerifyPhase::kBetaQSampled: return "beta Q sampled";
    case VerifyPhase::kContraction:
      return options_.petsc_modulus == PetscModulus::kSlepc ? "contraction (SLEPc SVD)" : "contraction (power method)";
    case VerifyPhase::kResiduals: return "residuals";
  }
  return nullptr;
}

std::string PetscEngine::DescribeThreads() const {
  return fmt::format("{} MPI rank{} (PETSc), 1 thread each{}", ranks_, ranks_ == 1 ? "" : "s",
                     options_.petsc_operators == PetscOperators::kAssembled ? ", operators assembled (MPIAIJ)" : "");
}

Status PetscEngine::FindClasses(StationaryResult* out) {
  const double positive = (policy_local_->array() > 0.0).all() ? 1.0 : 0.0;
  double everywhere = 0.0;
  MPI_Allreduce(&positive, &everywhere, 1, MPI_DOUBLE, MPI_MIN, PETSC_COMM_WORLD);
  if (everywhere == 1.0 && split_) {
    // Every action possible everywhere: the classes of the union graph of the P_a, each
    // lifted to all windows (as AnalyzeAugmentedChainClasses lifts them), O(n) memory.
    SparseRowMatrix any = mdp_.P(0);
    for (int a = 1; a < m_; ++a) any += mdp_.P(a);
    const ChainClasses small = AnalyzeChainClasses(any);
    state_class_ = small.closed_class_of;
    ChainClasses& classes = out->classes;
    classes = ChainClasses{};
    classes.closed_class_sizes.assign(small.closed_class_sizes.size(), 0);
    const std::int64_t windows = space_.num_windows();
    for (int s = 0; s < n_; ++s) {
      const int c = state_class_[s];
      if (c >= 0) {
        classes.closed_class_sizes[c] += windows;
        continue;
      }
      classes.num_transient += windows;
      for (std::int64_t w = 0; w < windows && classes.transient_examples.size() < 8; ++w)
        classes.transient_examples.push_back(s * windows + w);
    }
    return Status::Ok();
  }
  if (policy_whole_) {
    out->classes = AnalyzeAugmentedChainClasses(mdp_, space_, policy_);  // replicated, O(j)
    return Status::Ok();
  }
  return Status::InvalidArgument(
      "--engine petsc: the policy gives some action probability 0 and each rank holds only its rows: the "
      "chain's classes then need the whole policy on every rank (give it as a file: --policy FILE)");
}

}  // namespace bpql::petsc_engine_detail
