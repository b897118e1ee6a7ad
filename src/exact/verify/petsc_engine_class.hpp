// Private (bpql_petsc): the petsc engine's class, its phases defined in petsc_phases.cpp and
// petsc_modulus.cpp, its layout and scatter in petsc_layout.cpp, its shell products in
// petsc_shell_operators.cpp and its assembled operators in petsc_assembled.cpp; the design is
// described at the top of petsc_engine.cpp.
#pragma once

#include <petscksp.h>

#include <cstdint>
#include <functional>
#include <string>
#include <vector>

#include "bpql/verify/petsc_runtime.hpp"
#include "verify/petsc_engine.hpp"
#include "verify/petsc_try.hpp"

namespace bpql::petsc_engine_detail {

#define BPQL_PETSC_TRY(call) BPQL_PETSC_TRY_IN("--engine petsc", call)

// The rows [first, last) of PETSc's default split of `size` entries over the ranks.
void DefaultRange(std::int64_t size, int rank, int ranks, std::int64_t* first, std::int64_t* last);

// A PETSc Vec over Eigen storage (the local part of a distributed vector), destroyed with it.
class WrappedVec {
 public:
  WrappedVec(double* data, std::int64_t local, std::int64_t global) {
    VecCreateMPIWithArray(PETSC_COMM_WORLD, 1, static_cast<PetscInt>(local), static_cast<PetscInt>(global), data, &v_);
  }
  ~WrappedVec() { VecDestroy(&v_); }
  WrappedVec(const WrappedVec&) = delete;
  WrappedVec& operator=(const WrappedVec&) = delete;
  operator Vec() const { return v_; }

 private:
  Vec v_ = nullptr;
};

// The sum and the maximum of one number over the ranks.
double GlobalSum(double local);
double GlobalMax(double local);

template <typename Matrix>
void AllreduceSum(Matrix* x) {
  MPI_Allreduce(MPI_IN_PLACE, x->data(), static_cast<int>(x->size()), MPI_DOUBLE, MPI_SUM, PETSC_COMM_WORLD);
}

// Solves A x = b for the shell A of local rows `local` (global `global`) with KSP: `type`
// unless the PETSc options say otherwise, no preconditioner (shell operators), relative
// residual `tolerance`, starting from x. NotConverged with KSP's reason.
Status SolveShell(const char* what, std::int64_t local, std::int64_t global, std::function<PetscErrorCode(Vec, Vec)> mult,
                  Vec b, Vec x, KSPType type, int restart, const VerifyOptions& options, int* iterations);

// One order's rows from the other's: `from` holds this rank's rows [from_first, from_last) of
// one order, `to` gets its rows [to_first, to_last) of the other (to_contract: the contract's
// order from the layout's, else the reverse; each order split over the ranks its own way).
// `width` numbers a row. VecScatters on block index sets (a row a block), collective, in rounds
// of at most kPermuteRows rows per rank, so that PETSc's indices and buffers stay bounded
// beside the two arrays.
Status PermuteRows(const AugmentedSpace& space, const double* from, std::int64_t from_first, std::int64_t from_last,
                   double* to, std::int64_t to_first, std::int64_t to_last, int width, bool to_contract);

class PetscEngine final : public VerifyEnginePhases {
 public:
  explicit PetscEngine(const VerifyRequest& request);
  ~PetscEngine() override;
  // The layout, this rank's policy rows in it, the ghost blocks its rows read and the scatter
  // that fetches them.
  Status Prepare(VerifyResult*) override;
  Status StationaryLaw(VerifyResult* r) override;
  Status BeliefStream(VerifyResult* r) override;
  Status BetaValues(VerifyResult* r) override;
  // (I - γP̄_π)V̄ = R̄soft by KSP from B V_β, then Q̄ and G⁺BᵀD V̄; V̄ and Q̄ gathered on rank 0.
  Status Evaluation(VerifyResult* r) override;
  // The projected beta Q: GMRES (KSP) on the nm-dimensional fixed point, each product a pass
  // over the distributed rows.
  Status BetaQProjected(VerifyResult* r) override;
  // The sampled critic's statistics over this rank's rows s̄_{t+1} = (s, a_1..a_d), with the
  // partial beliefs β = e_s P_{a_1}..P_{a_{d-1}} of delay d - 1 and the newest action a = a_d;
  // one all-reduce of (m + 2) n m numbers.
  Status BetaQSampled(VerifyResult* r) override;
  // The matrix-free engine's power method on A*A, A = Π_W γP̄_π, from the same start vector.
  Status Contraction(VerifyResult* r) override;
  Status Residuals(VerifyResult* r) override;
  const char* PhaseLabel(VerifyPhase phase) const override;
  std::string DescribeThreads() const override;

