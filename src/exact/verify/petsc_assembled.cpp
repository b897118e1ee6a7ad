// The petsc engine's assembled operators (--petsc-operators assembled): P̄_π and B as MPIAIJ
// matrices, exactly preallocated, and the products with B.
#include <petscksp.h>

#include <fmt/format.h>

#include <cstdlib>
#include "verify/petsc_engine_class.hpp"

namespace bpql::petsc_engine_detail {

Status PetscEngine::AssembleOperators() {
  const int n = n_, m = m_;
  const std::int64_t lead = j_ / m;  // the column offset of a' in the layout
  const auto row_entries = [this](int a1, int s) {
    PetscInt count = 0;
    for (SparseRowMatrix::InnerIterator it(mdp_.P(a1), s); it; ++it) ++count;
    return count;
  };
  double chain_entries = 0.0;
  {
    std::vector<PetscInt> diagonal(static_cast<std::size_t>(jl_)), off(static_cast<std::size_t>(jl_));
    ForEachLocalRow([&](std::int64_t i, int s, int a1, std::int64_t group) {
      const PetscInt entries = row_entries(a1, s);
      PetscInt held = 0;
      for (int a = 0; a < m; ++a) held += block_at_[group * m + a] < 0 ? 1 : 0;
      diagonal[i] = held * entries;
      off[i] = (m - held) * entries;
      chain_entries += static_cast<double>(m * entries);
    });
    BPQL_PETSC_TRY(MatCreate(PETSC_COMM_WORLD, &chain_mat_));
    BPQL_PETSC_TRY(MatSetSizes(chain_mat_, static_cast<PetscInt>(jl_), static_cast<PetscInt>(jl_),
                               static_cast<PetscInt>(j_), static_cast<PetscInt>(j_)));
    BPQL_PETSC_TRY(MatSetType(chain_mat_, MATMPIAIJ));
    BPQL_PETSC_TRY(MatMPIAIJSetPreallocation(chain_mat_, 0, diagonal.data(), 0, off.data()));
  }
  BPQL_PETSC_TRY(MatSetOption(chain_mat_, MAT_NEW_NONZERO_ALLOCATION_ERR, PETSC_TRUE));
  BPQL_PETSC_TRY(MatSetOption(chain_mat_, MAT_NO_OFF_PROC_ENTRIES, PETSC_TRUE));
  {
    std::vector<PetscInt> columns;
    std::vector<PetscScalar> values;
    const double* pi = policy_local_->data();
    PetscErrorCode error = 0;
    ForEachLocalRow([&](std::int64_t i, int s, int a1, std::int64_t group) {
      if (error != 0) return;
      columns.clear();
      values.clear();
      const std::int64_t base = static_cast<std::int64_t>(n) * (group_first_ + group);
      for (int a = 0; a < m; ++a)
        for (SparseRowMatrix::InnerIterator it(mdp_.P(a1), s); it; ++it) {
          columns.push_back(static_cast<PetscInt>(base + a * lead + it.col()));
          values.push_back(it.value() * pi[i * m + a]);
        }
      const PetscInt row = static_cast<PetscInt>(lo_ + i);
      error = MatSetValues(chain_mat_, 1, &row, static_cast<PetscInt>(columns.size()), columns.data(),
                           values.data(), INSERT_VALUES);
    });
    BPQL_PETSC_TRY(error);
  }
  BPQL_PETSC_TRY(MatAssemblyBegin(chain_mat_, MAT_FINAL_ASSEMBLY));
  BPQL_PETSC_TRY(MatAssemblyEnd(chain_mat_, MAT_FINAL_ASSEMBLY));
  // B: PETSc's default split of the n columns (its n-vectors), set explicitly so that the
  // all-gather of Bᵀx below knows every rank's part.
  std::int64_t nlo = 0, nhi = 0;
  n_counts_.assign(ranks_, 0);
  n_offsets_.assign(ranks_, 0);
  for (int k = 0; k < ranks_; ++k) {
    DefaultRange(n, k, ranks_, &nlo, &nhi);
    n_offsets_[k] = static_cast<int>(nlo);
    n_counts_[k] = static_cast<int>(nhi - nlo);
  }
  nlo_ = n_offsets_[rank_];
  const PetscInt local_columns = n_counts_[rank_];
  BPQL_PETSC_TRY(MatCreate(PETSC_COMM_WORLD, &belief_mat_));
  BPQL_PETSC_TRY(MatSetSizes(belief_mat_, static_cast<PetscInt>(jl_), local_columns, static_cast<PetscInt>(j_), n));
  BPQL_PETSC_TRY(MatSetType(belief_mat_, MATMPIAIJ));
  BPQL_PETSC_TRY(MatMPIAIJSetPreallocation(belief_mat_, local_columns, nullptr, n - local_columns, nullptr));
  BPQL_PETSC_TRY(MatSetOption(belief_mat_, MAT_NEW_NONZERO_ALLOCATION_ERR, PETSC_TRUE));
  BPQL_PETSC_TRY(MatSetOption(belief_mat_, MAT_NO_OFF_PROC_ENTRIES, PETSC_TRUE));
  {
    std::vector<PetscInt> all(static_cast<std::size_t>(n)), rows;
    for (int c = 0; c < n; ++c) all[c] = c;
    PetscErrorCode error = 0;
    ForEachLocalBelief(space_.delay(), [&](std::int64_t first, const RowMatrix& beliefs, int offset, int count) {
      if (error != 0) return;
      rows.resize(static_cast<std::size_t>(count));
      for (int k = 0; k < count; ++k) rows[k] = static_cast<PetscInt>(first + k);
      error = MatSetValues(belief_mat_, count, rows.data(), n, all.data(),
                           beliefs.data() + static_cast<std::int64_t>(offset) * n, INSERT_VALUES);
    });
    BPQL_PETSC_TRY(error);
  }
  BPQL_PETSC_TRY(MatAssemblyBegin(belief_mat_, MAT_FINAL_ASSEMBLY));
  BPQL_PETSC_TRY(MatAssemblyEnd(belief_mat_, MAT_FINAL_ASSEMBLY));
  BPQL_PETSC_TRY(MatCreateVecs(belief_mat_, &belief_in_, &belief_out_));
  // The preallocation was exact: nothing allocated while inserting, every entry used.
  const double expected[2] = {chain_entries, static_cast<double>(jl_) * n};
  const char* const names[2] = {"P-bar", "B"};
  int k = 0;
  for (Mat a : {chain_mat_, belief_mat_}) {
    MatInfo info;
    BPQL_PETSC_TRY(MatGetInfo(a, MAT_LOCAL, &info));
    if (info.mallocs != 0 || info.nz_unneeded != 0 || info.nz_used != expected[k])
      return Status::NumericalError(fmt::format(
          "--petsc-operators assembled: {} on rank {}: {} entries used of {} expected, {} unneeded, {} mallocs",
          names[k], rank_, info.nz_used, expected[k], info.nz_unneeded, info.mallocs));
    ++k;
  }
  if (std::getenv("BPQL_VERIFY_TIMING") != nullptr)
    fmt::print(stderr, "petsc rank {} of {}: assembled P-bar {:.0f} and B {:.0f} nonzeros\n", rank_, ranks_,
               expected[0], expected[1]);
  return Status::Ok();
}

void PetscEngine::AssembledBelief(const Eigen::Ref<const Eigen::VectorXd>& x, Eigen::VectorXd* y) const {
  if (assembled_error_ != 0) return;
  const auto run = [&]() -> PetscErrorCode {
    PetscScalar* in = nullptr;
    PetscCall(VecGetArray(belief_in_, &in));
    for (int c = 0; c < n_counts_[rank_]; ++c) in[c] = x[nlo_ + c];
    PetscCall(VecRestoreArray(belief_in_, &in));
    PetscCall(MatMult(belief_mat_, belief_in_, belief_out_));
    const PetscScalar* out = nullptr;
    PetscCall(VecGetArrayRead(belief_out_, &out));
    for (std::int64_t i = 0; i < jl_; ++i) (*y)[i] = out[i];
    PetscCall(VecRestoreArrayRead(belief_out_, &out));
    return 0;
  };
  assembled_error_ = run();
}

void PetscEngine::AssembledBeliefTranspose(const Eigen::VectorXd& x, Eigen::VectorXd* y) const {
  if (assembled_error_ != 0) return;
  const auto run = [&]() -> PetscErrorCode {
    PetscScalar* rows = nullptr;
    PetscCall(VecGetArray(belief_out_, &rows));
    for (std::int64_t i = 0; i < jl_; ++i) rows[i] = x[i];
    PetscCall(VecRestoreArray(belief_out_, &rows));
    PetscCall(MatMultTranspose(belief_mat_, belief_out_, belief_in_));
    const PetscScalar* part = nullptr;
    PetscCall(VecGetArrayRead(belief_in_, &part));
    const int error = MPI_Allgatherv(part, n_counts_[rank_], MPI_DOUBLE, y->data(), n_counts_.data(),
                                     n_offsets_.data(), MPI_DOUBLE, PETSC_COMM_WORLD);
    PetscCall(VecRestoreArrayRead(belief_in_, &part));
    return error == MPI_SUCCESS ? 0 : PETSC_ERR_LIB;
  };
  assembled_error_ = run();
}

}  // namespace bpql::petsc_engine_detail
