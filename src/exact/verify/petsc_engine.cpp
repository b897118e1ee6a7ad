// The petsc engine of `bpql verify` (docs/distributed.md): the matrix-free engine's algorithm
// with the augmented states split across MPI ranks.
//
//  * Layout: the augmented states in the layout order (PetscLayoutIndex: digits a_d, ..., a_1,
//    s, the newest action most significant, s fastest) split into contiguous ranges of whole
//    groups of n m (PetscLayoutRange; the contract's order at the edges keeps PETSc's default
//    split, PetscOwnedRange); the
//    MDP, the n x n matrices and the n-vectors are replicated. Each rank builds only its own
//    rows: belief rows, P_{a_1} M per group g = p div n m (its digits a_2..a_d) with the
//    group products M = P_{a_2}..P_{a_d} kept along one path of the tree (ForEachGroupProduct),
//    its rows of R̄, H, R̄soft, V̄, Q̄.
//  * P̄_π and P̄_πᵀ are one MATSHELL (MatMult, MatMultTranspose). Row (s, a_1, g) of P̄_π reads
//    the entries s' + n g + a' j/m (each s' with P_{a_1}(s, s') > 0, every a'): for a range of
//    the layout, m ranges of about 1/m its length, partly local. The n-blocks not held whole
//    come in one VecScatter into a local ghost array; the transpose adds into the local rows
//    and the ghost array and scatters the ghost array back in reverse (ADD_VALUES).
//  * The edges are in the contract's order: the policy rows the CLI builds (a contract range)
//    and the results (ρ, the weights, V̄, Q̄) are permuted by one VecScatter each (PermuteRows,
//    this rank's rows only), so the document, --petsc-out and the report see the contract's
//    rows lo..hi - 1 on each rank.
//  * B v and Bᵀx: local rows times v; Bᵀx is a local sum then one MPI_Allreduce of n (or n x k)
//    numbers. The Gram blocks G_a = BᵀD_aB reduce with one MPI_Allreduce of m n² numbers.
//  * The stationary law, V̄ and the projected beta Q are KSP solves on shell operators
//    (BiCGSTAB, BiCGSTAB, GMRES unless -ksp_type says otherwise; KSPSetFromOptions).
//  * The W-norm modulus is the matrix-free engine's power method (same start vector), or with
//    PetscModulus::kSlepc the largest singular value of C = D^½ Π_W γP̄_π D^+½ by a SLEPc SVD
//    on a shell of C and Cᵀ (SlepcModulus, petsc_slepc.cpp), from the same start vector.
//  * --petsc-operators assembled (AssembleOperators): P̄_π (j x j) and B (j x n) built once as
//    MPIAIJ matrices in the layout, exactly preallocated, and used by MatMult /
//    MatMultTranspose wherever the shell passes above are (Chain, ChainTranspose, the Belief
//    products); P̄_a for all a (Q̄, the projected beta Q) and the belief rows of the Gram blocks
//    and the sampled critic stay the shell's passes.
//  * The chain's classes: with every action probability positive (all-reduced), those of the
//    n-state union graph lifted to windows (every rank alike, O(n) memory); otherwise, given
//    the whole policy, AnalyzeAugmentedChainClasses on every rank (replicated); with the
//    policy's rows alone and a zero in them: refused.
//  * Results: split (the CLI: VerifyRequest::split_results) each rank keeps its rows of ρ, the
//    weights, V̄ and Q̄ and serves them to rank 0 while it writes the document
//    (petsc_runtime.hpp); gathered (library callers) ρ and the weights on every rank, V̄
//    and Q̄ on rank 0.
#include <petscksp.h>

#include <fmt/format.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdint>
#include <cstdlib>
#include <functional>
#include <limits>
#include <memory>
#include <vector>

#include "bpql/delay/policy.hpp"
#include "bpql/support/random.hpp"
#include "bpql/verify/petsc_runtime.hpp"
#include "support/seconds.hpp"
#include "verify/petsc_engine.hpp"
#include "verify/petsc_try.hpp"
#include "verify/petsc_slepc.hpp"