 private:
  // The chain's classes (see the file's comment), alike on every rank.
  Status FindClasses(StationaryResult* out);
  bool InClosedClass(const ChainClasses& classes, std::int64_t i) const {
    return state_class_.empty() ? classes.closed_class_of[PetscContractIndex(space_, i)] >= 0 : state_class_[i % n_] >= 0;
  }
  // This rank's rows of V̄ and Q̄ after Evaluation (in the result when split).
  const Eigen::VectorXd& Values(const VerifyResult& r) const { return split_ ? r.augmented.values : values_local_; }
  const RowMatrix& Qs(const VerifyResult& r) const { return split_ ? r.augmented.q : q_local_; }
  // The W-norm modulus by SLEPc (PetscModulus::kSlepc): ||A||_W = ||D^½ A D^+½||_2 on the
  // support of the weights (D^+½: 1/√w where w > 0, 0 where w = 0, so the vectors are those
  // the power method keeps, x = 0 where w = 0, and unbounded is never reported, as there), so
  // the modulus is the largest singular value of C = γ D^½ B G⁺BᵀD P̄_π D^+½, with
  // Cᵀ = γ D^+½ P̄_πᵀ D B G⁺Bᵀ D^½ (G⁺ symmetric): per product one chain product, one B and
  // one Bᵀ (its all-reduce of n numbers), as a power-method iteration has per half. Started
  // from D^½ x, x the power method's start vector (*start, overwritten).
  Status SlepcModulus(Eigen::VectorXd* start, VerifyResult* r);
  // Split results: the four arrays from the layout into the contract's rows lo_..hi_ - 1 (what
  // leaves the engine is in the contract's order; the last phase's end), the finiteness check over every rank (as CheckVerifyResultFinite checks the
  // j-sized arrays, naming the global index; RunVerify then checks each rank's own rows and
  // the replicated rest alike), the report's ranges, and the writer's gather.
  Status FinishSplit(VerifyResult* r);
  // visit(i, s, a_1, group) for this rank's rows in the layout's order: local row i = p - lo_
  // of p = s + n a_1 + n m g, group = g - group_first_.
  template <typename Visit>
  void ForEachLocalRow(Visit&& visit) const {
    if (jl_ == 0) return;
    const int n = n_, m = m_;
    int s = static_cast<int>(lo_ % n), a1 = static_cast<int>((lo_ / n) % m);
    std::int64_t group = 0;
    for (std::int64_t i = 0; i < jl_; ++i) {
      visit(i, s, a1, group);
      if (++s == n) {
        s = 0;
        if (++a1 == m) {
          a1 = 0;
          ++group;
        }
      }
    }
  }
  // block_base_[group m + a'] = where the n successor entries (s', g, a') of the group's rows
  // lie for this product: in the local rows of `local` or in the ghost array.
  void SetBlockBases(double* local, double* ghost) const {
    for (std::size_t k = 0; k < block_at_.size(); ++k) {
      const std::int64_t at = block_at_[k];
      block_base_[k] = at < 0 ? local + (-at - 1) : ghost + at;
    }
  }
  // --petsc-operators assembled: this rank's rows of P̄_π and of B as MPIAIJ matrices in the
  // layout's order, built once from the same numbers the shell passes read. Row p = (s, a_1, g)
  // of P̄_π holds P_{a_1}(s, s') π̄(p, a') at the column s' + n g + a' j/m for every stored s'
  // and every a' (zeros of π̄ included, so the structure is |supp P_{a_1}(s, ·)| m entries
  // whatever the policy); its diagonal part (PETSc's, the columns [lo_, hi_)) is the a' whose
  // block this rank holds whole (block_at_ < 0). Row p of B is e_s P_{a_1} M_g
  // (ForEachLocalBelief), all n entries, over PETSc's default split of n columns. Both are
  // preallocated exactly and checked to be (no allocation while inserting, every entry used).
  Status AssembleOperators();
  void DestroyAssembled() {
    MatDestroy(&chain_mat_);
    MatDestroy(&belief_mat_);
    VecDestroy(&belief_in_);
    VecDestroy(&belief_out_);
  }
  // The first failed product with the assembled B (the Belief passes return numbers, not codes).
  Status AssembledStatus() const {
    if (assembled_error_ == 0) return Status::Ok();
    return Status::NumericalError(fmt::format("--petsc-operators assembled: a product with B failed (PETSc error {})",
                                              static_cast<int>(assembled_error_)));
  }
  // y = B x (x replicated, n entries; y this rank's rows) and y = Bᵀx (x this rank's rows; y
  // replicated: the n-vector's parts all-gathered) with the assembled B; a PETSc error is kept
  // in assembled_error_ (and the product skipped from then on).
  void AssembledBelief(const Eigen::Ref<const Eigen::VectorXd>& x, Eigen::VectorXd* y) const;
  void AssembledBeliefTranspose(const Eigen::VectorXd& x, Eigen::VectorXd* y) const;
  // y = P̄_π x (both distributed over the augmented states): row p = (s, a_1, g) reads
  // x(s' + n g + a' j/m) for each s' with P_{a_1}(s, s') > 0 and every a'.
  PetscErrorCode Chain(Vec x, Vec y) const;
  // y = P̄_πᵀ x: contributions added into y's local rows and the ghost array, the ghost array
  // scattered back in reverse (ADD_VALUES).
  PetscErrorCode ChainTranspose(Vec x, Vec y) const;
  // out(i, a) = (P̄_a v)(i) for this rank's rows, every action at once.
  PetscErrorCode AllActionTransitions(Eigen::VectorXd& v, RowMatrix* out) const;
  // visit(g, level) for each local group g = p div n m in order (the group's digits a_2..a_d:
  // a_k = (g div m^(k-2)) mod m), with level = P_{a_2} .. P_{a_top} X (X when top < 2). The
  // partial products P_{a_l} .. P_{a_top} X are kept per level, a_top first, and recomputed
  // from the first digit that changes: O(n b k) per group, amortized, and top - 1 blocks of
  // n x k numbers (the suffix levels of the belief trees, along one path).
  template <typename Visit>
  void ForEachGroupProduct(const Eigen::MatrixXd& x, int top, Visit&& visit) const {
    if (jl_ == 0) return;
    const int m = m_, levels = std::max(0, top - 1);
    const std::int64_t group = static_cast<std::int64_t>(n_) * m;
    std::vector<Eigen::MatrixXd> level(levels + 1);
    std::vector<int> digit(levels + 1, -1);
    std::vector<std::int64_t> power(levels + 1, 1);  // level l holds digit a_{top + 1 - l}
    for (int l = levels - 1; l >= 1; --l) power[l] = power[l + 1] * m;
    level[0] = x;
    for (std::int64_t g = lo_ / group; g <= (hi_ - 1) / group; ++g) {
      int from = levels + 1;
      for (int l = 1; l <= levels; ++l)
        if (digit[l] != static_cast<int>((g / power[l]) % m)) {
          from = l;
          break;
        }
      for (int l = from; l <= levels; ++l) {
        digit[l] = static_cast<int>((g / power[l]) % m);
        level[l].noalias() = mdp_.P(digit[l]) * level[l - 1];
      }
      visit(g, level[levels]);
    }
  }
  // visit(first, rows, offset, count) for this rank's rows in blocks of at most n: rows
  // offset.. of `rows` are the rows first.. (layout indices) of e_s P_{a_1} .. P_{a_top}
  // (e_s when top = 0): P_{a_1} M for each group's product M = P_{a_2}..P_{a_top}.
  template <typename Visit>
  void ForEachLocalBelief(int top, Visit&& visit) const {
    const int n = n_, m = m_;
    const std::int64_t group = static_cast<std::int64_t>(n) * m;
    const Eigen::MatrixXd identity = Eigen::MatrixXd::Identity(n, n);
    RowMatrix rows(n, n);
    ForEachGroupProduct(identity, top, [&](std::int64_t g, const Eigen::MatrixXd& product) {
      for (int a1 = 0; a1 < m; ++a1) {
        const std::int64_t start = g * group + static_cast<std::int64_t>(a1) * n;
        const std::int64_t first = std::max(start, lo_), last = std::min(start + n, hi_);
        if (first >= last) continue;
        if (top >= 1) rows.noalias() = mdp_.P(a1) * product;
        else rows = identity;
        visit(first, rows, static_cast<int>(first - start), static_cast<int>(last - first));
      }
    });
  }
  // This rank's rows of B v and B V (k columns): row p = (s, a_1, g) is row s of P_{a_1} S_g,
  // S_g = P_{a_2} .. P_{a_d} V along the groups (ForEachGroupProduct): O(j_local b k).
  Eigen::VectorXd Belief(const Eigen::VectorXd& v) const {
    RowMatrix out;
    BeliefColumns(v, &out);
    return Eigen::Map<const Eigen::VectorXd>(out.data(), jl_);
  }
  void BeliefColumns(const Eigen::MatrixXd& v, RowMatrix* out) const;
  // Bᵀx and BᵀX over all ranks (x: this rank's rows), replicated: per group g the first
  // action reduced on its rows, T_g += P_{a_1}(s, ·)ᵀ x(p), then up the path of the group
  // products (ForEachGroupProduct's levels, transposed): a level's sum is multiplied by
  // P_{a_l}ᵀ and added one level up when its digit changes; one all-reduce of the n x k result.
  Eigen::VectorXd BeliefTranspose(const Eigen::VectorXd& x) const {
    RowMatrix columns = Eigen::Map<const RowMatrix>(x.data(), jl_, 1);
    return BeliefTransposeColumns(columns);
  }
  Eigen::MatrixXd BeliefTransposeColumns(const RowMatrix& x) const;
  Eigen::MatrixXd BeliefTransposeLocal(const RowMatrix& x) const;
  // The ranks' pieces (`width` numbers per augmented state), concatenated in rank order on
  // every rank (AllGather) or on rank 0 only (Gather; empty elsewhere).
  Status AllGather(const Eigen::VectorXd& local, int width, Eigen::VectorXd* whole) const {
    return Collect(local, width, true, whole);
  }
  Status Gather(const Eigen::Ref<const Eigen::VectorXd>& local, int width, Eigen::VectorXd* whole) const {
    return Collect(local, width, false, whole);
  }
  Status Collect(const Eigen::Ref<const Eigen::VectorXd>& local, int width, bool everywhere, Eigen::VectorXd* whole) const;


