// The petsc engine's layout (petsc_engine.hpp, docs/distributed.md "Layout"): the maps between
// the contract's order and the layout's, each rank's range, its ghost blocks and the scatter
// that fetches them, the permutation of results at the edges and the gathers.
#include <petscksp.h>

#include <fmt/format.h>

#include <algorithm>
#include <cmath>
#include <cstdlib>
#include <limits>

#include "bpql/delay/policy.hpp"
#include "verify/petsc_engine_class.hpp"

namespace bpql::petsc_engine_detail {

namespace {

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

}  // namespace

// The rows [first, last) of PETSc's default split of `size` entries over the ranks.
void DefaultRange(std::int64_t size, int rank, int ranks, std::int64_t* first, std::int64_t* last) {
  const std::int64_t base = size / ranks, extra = size % ranks;
  *first = rank * base + std::min<std::int64_t>(rank, extra);
  *last = *first + base + (rank < extra ? 1 : 0);
}

// PermuteRows' rounds: at most this many rows per rank each.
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

PetscEngine::PetscEngine(const VerifyRequest& request)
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

PetscEngine::~PetscEngine() {
  DestroyAssembled();
  VecScatterDestroy(&scatter_);
  VecDestroy(&ghost_vec_);
  VecDestroy(&template_);
}

Status PetscEngine::Prepare(VerifyResult*) {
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

Status PetscEngine::FinishSplit(VerifyResult* r) {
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

Status PetscEngine::Collect(const Eigen::Ref<const Eigen::VectorXd>& local, int width, bool everywhere, Eigen::VectorXd* whole) const {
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

}  // namespace bpql::petsc_engine_detail

namespace bpql {

using petsc_engine_detail::DefaultRange;
using petsc_engine_detail::ForEachNeededBlock;
using petsc_engine_detail::ReverseDigits;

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

}  // namespace bpql