namespace bpql {

namespace {

#define BPQL_PETSC_TRY(call) BPQL_PETSC_TRY_IN("--engine petsc", call)

// The rows [first, last) of PETSc's default split of `size` entries over the ranks.
void DefaultRange(std::int64_t size, int rank, int ranks, std::int64_t* first, std::int64_t* last) {
  const std::int64_t base = size / ranks, extra = size % ranks;
  *first = rank * base + std::min<std::int64_t>(rank, extra);
  *last = *first + base + (rank < extra ? 1 : 0);
}

// The d base-m digits of x in reverse order.
std::int64_t ReverseDigits(std::int64_t x, int m, int d) {
  std::int64_t r = 0;
  for (int k = 0; k < d; ++k) {
    r = r * m + x % m;
    x /= m;
  }
  return r;
}

// visit(a', g, r, whole) for each n-block r = g + a' m^(d-1) that the rows [first, last) of the
// layout read (every local group g = p div n m, every action a'), a' outer and g inner (r
// increasing); whole: [first, last) holds the block whole.
template <typename Visit>
void ForEachNeededBlock(const AugmentedSpace& space, std::int64_t first, std::int64_t last, Visit&& visit) {
  if (last <= first) return;
  const std::int64_t n = space.num_states(), m = space.num_actions();
  const std::int64_t lead = space.num_windows() / m, group = n * m;
  const std::int64_t g_first = first / group, g_last = (last - 1) / group;
  for (int a = 0; a < m; ++a)
    for (std::int64_t g = g_first; g <= g_last; ++g) {
      const std::int64_t r = g + a * lead;
      visit(a, g, r, r * n >= first && (r + 1) * n <= last);
    }
}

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

template <typename Matrix>
void AllreduceSum(Matrix* x) {
  MPI_Allreduce(MPI_IN_PLACE, x->data(), static_cast<int>(x->size()), MPI_DOUBLE, MPI_SUM, PETSC_COMM_WORLD);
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

// Solves A x = b for the shell A of local rows `local` (global `global`) with KSP: `type`
// unless the PETSc options say otherwise, no preconditioner (shell operators), relative
// residual `tolerance`, starting from x. NotConverged with KSP's reason.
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

// One order's rows from the other's: `from` holds this rank's rows [from_first, from_last) of
// one order, `to` gets its rows [to_first, to_last) of the other (to_contract: the contract's
// order from the layout's, else the reverse; each order split over the ranks its own way).
// `width` numbers a row. VecScatters on block index sets (a row a block), collective, in rounds
// of at most kPermuteRows rows per rank, so that PETSc's indices and buffers stay bounded
// beside the two arrays.
constexpr std::int64_t kPermuteRows = std::int64_t{1} << 16;
Status PermuteRows(const AugmentedSpace& space, const double* from, std::int64_t from_first, std::int64_t from_last,
                   double* to, std::int64_t to_first, std::int64_t to_last, int width, bool to_contract) {
  const std::int64_t rows = to_last - to_first, from_rows = from_last - from_first, j = space.size();
  const std::int64_t first = to_first;
  std::int64_t rounds = (rows + kPermuteRows - 1) / kPermuteRows;
  MPI_Allreduce(MPI_IN_PLACE, &rounds, 1, MPI_INT64_T, MPI_MAX, PETSC_COMM_WORLD);
  Vec x = nullptr, y = nullptr;
  PetscErrorCode error = VecCreateMPIWithArray(PETSC_COMM_WORLD, width, static_cast<PetscInt>(from_rows * width),
                                               static_cast<PetscInt>(j * width), from, &x);
  if (error == 0)
    error = VecCreateMPIWithArray(PETSC_COMM_WORLD, width, static_cast<PetscInt>(rows * width),
                                  static_cast<PetscInt>(j * width), to, &y);
  std::vector<PetscInt> source, target;
  for (std::int64_t round = 0; round < rounds && error == 0; ++round) {
    const std::int64_t begin = std::min(rows, round * kPermuteRows), end = std::min(rows, begin + kPermuteRows);
    source.resize(static_cast<std::size_t>(end - begin));
    target.resize(static_cast<std::size_t>(end - begin));
    for (std::int64_t i = begin; i < end; ++i) {
      const std::int64_t t = first + i;
      source[i - begin] = static_cast<PetscInt>(to_contract ? PetscLayoutIndex(space, t) : PetscContractIndex(space, t));
      target[i - begin] = static_cast<PetscInt>(t);
    }
    IS ix = nullptr, iy = nullptr;
    VecScatter scatter = nullptr;
    error = ISCreateBlock(PETSC_COMM_SELF, width, static_cast<PetscInt>(end - begin), source.data(), PETSC_COPY_VALUES,
                          &ix);
    if (error == 0)
      error = ISCreateBlock(PETSC_COMM_SELF, width, static_cast<PetscInt>(end - begin), target.data(),
                            PETSC_COPY_VALUES, &iy);
    if (error == 0) error = VecScatterCreate(x, ix, y, iy, &scatter);
    ISDestroy(&ix);
    ISDestroy(&iy);
    if (error == 0) error = VecScatterBegin(scatter, x, y, INSERT_VALUES, SCATTER_FORWARD);
    if (error == 0) error = VecScatterEnd(scatter, x, y, INSERT_VALUES, SCATTER_FORWARD);
    VecScatterDestroy(&scatter);
  }
  VecDestroy(&x);
  VecDestroy(&y);
  BPQL_PETSC_TRY(error);
  return Status::Ok();
}

class PetscEngine final : public VerifyEnginePhases {
 public:
  explicit PetscEngine(const VerifyRequest& request)
      : mdp_(request.mdp()), space_(request.space()), policy_(request.policy()), options_(request.options()),
        n_(space_.num_states()), m_(space_.num_actions()), j_(space_.size()), gamma_(mdp_.discount),
        alpha_(options_.alpha), rank_(PetscRank()), ranks_(PetscRanks()), split_(request.split_results()),
        policy_whole_(request.policy_whole()), policy_first_(request.policy_first()),
        policy_generated_(request.policy_generated()), generated_policy_(request.generated_policy()) {
    PetscLayoutRange(space_, rank_, ranks_, &lo_, &hi_);
    jl_ = hi_ - lo_;
    DefaultRange(j_, rank_, ranks_, &clo_, &chi_);
    cl_ = chi_ - clo_;
  }

  ~PetscEngine() override {
    DestroyAssembled();
    VecScatterDestroy(&scatter_);
    VecDestroy(&ghost_vec_);
    VecDestroy(&template_);
  }

  // The layout, this rank's policy rows in it, the ghost blocks its rows read and the scatter
  // that fetches them.
  Status Prepare(VerifyResult*) override {
    // A library caller's refusal before any work (the CLI refuses up front).
    if (options_.petsc_modulus == PetscModulus::kSlepc && !PetscEngineHasSlepc())
      return Status::InvalidArgument(kNoSlepcMessage);
    const int n = n_, m = m_;
    BPQL_PETSC_TRY(VecCreateMPI(PETSC_COMM_WORLD, static_cast<PetscInt>(jl_), static_cast<PetscInt>(j_), &template_));
    PetscInt first = 0, last = 0;
    BPQL_PETSC_TRY(VecGetOwnershipRange(template_, &first, &last));
    if (first != lo_ || last != hi_) return Status::NumericalError("--engine petsc: unexpected ownership range");
    policy_copy_.resize(jl_, m);
    if (policy_generated_) {
      // Built here, this rank's rows in the layout: nothing j-sized on the caller's side.
      if (!generated_policy_.softmax) {
        policy_copy_.setConstant(1.0 / m);
      } else {
        const std::int64_t lo = lo_, hi = hi_;
        SoftmaxPolicyPlaced(
            space_, generated_policy_.seed, generated_policy_.temperature,
            [&](std::int64_t contract) {
              const std::int64_t p = PetscLayoutIndex(space_, contract);
              return p >= lo && p < hi ? p - lo : -1;
            },
            &policy_copy_);
      }
    } else if (policy_whole_) {
      for (std::int64_t i = 0; i < jl_; ++i) policy_copy_.row(i) = policy_.row(PetscContractIndex(space_, lo_ + i));
    } else {
      // The CLI built this rank's rows in the contract's order (VerifyRequest::SetPolicyRows):
      // the same split, permuted into the layout.
      if (policy_first_ != clo_ || policy_.rows() != cl_)
        return Status::NumericalError(fmt::format("--engine petsc: the policy rows {}..{} are not this rank's {}..{}",
                                                  policy_first_, policy_first_ + policy_.rows(), clo_, chi_));
      BPQL_RETURN_IF_ERROR(PermuteRows(space_, policy_.data(), clo_, chi_, policy_copy_.data(), lo_, hi_, m, false));
    }
    policy_local_ = &policy_copy_;
    // Each (local group, action) block: held whole here (its offset in the local rows) or a
    // ghost block (its offset in the ghost array).
    group_first_ = jl_ > 0 ? lo_ / (static_cast<std::int64_t>(n) * m) : 0;
    std::vector<PetscInt> ghost_block, ghost_at;
    std::int64_t groups = 0;
    ForEachNeededBlock(space_, lo_, hi_, [&](int, std::int64_t g, std::int64_t, bool) {
      groups = std::max(groups, g - group_first_ + 1);
    });
    block_at_.assign(static_cast<std::size_t>(groups * m), 0);
    ForEachNeededBlock(space_, lo_, hi_, [&](int a, std::int64_t g, std::int64_t r, bool whole) {
      std::int64_t& at = block_at_[(g - group_first_) * m + a];
      if (whole) {
        at = -(r * n - lo_) - 1;
        return;
      }
      at = static_cast<std::int64_t>(ghost_block.size()) * n;
      ghost_at.push_back(static_cast<PetscInt>(ghost_block.size()));
      ghost_block.push_back(static_cast<PetscInt>(r));
    });
    ghost_count_ = static_cast<std::int64_t>(ghost_block.size()) * n;
    // The ghost blocks as block index sets (one index per block of n entries, PETSc's
    // ISBLOCK) on both sides where every rank's range is made of whole blocks (decided alike
    // on every rank: PETSc's scatter must use the same unit everywhere), entries otherwise.
    const int aligned_here = lo_ % n == 0 && jl_ % n == 0 ? 1 : 0;
    int aligned = 0;
    MPI_Allreduce(&aligned_here, &aligned, 1, MPI_INT, MPI_MIN, PETSC_COMM_WORLD);
    IS from = nullptr, to = nullptr;
    PetscErrorCode made = 0;
    if (aligned == 1) {
      made = ISCreateBlock(PETSC_COMM_SELF, n, static_cast<PetscInt>(ghost_block.size()), ghost_block.data(),
                           PETSC_COPY_VALUES, &from);
      if (made == 0)
        made = ISCreateBlock(PETSC_COMM_SELF, n, static_cast<PetscInt>(ghost_at.size()), ghost_at.data(),
                             PETSC_COPY_VALUES, &to);
    } else {
      std::vector<PetscInt> entries;
      entries.reserve(static_cast<std::size_t>(ghost_count_));
      for (const PetscInt block : ghost_block)
        for (int s = 0; s < n; ++s) entries.push_back(block * n + s);
      made = ISCreateGeneral(PETSC_COMM_SELF, static_cast<PetscInt>(ghost_count_), entries.data(), PETSC_COPY_VALUES,
                             &from);
    }
    std::vector<PetscInt>().swap(ghost_block);
    std::vector<PetscInt>().swap(ghost_at);
    if (made != 0) {
      ISDestroy(&from);
      ISDestroy(&to);
    }
    BPQL_PETSC_TRY(made);
    PetscErrorCode error = VecCreateSeq(PETSC_COMM_SELF, static_cast<PetscInt>(ghost_count_), &ghost_vec_);
    if (error == 0) error = VecScatterCreate(template_, from, ghost_vec_, to, &scatter_);
    ISDestroy(&from);
    ISDestroy(&to);
    BPQL_PETSC_TRY(error);
    block_base_.resize(block_at_.size());
    if (std::getenv("BPQL_VERIFY_TIMING") != nullptr)
      fmt::print(stderr, "petsc rank {} of {}: {} local states, {} ghost entries ({:.4f} j)\n", rank_, ranks_, jl_,
                 ghost_count_, static_cast<double>(ghost_count_) / static_cast<double>(j_));
    if (options_.petsc_operators == PetscOperators::kAssembled) BPQL_RETURN_IF_ERROR(AssembleOperators());
    return Status::Ok();
  }

  Status StationaryLaw(VerifyResult* r) override {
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

  Status BeliefStream(VerifyResult* r) override {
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

  Status BetaValues(VerifyResult* r) override {
    const Eigen::VectorXd bt = BeliefTranspose(weights_->cwiseProduct(entropy_local_));
    BPQL_RETURN_IF_ERROR(AssembledStatus());
    return BetaValuesFromGramBlocks(mdp_, gram_a_, r->gram.inverse, bt, alpha_, gamma_, options_.iteration,
                                    &r->beta_values);
  }

  // (I - γP̄_π)V̄ = R̄soft by KSP from B V_β, then Q̄ and G⁺BᵀD V̄; V̄ and Q̄ gathered on rank 0.
  Status Evaluation(VerifyResult* r) override {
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

  // The projected beta Q: GMRES (KSP) on the nm-dimensional fixed point, each product a pass
  // over the distributed rows.
  Status BetaQProjected(VerifyResult* r) override {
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

  // The sampled critic's statistics over this rank's rows s̄_{t+1} = (s, a_1..a_d), with the
  // partial beliefs β = e_s P_{a_1}..P_{a_{d-1}} of delay d - 1 and the newest action a = a_d;
  // one all-reduce of (m + 2) n m numbers.
  Status BetaQSampled(VerifyResult* r) override {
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

  // The matrix-free engine's power method on A*A, A = Π_W γP̄_π, from the same start vector.
  Status Contraction(VerifyResult* r) override {
    const double gamma = gamma_;
    const Eigen::VectorXd& w = *weights_;
    r->contraction.gamma = gamma;
    r->contraction.spectral_radius = ProjectedSpectralRadius(r->beta_values.m, gamma);
    const auto modulus_start = std::chrono::steady_clock::now();
    Eigen::VectorXd x(jl_);
    Rng rng(12345);
    for (std::int64_t c = 0; c < j_; ++c) {  // drawn in the contract's order, as the matrix-free engine draws
      const double u = rng.Uniform(0.5, 1.5);
      const std::int64_t p = PetscLayoutIndex(space_, c);
      if (p >= lo_ && p < hi_) x[p - lo_] = u;
    }
    if (options_.petsc_modulus == PetscModulus::kSlepc) {
      BPQL_RETURN_IF_ERROR(SlepcModulus(&x, r));
      r->seconds_modulus = Seconds(modulus_start);
      return Status::Ok();
    }
    Eigen::VectorXd y(jl_), scratch(jl_), coeff;
    const auto wnorm = [&](const Eigen::VectorXd& v) { return std::sqrt(std::max(0.0, GlobalSum(v.dot(w.cwiseProduct(v))))); };
    WrappedVec xv(x.data(), jl_, j_), yv(y.data(), jl_, j_), sv(scratch.data(), jl_, j_);
    double estimate = 0.0;
    x /= wnorm(x);
    for (int k = 1; k <= options_.modulus_iterations; ++k) {
      BPQL_PETSC_TRY(Chain(xv, yv));
      scratch = w.cwiseProduct(y);
      coeff = r->gram.inverse * BeliefTranspose(scratch);
      const Eigen::VectorXd fitted = Belief(coeff);
      BPQL_RETURN_IF_ERROR(AssembledStatus());
      y = fitted;  // a copy into y's storage, which yv wraps (a move would swap it away)
      const double ax = wnorm(y);
      scratch = w.cwiseProduct(y);
      BPQL_PETSC_TRY(ChainTranspose(sv, xv));
      for (std::int64_t i = 0; i < jl_; ++i) x[i] = w[i] > 0.0 ? x[i] / w[i] : 0.0;
      const double next_estimate = gamma * ax;
      r->modulus_change = estimate > 0 ? std::abs(next_estimate - estimate) / next_estimate : 1.0;
      estimate = next_estimate;
      r->modulus_iterations = k;
      const double norm = wnorm(x);
      if (!(norm > 0.0)) break;
      x /= norm;
      if (r->modulus_change < options_.modulus_tolerance) break;
    }
    r->contraction.modulus = estimate;
    r->contraction.bounded = true;
    r->modulus_exact = false;
    r->modulus_method = "power";
    r->seconds_modulus = Seconds(modulus_start);
    return Status::Ok();
  }

  Status Residuals(VerifyResult* r) override {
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

  const char* PhaseLabel(VerifyPhase phase) const override {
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
  std::string DescribeThreads() const override {
    return fmt::format("{} MPI rank{} (PETSc), 1 thread each{}", ranks_, ranks_ == 1 ? "" : "s",
                       options_.petsc_operators == PetscOperators::kAssembled ? ", operators assembled (MPIAIJ)" : "");
  }

 private:
  // The chain's classes (see the file's comment), alike on every rank.
  Status FindClasses(StationaryResult* out) {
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
  Status SlepcModulus(Eigen::VectorXd* start, VerifyResult* r) {
    const Eigen::VectorXd& w = *weights_;
    const Eigen::MatrixXd& gram_inverse = r->gram.inverse;
    const double gamma = gamma_;
    Eigen::VectorXd root(jl_), root_inverse(jl_), u(jl_), t(jl_);
    for (std::int64_t i = 0; i < jl_; ++i) {
      root[i] = std::sqrt(std::max(0.0, w[i]));
      root_inverse[i] = w[i] > 0.0 ? 1.0 / root[i] : 0.0;
    }
    *start = start->cwiseProduct(root);
    WrappedVec uv(u.data(), jl_, j_), tv(t.data(), jl_, j_);
    const auto mult = [&](Vec z, Vec y) -> PetscErrorCode {  // y = C z
      const PetscScalar* in = nullptr;
      PetscCall(VecGetArrayRead(z, &in));
      for (std::int64_t i = 0; i < jl_; ++i) u[i] = root_inverse[i] * in[i];
      PetscCall(VecRestoreArrayRead(z, &in));
      PetscCall(Chain(uv, tv));
      t = w.cwiseProduct(t);
      const Eigen::VectorXd fitted = Belief(gram_inverse * BeliefTranspose(t));
      PetscScalar* out = nullptr;
      PetscCall(VecGetArray(y, &out));
      for (std::int64_t i = 0; i < jl_; ++i) out[i] = gamma * root[i] * fitted[i];
      PetscCall(VecRestoreArray(y, &out));
      return 0;
    };
    const auto transpose = [&](Vec y, Vec z) -> PetscErrorCode {  // z = Cᵀ y
      const PetscScalar* in = nullptr;
      PetscCall(VecGetArrayRead(y, &in));
      for (std::int64_t i = 0; i < jl_; ++i) u[i] = root[i] * in[i];
      PetscCall(VecRestoreArrayRead(y, &in));
      const Eigen::VectorXd fitted = Belief(gram_inverse * BeliefTranspose(u));
      t = w.cwiseProduct(fitted);
      PetscCall(ChainTranspose(tv, uv));
      PetscScalar* out = nullptr;
      PetscCall(VecGetArray(z, &out));
      for (std::int64_t i = 0; i < jl_; ++i) out[i] = gamma * root_inverse[i] * u[i];
      PetscCall(VecRestoreArray(z, &out));
      return 0;
    };
    SlepcSingularValue found;
    BPQL_RETURN_IF_ERROR(
        SlepcLargestSingularValue(jl_, j_, mult, transpose, start->data(), options_.slepc_tolerance, &found));
    r->contraction.modulus = found.value;
    r->contraction.bounded = true;
    r->modulus_exact = false;
    r->modulus_method = found.method;
    r->modulus_iterations = found.iterations;
    r->modulus_change = found.tolerance;
    if (rank_ == 0 && std::getenv("BPQL_VERIFY_TIMING") != nullptr)
      fmt::print(stderr, "petsc modulus: {}, {} iterations, {} products with C and C^T, tolerance {:.1e}\n",
                 found.method, found.iterations, found.products, found.tolerance);
    return Status::Ok();
  }

  // Split results: the four arrays from the layout into the contract's rows lo_..hi_ - 1 (what
  // leaves the engine is in the contract's order; the last phase's end), the finiteness check over every rank (as CheckVerifyResultFinite checks the
  // j-sized arrays, naming the global index; RunVerify then checks each rank's own rows and
  // the replicated rest alike), the report's ranges, and the writer's gather.
  Status FinishSplit(VerifyResult* r) {
    // The layout's policy rows and H are done with: freed before the permutation's copies.
    policy_local_ = nullptr;
    RowMatrix().swap(policy_copy_);
    Eigen::VectorXd().swap(entropy_local_);
    for (Eigen::VectorXd* v : {&r->stationary.distribution, &r->weights, &r->augmented.values}) {
      Eigen::VectorXd contract(cl_);
      BPQL_RETURN_IF_ERROR(PermuteRows(space_, v->data(), lo_, hi_, contract.data(), clo_, chi_, 1, true));
      v->swap(contract);
    }
    {
      RowMatrix contract(cl_, m_);
      BPQL_RETURN_IF_ERROR(
          PermuteRows(space_, r->augmented.q.data(), lo_, hi_, contract.data(), clo_, chi_, m_, true));
      r->augmented.q.swap(contract);
    }
    constexpr std::int64_t kNone = std::numeric_limits<std::int64_t>::max();
    const std::int64_t span = j_ * m_;  // key: array * span + global position
    std::int64_t first = kNone;
    double value = 0.0;
    const auto scan = [&](int array, const double* data, int width) {
      if (first != kNone) return;
      for (std::int64_t k = 0; k < cl_ * width; ++k)
        if (!std::isfinite(data[k])) {
          first = array * span + clo_ * width + k;
          value = data[k];
          return;
        }
    };
    scan(0, r->stationary.distribution.data(), 1);
    scan(1, r->weights.data(), 1);
    scan(2, r->augmented.values.data(), 1);
    scan(3, r->augmented.q.data(), m_);
    std::int64_t global = kNone;
    MPI_Allreduce(&first, &global, 1, MPI_INT64_T, MPI_MIN, PETSC_COMM_WORLD);
    if (global != kNone) {
      const double v = GlobalSum(first == global ? value : 0.0);  // the owner's entry
      static const char* const kNames[] = {"stationary", "weights", "augmented_values", "augmented_q"};
      const int array = static_cast<int>(global / span);
      const std::int64_t at = global % span;
      return Status::NonFinite(array == 3 ? fmt::format("{}[{}][{}] is {} (not finite)", kNames[3], at / m_, at % m_, v)
                                          : fmt::format("{}[{}] is {} (not finite)", kNames[array], at, v));
    }
    const double inf = std::numeric_limits<double>::infinity();
    double low[2] = {cl_ > 0 ? r->stationary.distribution.minCoeff() : inf, cl_ > 0 ? r->augmented.values.minCoeff() : inf};
    double high[2] = {cl_ > 0 ? r->stationary.distribution.maxCoeff() : -inf,
                      cl_ > 0 ? r->augmented.values.maxCoeff() : -inf};
    MPI_Allreduce(MPI_IN_PLACE, low, 2, MPI_DOUBLE, MPI_MIN, PETSC_COMM_WORLD);
    MPI_Allreduce(MPI_IN_PLACE, high, 2, MPI_DOUBLE, MPI_MAX, PETSC_COMM_WORLD);
    r->rho_min = low[0];
    r->values_min = low[1];
    r->rho_max = high[0];
    r->values_max = high[1];
    r->split_rows = &PetscSplitRows;
    return Status::Ok();
  }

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
  Status AssembleOperators() {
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
  void AssembledBelief(const Eigen::Ref<const Eigen::VectorXd>& x, Eigen::VectorXd* y) const {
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
  void AssembledBeliefTranspose(const Eigen::VectorXd& x, Eigen::VectorXd* y) const {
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

  // y = P̄_π x (both distributed over the augmented states): row p = (s, a_1, g) reads
  // x(s' + n g + a' j/m) for each s' with P_{a_1}(s, s') > 0 and every a'.
  PetscErrorCode Chain(Vec x, Vec y) const {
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

  // y = P̄_πᵀ x: contributions added into y's local rows and the ghost array, the ghost array
  // scattered back in reverse (ADD_VALUES).
  PetscErrorCode ChainTranspose(Vec x, Vec y) const {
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

  // out(i, a) = (P̄_a v)(i) for this rank's rows, every action at once.
  PetscErrorCode AllActionTransitions(Eigen::VectorXd& v, RowMatrix* out) const {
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
  void BeliefColumns(const Eigen::MatrixXd& v, RowMatrix* out) const {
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
  // Bᵀx and BᵀX over all ranks (x: this rank's rows), replicated: per group g the first
  // action reduced on its rows, T_g += P_{a_1}(s, ·)ᵀ x(p), then up the path of the group
  // products (ForEachGroupProduct's levels, transposed): a level's sum is multiplied by
  // P_{a_l}ᵀ and added one level up when its digit changes; one all-reduce of the n x k result.
  Eigen::VectorXd BeliefTranspose(const Eigen::VectorXd& x) const {
    RowMatrix columns = Eigen::Map<const RowMatrix>(x.data(), jl_, 1);
    return BeliefTransposeColumns(columns);
  }
  Eigen::MatrixXd BeliefTransposeColumns(const RowMatrix& x) const {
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
  Eigen::MatrixXd BeliefTransposeLocal(const RowMatrix& x) const {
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

  // The ranks' pieces (`width` numbers per augmented state), concatenated in rank order on
  // every rank (AllGather) or on rank 0 only (Gather; empty elsewhere).
  Status AllGather(const Eigen::VectorXd& local, int width, Eigen::VectorXd* whole) const {
    return Collect(local, width, true, whole);
  }
  Status Gather(const Eigen::Ref<const Eigen::VectorXd>& local, int width, Eigen::VectorXd* whole) const {
    return Collect(local, width, false, whole);
  }
  Status Collect(const Eigen::Ref<const Eigen::VectorXd>& local, int width, bool everywhere, Eigen::VectorXd* whole) const {
    const int items = static_cast<int>(local.size() / width);
    std::vector<int> counts(ranks_), offsets(ranks_);
    MPI_Allgather(&items, 1, MPI_INT, counts.data(), 1, MPI_INT, PETSC_COMM_WORLD);
    std::int64_t total = 0;
    for (int k = 0; k < ranks_; ++k) {
      if (total > std::numeric_limits<int>::max()) return Status::ResourceExhausted("--engine petsc: gather too large");
      offsets[k] = static_cast<int>(total);
      total += counts[k];
    }
    MPI_Datatype item;
    MPI_Type_contiguous(width, MPI_DOUBLE, &item);
    MPI_Type_commit(&item);
    if (everywhere || rank_ == 0) whole->resize(total * width);
    else whole->resize(0);
    if (everywhere)
      MPI_Allgatherv(local.data(), items, item, whole->data(), counts.data(), offsets.data(), item, PETSC_COMM_WORLD);
    else
      MPI_Gatherv(local.data(), items, item, whole->data(), counts.data(), offsets.data(), item, 0, PETSC_COMM_WORLD);
    MPI_Type_free(&item);
    return Status::Ok();
  }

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

Status TakesPositiveDelay(int delay) {
  return delay >= 1 ? Status::Ok() : Status::InvalidArgument("--engine petsc: needs --delay >= 1");
}

// Per rank, as the CLI runs the engine (split results, the policy's rows built on each rank):
// its share of the states (the largest layout range: ceil(j/(n m)/K) groups of n m) at the
// local bytes per state, its
// ghost entries (counted exactly for every rank's range, the largest taken: alike on every
// rank) and the dense work; with --petsc-operators assembled, the two matrices on top; with
// --petsc-modulus slepc, SLEPc's bases at the contraction's peak. The policy is counted once,
// in the layout, as the engine holds it (the CLI's generated policy: SetGeneratedPolicy); a
// library caller that hands the whole policy or its rows, or gathers the results, holds those
// arrays itself on top.
MemoryEstimate EstimatePetsc(int max_branching, const AugmentedSpace& space, const VerifyOptions& options) {
  const double j = static_cast<double>(space.size());
  const double m = space.num_actions(), n = space.num_states(), d = space.delay();
  const int ranks = std::max(1, PetscRanks());
  std::int64_t largest = 0, ghost_entries = 0;
  for (int rank = 0; rank < ranks; ++rank) {
    std::int64_t first = 0, last = 0;
    PetscLayoutRange(space, rank, ranks, &first, &last);
    largest = std::max(largest, last - first);
    ghost_entries = std::max(ghost_entries, PetscGhostEntries(space, first, last));
  }
  const double local = static_cast<double>(largest);
  // Local rows, at the largest of three peaks: the V̄ solve (π̄ in the layout, m; ρ, w, H,
  // R̄soft, V̄ and BiCGSTAB's seven work vectors; R̄ is built again afterwards, not held), the
  // residuals (π̄, Q̄ and two j x m work arrays; ρ, w, H, V̄ and two products) and the results'
  // permutation into the contract's order at the end (Q̄ and its permuted copy; ρ, w, V̄, the
  // two block indices per row and PETSc's buffers).
  double per_local = 8.0 * std::max({m + 12.0, 4.0 * m + 6.0, 2.0 * m + 7.0});
  // --petsc-modulus slepc: at the contraction π̄, ρ, w, H, V̄ and Q̄ are alive (2m + 4)
  // beside SLEPc's two bases of ncv + 1 columns (cross: the EPS's on CᵀC and the SVD's right
  // vectors) and ten more vectors (SLEPc's work and cross's, the start, D^½ and D^+½, the two
  // products' work, B's result and its copy).
  if (options.petsc_modulus == PetscModulus::kSlepc)
    per_local = std::max(per_local, 8.0 * (2.0 * m + 4.0 + 2.0 * (SlepcBasisColumns() + 1.0) + 10.0));
  // The ghost array (8 bytes an entry) and PETSc's scatter indices and pack buffers for it
  // (~16 bytes an entry).
  const double ghost = static_cast<double>(ghost_entries) * 24.0;
  // The belief trees' levels along one path (d n x n) and the n x n work.
  const double dense_nn = DenseWorkBytes(space, 2.0 * m) + 8.0 * n * m * (m + 2.0) + 8.0 * (d + 1.0) * n * n;
  // --petsc-operators assembled: P̄_π and B as PETSc's AIJ with 64-bit indices, alive from the
  // set-up to the last residual (so at the first two peaks; freed before the permutation):
  // 16 bytes a nonzero (the value and its column index), at most b m a row of P̄_π (b the
  // largest branching; exactly for a Garnet) and n a row of B; 64 bytes a row of each (row
  // pointers, row lengths, allocated lengths and inode sizes, in the diagonal and the
  // off-diagonal part) and 16 for B's j-vector and a column's copy; and per off-rank column
  // (at most the ghost entries, and n of B) PETSc's ghost vector, column map and scatter
  // (~32 bytes).
  double assembled = 0.0, assembled_per_row = 0.0;
  const double b = std::max(1, max_branching);
  if (options.petsc_operators == PetscOperators::kAssembled) {
    assembled_per_row = 16.0 * (b * m + n) + 2.0 * 64.0 + 16.0;
    assembled = local * assembled_per_row + 32.0 * (static_cast<double>(ghost_entries) + n);
  }
  const double total = local * per_local + ghost + dense_nn + assembled;
  MemoryEstimate e;
  e.bytes = SaturatedBytes(total);
  e.breakdown = fmt::format(
      "petsc, per rank of {}: {:.0f} of j = {} augmented states at {:.0f} bytes each, ghost entries {} ({:.4f} j) "
      "{}, dense n x n work {}",
      ranks, local, space.size(), per_local, ghost_entries, static_cast<double>(ghost_entries) / j,
      FormatBytes(SaturatedBytes(ghost)), FormatBytes(SaturatedBytes(dense_nn)));
  if (assembled > 0.0)
    e.breakdown += fmt::format(
        ", assembled operators {} (MPIAIJ: P-bar {:.0f} and B {:.0f} nonzeros at 16 bytes, {:.0f} bytes a row)",
        FormatBytes(SaturatedBytes(assembled)), local * b * m, local * n, assembled_per_row);
  return e;
}

std::unique_ptr<VerifyEnginePhases> CreatePetsc(const VerifyRequest& request) {
  return std::make_unique<PetscEngine>(request);
}

}  // namespace

std::int64_t PetscLayoutIndex(const AugmentedSpace& space, std::int64_t contract) {
  const std::int64_t windows = space.num_windows();
  return contract / windows +
         space.num_states() * ReverseDigits(contract % windows, space.num_actions(), space.delay());
}

std::int64_t PetscContractIndex(const AugmentedSpace& space, std::int64_t layout) {
  const std::int64_t n = space.num_states();
  return (layout % n) * space.num_windows() + ReverseDigits(layout / n, space.num_actions(), space.delay());
}

void PetscLayoutRange(const AugmentedSpace& space, int rank, int ranks, std::int64_t* first, std::int64_t* last) {
  const std::int64_t group = static_cast<std::int64_t>(space.num_states()) * space.num_actions();
  DefaultRange(space.size() / group, rank, ranks, first, last);
  *first *= group;
  *last *= group;
}

std::int64_t PetscGhostEntries(const AugmentedSpace& space, std::int64_t first, std::int64_t last) {
  std::int64_t blocks = 0;
  ForEachNeededBlock(space, first, last, [&](int, std::int64_t, std::int64_t, bool whole) { blocks += whole ? 0 : 1; });
  return blocks * space.num_states();
}

const VerifyEngineEntry& PetscEngineImplementation() {
  static const VerifyEngineEntry entry{VerifyEngine::kPetsc, "petsc", &TakesPositiveDelay, &EstimatePetsc,
                                       &CreatePetsc};
  return entry;
}

}  // namespace bpql