  const FiniteMdp& mdp_;
  const AugmentedSpace& space_;
  const RowMatrix& policy_;
  const VerifyOptions& options_;
  const int n_, m_;
  const std::int64_t j_;
  const double gamma_, alpha_;
  const int rank_, ranks_;
  const bool split_, policy_whole_;       // split results; the request's policy is whole (else: our rows)
  const std::int64_t policy_first_;
  const bool policy_generated_;
  const GeneratedPolicy generated_policy_;
  std::int64_t lo_ = 0, hi_ = 0, jl_ = 0;    // this rank's augmented states [lo_, hi_) of the layout
  std::int64_t clo_ = 0, chi_ = 0, cl_ = 0;  // and its rows [clo_, chi_) of the contract's order at the edges
  std::vector<int> state_class_;           // lifted classes: the closed class of each MDP state, or -1
  Vec template_ = nullptr, ghost_vec_ = nullptr;
  VecScatter scatter_ = nullptr;
  std::int64_t ghost_count_ = 0;
  std::int64_t group_first_ = 0;               // the first local group lo_ div n m
  std::vector<std::int64_t> block_at_;         // per (local group, action): -(local offset) - 1, or ghost offset
  mutable std::vector<double*> block_base_;    // block_at_ resolved for one product (SetBlockBases)
  // --petsc-operators assembled (AssembleOperators; null with shell operators): P̄_π and B, B's
  // n-vector (in) and j-vector (out), this rank's first column of B and every rank's count.
  Mat chain_mat_ = nullptr, belief_mat_ = nullptr;
  Vec belief_in_ = nullptr, belief_out_ = nullptr;
  std::int64_t nlo_ = 0;
  std::vector<int> n_counts_, n_offsets_;
  mutable PetscErrorCode assembled_error_ = 0;  // the first failed product with B (AssembledStatus)
  RowMatrix policy_copy_, q_local_;
  const RowMatrix* policy_local_ = nullptr;            // this rank's rows of π̄ (policy_copy_ or the request's)
  const Eigen::VectorXd* weights_ = nullptr;           // this rank's weights (weights_local_ or the result's)
  const Eigen::VectorXd* rho_ = nullptr;               // this rank's ρ (rho_local_ or the result's)
  Eigen::VectorXd rho_local_, weights_local_, entropy_local_, values_local_;
  std::vector<Eigen::MatrixXd> gram_a_;
};

}  // namespace bpql::petsc_engine_detail
