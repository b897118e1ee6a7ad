// The petsc engine's products as passes over this rank's rows (petsc_engine.cpp, "P̄_π and
// P̄_πᵀ are one MATSHELL"): the chain P̄_π and its transpose through the ghost scatter, P̄_a for
// every action, the belief products B V and BᵀX along the group products, and KSP on a shell.
#include <petscksp.h>

#include <fmt/format.h>

#include <algorithm>
#include <functional>
#include "verify/petsc_engine_class.hpp"

namespace bpql::petsc_engine_detail {

double GlobalSum(double local) {
  double global = 0.0;
  MPI_Allreduce(&local, &global, 1, MPI_DOUBLE, MPI_SUM, PETSC_COMM_WORLD);
  return global;
}

double GlobalMax(double local) {
  double global = 0.0;
  MPI_Allreduce(&local, &global, 1, MPI_DOUBLE, MPI_MAX, PETSC_COMM_WORLD);
  return global;
}

// A shell operator for KSP: y = mult(x).
struct ShellContext {
  std::function<PetscErrorCode(Vec, Vec)> mult;
};

PetscErrorCode ShellMult(Mat a, Vec x, Vec y) {
  void* context = nullptr;
  PetscCall(MatShellGetContext(a, &context));
  return static_cast<ShellContext*>(context)->mult(x, y);
}

Status SolveShell(const char* what, std::int64_t local, std::int64_t global, std::function<PetscErrorCode(Vec, Vec)> mult,
                  Vec b, Vec x, KSPType type, int restart, const VerifyOptions& options, int* iterations) {
  ShellContext context{std::move(mult)};
  Mat a = nullptr;
  KSP ksp = nullptr;
  const auto cleanup = [&]() {
    KSPDestroy(&ksp);
    MatDestroy(&a);
  };
  Status status = [&]() -> Status {
    BPQL_PETSC_TRY(MatCreateShell(PETSC_COMM_WORLD, static_cast<PetscInt>(local), static_cast<PetscInt>(local),
                                  static_cast<PetscInt>(global), static_cast<PetscInt>(global), &context, &a));
    BPQL_PETSC_TRY(MatShellSetOperation(a, MATOP_MULT, reinterpret_cast<void (*)(void)>(&ShellMult)));
    BPQL_PETSC_TRY(KSPCreate(PETSC_COMM_WORLD, &ksp));
    BPQL_PETSC_TRY(KSPSetOperators(ksp, a, a));
    BPQL_PETSC_TRY(KSPSetType(ksp, type));
    if (restart > 0) BPQL_PETSC_TRY(KSPGMRESSetRestart(ksp, restart));
    PC pc = nullptr;
    BPQL_PETSC_TRY(KSPGetPC(ksp, &pc));
    BPQL_PETSC_TRY(PCSetType(pc, PCNONE));
    BPQL_PETSC_TRY(KSPSetTolerances(ksp, options.krylov_tolerance, 0.0, PETSC_DEFAULT, options.krylov_max_iterations));
    BPQL_PETSC_TRY(KSPSetInitialGuessNonzero(ksp, PETSC_TRUE));
    BPQL_PETSC_TRY(KSPSetFromOptions(ksp));
    BPQL_PETSC_TRY(KSPSolve(ksp, b, x));
    KSPConvergedReason reason;
    PetscInt its = 0;
    BPQL_PETSC_TRY(KSPGetConvergedReason(ksp, &reason));
    BPQL_PETSC_TRY(KSPGetIterationNumber(ksp, &its));
    *iterations = static_cast<int>(its);
    if (reason < 0) {
      KSPType used = nullptr;
      KSPGetType(ksp, &used);
      return Status::NotConverged(fmt::format("--engine petsc: {}: KSP {} stopped ({}) after {} iterations", what,
                                              used != nullptr ? used : "?", KSPConvergedReasons[reason],
                                              static_cast<long long>(its)));
    }
    return Status::Ok();
  }();
  cleanup();
  return status;
}

PetscErrorCode PetscEngine::Chain(Vec x, Vec y) const {
  if (chain_mat_ != nullptr) return MatMult(chain_mat_, x, y);  // --petsc-operators assembled
  PetscCall(VecScatterBegin(scatter_, x, ghost_vec_, INSERT_VALUES, SCATTER_FORWARD));
  PetscCall(VecScatterEnd(scatter_, x, ghost_vec_, INSERT_VALUES, SCATTER_FORWARD));
  const PetscScalar* g = nullptr;
  const PetscScalar* in = nullptr;
  PetscScalar* out = nullptr;
  PetscCall(VecGetArrayRead(ghost_vec_, &g));
  PetscCall(VecGetArrayRead(x, &in));
  PetscCall(VecGetArray(y, &out));
  SetBlockBases(const_cast<double*>(in), const_cast<double*>(g));  // read only here
  const int m = m_;
  const double* pi = policy_local_->data();
  ForEachLocalRow([&](std::int64_t i, int s, int a1, std::int64_t group) {
    double* const* blocks = block_base_.data() + group * m;
    const double* policy_row = pi + i * m;
    double sum = 0.0;
    for (SparseRowMatrix::InnerIterator it(mdp_.P(a1), s); it; ++it) {
      double inner = 0.0;
      for (int a = 0; a < m; ++a) inner += policy_row[a] * blocks[a][it.col()];
      sum += it.value() * inner;
    }
    out[i] = sum;
  });
  PetscCall(VecRestoreArray(y, &out));
  PetscCall(VecRestoreArrayRead(x, &in));
  PetscCall(VecRestoreArrayRead(ghost_vec_, &g));
  return 0;
}

PetscErrorCode PetscEngine::ChainTranspose(Vec x, Vec y) const {
  if (chain_mat_ != nullptr) return MatMultTranspose(chain_mat_, x, y);  // --petsc-operators assembled
  PetscCall(VecSet(ghost_vec_, 0.0));
  PetscCall(VecSet(y, 0.0));
  const PetscScalar* in = nullptr;
  PetscScalar* g = nullptr;
  PetscScalar* out = nullptr;
  PetscCall(VecGetArrayRead(x, &in));
  PetscCall(VecGetArray(ghost_vec_, &g));
  PetscCall(VecGetArray(y, &out));
  SetBlockBases(out, g);
  const int m = m_;
  const double* pi = policy_local_->data();
  ForEachLocalRow([&](std::int64_t i, int s, int a1, std::int64_t group) {
    double* const* blocks = block_base_.data() + group * m;
    const double* policy_row = pi + i * m;
    const double xi = in[i];
    for (SparseRowMatrix::InnerIterator it(mdp_.P(a1), s); it; ++it) {
      const double scale = it.value() * xi;
      for (int a = 0; a < m; ++a) blocks[a][it.col()] += scale * policy_row[a];
    }
  });
  PetscCall(VecRestoreArray(y, &out));
  PetscCall(VecRestoreArray(ghost_vec_, &g));
  PetscCall(VecRestoreArrayRead(x, &in));
  PetscCall(VecScatterBegin(scatter_, ghost_vec_, y, ADD_VALUES, SCATTER_REVERSE));
  PetscCall(VecScatterEnd(scatter_, ghost_vec_, y, ADD_VALUES, SCATTER_REVERSE));
  return 0;
}

PetscErrorCode PetscEngine::AllActionTransitions(Eigen::VectorXd& v, RowMatrix* out) const {
  WrappedVec x(v.data(), jl_, j_);
  PetscCall(VecScatterBegin(scatter_, x, ghost_vec_, INSERT_VALUES, SCATTER_FORWARD));
  PetscCall(VecScatterEnd(scatter_, x, ghost_vec_, INSERT_VALUES, SCATTER_FORWARD));
  const PetscScalar* g = nullptr;
  PetscCall(VecGetArrayRead(ghost_vec_, &g));
  SetBlockBases(v.data(), const_cast<double*>(g));  // read only here
  const int m = m_;
  out->setZero(jl_, m);
  double* o = out->data();
  ForEachLocalRow([&](std::int64_t i, int s, int a1, std::int64_t group) {
    double* const* blocks = block_base_.data() + group * m;
    double* row = o + i * m;
    for (SparseRowMatrix::InnerIterator it(mdp_.P(a1), s); it; ++it)
      for (int a = 0; a < m; ++a) row[a] += it.value() * blocks[a][it.col()];
  });
  PetscCall(VecRestoreArrayRead(ghost_vec_, &g));
  return 0;
}

void PetscEngine::BeliefColumns(const Eigen::MatrixXd& v, RowMatrix* out) const {
  const int n = n_, m = m_;
  const Eigen::Index k = v.cols();
  const std::int64_t group = static_cast<std::int64_t>(n) * m;
  out->resize(jl_, k);
  if (belief_mat_ != nullptr) {  // --petsc-operators assembled: one MatMult a column
    Eigen::VectorXd column(jl_);
    for (Eigen::Index c = 0; c < k; ++c) {
      AssembledBelief(v.col(c), &column);
      out->col(c) = column;
    }
    return;
  }
  ForEachGroupProduct(v, space_.delay(), [&](std::int64_t g, const Eigen::MatrixXd& level) {
    const std::int64_t first = std::max(g * group, lo_), last = std::min((g + 1) * group, hi_);
    for (std::int64_t p = first; p < last; ++p) {
      const int q = static_cast<int>(p - g * group), s = q % n, a1 = q / n;
      auto row = out->row(p - lo_);
      row.setZero();
      for (SparseRowMatrix::InnerIterator it(mdp_.P(a1), s); it; ++it)
        for (Eigen::Index c = 0; c < k; ++c) row[c] += it.value() * level(it.col(), c);
    }
  });
}

Eigen::MatrixXd PetscEngine::BeliefTransposeColumns(const RowMatrix& x) const {
  if (belief_mat_ != nullptr) {  // --petsc-operators assembled: one MatMultTranspose a column
    Eigen::MatrixXd out(n_, x.cols());
    Eigen::VectorXd column(jl_), sum(n_);
    for (Eigen::Index c = 0; c < x.cols(); ++c) {
      column = x.col(c);
      AssembledBeliefTranspose(column, &sum);
      out.col(c) = sum;
    }
    return out;
  }
  Eigen::MatrixXd out = BeliefTransposeLocal(x);
  AllreduceSum(&out);  // the one all-reduce of the n x k result
  return out;
}

Eigen::MatrixXd PetscEngine::BeliefTransposeLocal(const RowMatrix& x) const {
  const int n = n_, m = m_, levels = std::max(0, space_.delay() - 1);
  const Eigen::Index k = x.cols();
  const std::int64_t group = static_cast<std::int64_t>(n) * m;
  std::vector<Eigen::MatrixXd> sum(levels + 1, Eigen::MatrixXd::Zero(n, k));
  std::vector<int> digit(levels + 1, -1);
  std::vector<std::int64_t> power(levels + 1, 1);  // level l holds digit a_{d + 1 - l}
  for (int l = levels - 1; l >= 1; --l) power[l] = power[l + 1] * m;
  const auto flush = [&](int down_to) {  // levels .. down_to into the level above each
    for (int l = levels; l >= down_to; --l) {
      if (digit[l] < 0) continue;
      sum[l - 1].noalias() += mdp_.P(digit[l]).transpose() * sum[l];
      sum[l].setZero();
    }
  };
  if (jl_ > 0) {
    for (std::int64_t g = lo_ / group; g <= (hi_ - 1) / group; ++g) {
      int from = levels + 1;
      for (int l = 1; l <= levels; ++l)
        if (digit[l] != static_cast<int>((g / power[l]) % m)) {
          from = l;
          break;
        }
      flush(from);
      for (int l = from; l <= levels; ++l) digit[l] = static_cast<int>((g / power[l]) % m);
      Eigen::MatrixXd& top = sum[levels];
      const std::int64_t first = std::max(g * group, lo_), last = std::min((g + 1) * group, hi_);
      for (std::int64_t p = first; p < last; ++p) {
        const int q = static_cast<int>(p - g * group), s = q % n, a1 = q / n;
        const auto row = x.row(p - lo_);
        for (SparseRowMatrix::InnerIterator it(mdp_.P(a1), s); it; ++it)
          for (Eigen::Index c = 0; c < k; ++c) top(it.col(), c) += it.value() * row[c];
      }
    }
    flush(1);
  }
  return sum[0];  // this rank's part (BeliefTransposeColumns reduces)
}

}  // namespace bpql::petsc_engine_detail
