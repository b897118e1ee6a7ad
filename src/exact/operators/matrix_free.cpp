#include "bpql/operators/matrix_free.hpp"

#include <algorithm>

#include "bpql/support/parallel.hpp"
#include "support/parallel_ranges.hpp"

namespace bpql {

AugmentedOperators::AugmentedOperators(const FiniteMdp& mdp, const AugmentedSpace& space, const RowMatrix& policy)
    : mdp_(mdp), space_(space), policy_(policy) {
  for (const auto& p : mdp.transitions) {
    SparseRowMatrix t = p.transpose();
    t.makeCompressed();
    transposed_.push_back(std::move(t));
  }
}

namespace {

// Windows per tile of the chain operators: the tile's slice of every state block
// (n x kChainTile x m doubles) stays in cache while all (s, a_1) pairs use it.
constexpr std::int64_t kChainTile = 512;
// Below this many augmented states a loop stays on one thread: a hand-off costs more.
constexpr std::int64_t kParallelStates = 4096;

int ThreadsFor(std::int64_t j) { return j > kParallelStates ? ParallelThreads() : 1; }

// Tiles of `lead` windows: at most kChainTile, and small enough that each thread gets about
// eight (a running thread then takes over a descheduled one's tiles), but not below 64.
// Every entry of the chain operators' output is summed in the same order whatever the
// tiling, so the tile size (and the thread count behind it) never changes a result.
std::int64_t ChainTile(std::int64_t lead, int threads) {
  if (threads <= 1) return std::min(lead, kChainTile);
  const std::int64_t share = (lead + 8 * threads - 1) / (8 * threads);
  return std::clamp<std::int64_t>(share, std::min<std::int64_t>(64, lead), kChainTile);
}

}  // namespace

std::vector<double>& AugmentedOperators::SlotBuffer(int slot, std::size_t size) const {
  if (slot_buffers_.size() <= static_cast<std::size_t>(slot)) slot_buffers_.resize(static_cast<std::size_t>(slot) + 1);
  std::vector<double>& buffer = slot_buffers_[static_cast<std::size_t>(slot)];
  if (buffer.size() < size) buffer.resize(size);
  return buffer;
}

void AugmentedOperators::PrepareSlots(int threads) const {
  if (slot_buffers_.size() < static_cast<std::size_t>(threads)) slot_buffers_.resize(static_cast<std::size_t>(threads));
}

void AugmentedOperators::ApplyChain(const Eigen::VectorXd& v, Eigen::VectorXd* out) const {
  const int n = space_.num_states(), m = space_.num_actions();
  const std::int64_t j = space_.size(), windows = space_.num_windows(), lead = windows / m;
  out->resize(j);
  const double* pi = policy_.data();
  const double* in = v.data();
  double* o = out->data();
  // Rows (s, a_1, rest) share the successor list of P_{a_1}(s, ·), and their successors
  // (s', rest * m + a) sweep the block of s' contiguously as (rest, a) runs: mix the
  // successor slices (AXPYs), then take m-term dot products with the policy rows. Tiles of
  // rest keep the successor slices in cache across all (s, a_1).
  const int threads = ThreadsFor(j);
  const std::int64_t tile_size = ChainTile(lead, threads), tiles = (lead + tile_size - 1) / tile_size;
  PrepareSlots(threads);
  ParallelFor(tiles, threads, [&](std::int64_t tile, int slot) {
    {
      const std::int64_t r0 = tile * tile_size, r1 = std::min(lead, r0 + tile_size);
      const std::int64_t len = (r1 - r0) * m;
      double* mix = SlotBuffer(slot, static_cast<std::size_t>(tile_size * m)).data();
      for (int s = 0; s < n; ++s)
        for (int a1 = 0; a1 < m; ++a1) {
          std::fill(mix, mix + len, 0.0);
          for (SparseRowMatrix::InnerIterator it(mdp_.P(a1), s); it; ++it) {
            const double prob = it.value();
            const double* target = in + it.col() * windows + r0 * m;
#pragma omp simd
            for (std::int64_t f = 0; f < len; ++f) mix[f] += prob * target[f];
          }
          const std::int64_t first = s * windows + a1 * lead + r0;
          const double* prow = pi + first * m;
          double* orow = o + first;
          for (std::int64_t r = 0; r < r1 - r0; ++r) {
            double dot = 0.0;
            for (int a = 0; a < m; ++a) dot += prow[r * m + a] * mix[r * m + a];
            orow[r] = dot;
          }
        }
    }
  });
}

void AugmentedOperators::ApplyAllActionTransitions(const Eigen::VectorXd& v, RowMatrix* out) const {
  const int n = space_.num_states(), m = space_.num_actions();
  const std::int64_t j = space_.size(), windows = space_.num_windows(), lead = windows / m;
  out->resize(j, m);
  const double* in = v.data();
  double* o = out->data();
  // As ApplyChain without the policy: (P̄_a v)(s, a_1, rest) = sum_s' P_{a_1}(s, s') v(s', rest m + a)
  // is entry (rest, a) of the mixed successor slices, and row-major j x m is that layout.
  const int threads = ThreadsFor(j);
  const std::int64_t tile_size = ChainTile(lead, threads), tiles = (lead + tile_size - 1) / tile_size;
  ParallelFor(tiles, threads, [&](std::int64_t tile, int) {
    const std::int64_t r0 = tile * tile_size, r1 = std::min(lead, r0 + tile_size);
    const std::int64_t len = (r1 - r0) * m;
    for (int s = 0; s < n; ++s)
      for (int a1 = 0; a1 < m; ++a1) {
        double* mix = o + (s * windows + a1 * lead + r0) * m;
        std::fill(mix, mix + len, 0.0);
        for (SparseRowMatrix::InnerIterator it(mdp_.P(a1), s); it; ++it) {
          const double prob = it.value();
          const double* target = in + it.col() * windows + r0 * m;
#pragma omp simd
          for (std::int64_t f = 0; f < len; ++f) mix[f] += prob * target[f];
        }
      }
  });
}

void AugmentedOperators::ApplyChainTranspose(const Eigen::VectorXd& x, Eigen::VectorXd* out) const {
  const int n = space_.num_states(), m = space_.num_actions();
  const std::int64_t j = space_.size(), windows = space_.num_windows(), lead = windows / m;
  out->resize(j);
  const double* pi = policy_.data();
  const double* in = x.data();
  double* o = out->data();
  // Source (s, a_1, rest) sends x π̄(a|·) to (s', rest * m + a): for fixed (s, a_1) the
  // flows of a tile of rest form one contiguous run, landing contiguously in the block of
  // s'. Per tile, the flows of all (s, a_1) are formed once (in cache) and then summed
  // into each target block.
  const int threads = ThreadsFor(j);
  const std::int64_t tile_size = ChainTile(lead, threads), tiles = (lead + tile_size - 1) / tile_size;
  PrepareSlots(threads);
  ParallelFor(tiles, threads, [&](std::int64_t tile, int slot) {
    {
      // n m² tile doubles (1.8 MB for n = 50, m = 3, a full tile): kept per slot across calls,
      // since a fresh buffer of this size is mapped anew by glibc and costs ~450 page faults.
      double* const flows = SlotBuffer(slot, static_cast<std::size_t>(n) * m * tile_size * m).data();
      const std::int64_t r0 = tile * tile_size, r1 = std::min(lead, r0 + tile_size);
      const std::int64_t len = (r1 - r0) * m;
      for (int s = 0; s < n; ++s)
        for (int a1 = 0; a1 < m; ++a1) {
          const std::int64_t first = s * windows + a1 * lead + r0;
          double* f = flows + (s * m + a1) * tile_size * m;
          for (std::int64_t r = 0; r < r1 - r0; ++r)
            for (int a = 0; a < m; ++a) f[r * m + a] = in[first + r] * pi[(first + r) * m + a];
        }
      for (int s2 = 0; s2 < n; ++s2) {
        double* oblock = o + s2 * windows + r0 * m;
        std::fill(oblock, oblock + len, 0.0);
        for (int a1 = 0; a1 < m; ++a1)
          for (SparseRowMatrix::InnerIterator it(transposed_[a1], s2); it; ++it) {
            const double prob = it.value();
            const double* f = flows + (it.col() * m + a1) * tile_size * m;
#pragma omp simd
            for (std::int64_t k = 0; k < len; ++k) oblock[k] += prob * f[k];
          }
      }
    }
  });
}

int MaxThreads() { return ParallelThreads(); }

void ForEachBeliefBlock(const FiniteMdp& mdp, const AugmentedSpace& space, const BeliefBlockVisitor& visit,
                        int* parts_out) {
  const int n = space.num_states(), d = space.delay(), m = space.num_actions();
  const std::int64_t windows = space.num_windows();
  constexpr int kBlock = 256;
  const int team = ParallelThreads();
  // Parts of whole observed states, fixed by the thread count alone: an accumulator per part
  // makes the sums' order independent of which thread ran what (per-thread accumulators fed by
  // a running thread taking the next state gave other bits on every run).
  const int parts = std::max(1, std::min(team, n));
  if (parts_out) *parts_out = parts;
  std::vector<SparseRowMatrix> transposed;
  for (const auto& p : mdp.transitions) transposed.emplace_back(p.transpose());
  // Per slot: a block of rows, the prefix products, the action digits.
  struct Scratch {
    RowMatrix block;
    std::vector<Eigen::VectorXd> level;
    std::vector<int> digits;
  };
  std::vector<Scratch> scratch(static_cast<std::size_t>(team));
  for (Scratch& sc : scratch) {
    sc.block.resize(kBlock, n);
    sc.level.assign(static_cast<std::size_t>(d + 1), Eigen::VectorXd::Zero(n));
    sc.digits.assign(static_cast<std::size_t>(d), 0);
  }
  // One observed state's rows (windows of them), into the scratch of thread `tid`, for `part`.
  // Not inlined into the loop over a part's states: inlined, GCC compiled the inner products
  // ~25% slower (belief stream at d = 10, n = 30: 0.69 s against 0.48 s on one thread).
  const auto one_state = [&](int s, int tid, int part) __attribute__((noinline)) {
    RowMatrix& block = scratch[static_cast<std::size_t>(tid)].block;
    std::vector<Eigen::VectorXd>& level = scratch[static_cast<std::size_t>(tid)].level;
    std::vector<int>& digits = scratch[static_cast<std::size_t>(tid)].digits;
    // level[k] = e_s P_{a_1} ... P_{a_k}, recomputed from the most significant changed digit.
    std::fill(digits.begin(), digits.end(), 0);
    level[0].setZero();
    level[0][s] = 1.0;
    int first_changed = 0, filled = 0;
    std::int64_t first = space.Index(s, 0);
    for (std::int64_t w = 0; w < windows; ++w) {
      for (int k = first_changed; k < d; ++k) {
        // Gather form, next[s'] = sum_x prev[x] P_a(x, s') over the rows of P_aᵀ: each entry
        // written once, no scatter.
        const SparseRowMatrix& pt = transposed[digits[k]];
        const double* prev = level[k].data();
        double* nxt = k + 1 == d ? block.row(filled).data() : level[k + 1].data();
        for (int s2 = 0; s2 < n; ++s2) {
          double acc = 0.0;
          for (SparseRowMatrix::InnerIterator it(pt, s2); it; ++it) acc += prev[it.col()] * it.value();
          nxt[s2] = acc;
        }
      }
      if (d == 0) block.row(filled) = level[0].transpose();
      if (++filled == kBlock) {
        visit(part, first, block, filled);
        first += filled;
        filled = 0;
      }
      int k = d - 1;
      while (k >= 0 && ++digits[k] == m) digits[k--] = 0;
      first_changed = k < 0 ? 0 : k;
    }
    if (filled > 0) visit(part, first, block, filled);
  };
  // One chunk per part, its observed states in order; a running thread takes the next part.
  ParallelFor(parts, team, [&](std::int64_t part, int tid) {
    const int s_first = static_cast<int>(n * part / parts), s_last = static_cast<int>(n * (part + 1) / parts);
    for (int s = s_first; s < s_last; ++s) one_state(s, tid, static_cast<int>(part));
  });
}

Eigen::MatrixXd AugmentedOperators::BeliefGram(const Eigen::VectorXd& weights) const {
  const int n = space_.num_states();
  std::vector<Eigen::MatrixXd> partial(static_cast<std::size_t>(ParallelThreads()), Eigen::MatrixXd::Zero(n, n));
  ForEachBeliefBlock(mdp_, space_, [&](int part, std::int64_t first, const RowMatrix& rows, int count) {
    const auto b = rows.topRows(count);
    partial[part].noalias() += b.transpose() * weights.segment(first, count).asDiagonal() * b;
  });
  Eigen::MatrixXd gram = Eigen::MatrixXd::Zero(n, n);
  for (const auto& p : partial) gram += p;
  return 0.5 * (gram + gram.transpose());
}

namespace {

// The belief trees for K columns at once. Node σ of level L holds P_{σ_1} ... P_{σ_L} v for
// the K columns, laid out [node][state][K], so one pass over each sparse row serves all K
// columns (the row iteration, not the arithmetic, is the cost). Input v(s, c) =
// v[s + c * v_stride]; output row-major j x K.
template <int K>
void BeliefTree(const FiniteMdp& mdp, const AugmentedSpace& space, const double* v, Eigen::Index v_stride,
                std::vector<double>& current, std::vector<double>& next, double* out) {
  const int n = space.num_states(), m = space.num_actions(), d = space.delay();
  const std::int64_t windows = space.num_windows();
  for (int s = 0; s < n; ++s)
    for (int c = 0; c < K; ++c) current[s * K + c] = v[s + c * v_stride];
  std::int64_t count = 1;  // m^level
  for (int level = 1; level <= d; ++level) {
    ForRanges(m * count, 1, ThreadsFor(count * n), [&](std::int64_t begin, std::int64_t end) {
      for (std::int64_t node = begin; node < end; ++node) {
        const int a = static_cast<int>(node / count);
        const std::int64_t sigma = node % count;
        const SparseRowMatrix& p = mdp.P(a);
        const double* in = current.data() + sigma * n * K;
        double* o = next.data() + (a * count + sigma) * n * K;  // prepend a: most significant digit
        for (int s = 0; s < n; ++s) {
          double acc[K] = {};
          for (SparseRowMatrix::InnerIterator it(p, s); it; ++it) {
            const double* is = in + it.col() * K;
            for (int c = 0; c < K; ++c) acc[c] += it.value() * is[c];
          }
          for (int c = 0; c < K; ++c) o[s * K + c] = acc[c];
        }
      }
    });
    current.swap(next);
    count *= m;
  }
  // (B v)(s, w) = u_w(s): transpose the window-major tree into the state-major index, in
  // tiles of windows so that both sides stay in cache.
  constexpr std::int64_t kTile = 64;
  ForRanges((windows + kTile - 1) / kTile, 1, ThreadsFor(windows), [&](std::int64_t begin, std::int64_t end) {
    for (std::int64_t w0 = begin * kTile; w0 < std::min(windows, end * kTile); w0 += kTile) {
      const std::int64_t w1 = std::min(windows, w0 + kTile);
      for (int s = 0; s < n; ++s)
        for (std::int64_t w = w0; w < w1; ++w)
          for (int c = 0; c < K; ++c) out[(s * windows + w) * K + c] = current[(w * n + s) * K + c];
    }
  });
}

// Bᵀx = sum_w y_wᵀ P_{a_1} ... P_{a_d}: fold the oldest action first,
// z_rest = sum_a y_{(a, rest)}ᵀ P_a, until one row vector per column is left.
// Input row-major j x K; output out(s, c) = out[s + c * n].
template <int K>
void BeliefTransposeTree(const std::vector<SparseRowMatrix>& transposed, const AugmentedSpace& space,
                         const double* x, std::vector<double>& current, std::vector<double>& next, double* out) {
  const int n = space.num_states(), m = space.num_actions(), d = space.delay();
  const std::int64_t windows = space.num_windows();
  constexpr std::int64_t kTile = 64;
  ForRanges((windows + kTile - 1) / kTile, 1, ThreadsFor(windows), [&](std::int64_t begin, std::int64_t end) {
    for (std::int64_t w0 = begin * kTile; w0 < std::min(windows, end * kTile); w0 += kTile) {
      const std::int64_t w1 = std::min(windows, w0 + kTile);
      for (int s = 0; s < n; ++s)
        for (std::int64_t w = w0; w < w1; ++w)
          for (int c = 0; c < K; ++c) current[(w * n + s) * K + c] = x[(s * windows + w) * K + c];
    }
  });
  std::int64_t count = windows;
  for (int level = d; level >= 1; --level) {
    const std::int64_t rest_count = count / m;
    ForRanges(rest_count, 1, ThreadsFor(rest_count * n), [&](std::int64_t begin, std::int64_t end) {
    for (std::int64_t rest = begin; rest < end; ++rest) {
      double* o = next.data() + rest * n * K;
      for (int s2 = 0; s2 < n; ++s2) {
        double acc[K] = {};
        for (int a = 0; a < m; ++a) {
          const double* in = current.data() + (a * rest_count + rest) * n * K;
          // Row s' of P_aᵀ lists the s with P_a(s, s') > 0.
          for (SparseRowMatrix::InnerIterator it(transposed[a], s2); it; ++it) {
            const double* is = in + it.col() * K;
            for (int c = 0; c < K; ++c) acc[c] += is[c] * it.value();
          }
        }
        for (int c = 0; c < K; ++c) o[s2 * K + c] = acc[c];
      }
    }
    });
    current.swap(next);
    count = rest_count;
  }
  for (int s = 0; s < n; ++s)
    for (int c = 0; c < K; ++c) out[s + c * n] = current[s * K + c];
}

}  // namespace

void AugmentedOperators::EnsureTreeBuffers(std::size_t size) const {
  // Buffers grow once and are reused: allocating j*k doubles per call costs page faults.
  if (tree_a_.size() < size) tree_a_.resize(size);
  if (tree_b_.size() < size) tree_b_.resize(size);
}

void AugmentedOperators::ApplyBelief(const Eigen::VectorXd& v, Eigen::VectorXd* out) const {
  out->resize(space_.size());
  EnsureTreeBuffers(static_cast<std::size_t>(space_.size()));
  BeliefTree<1>(mdp_, space_, v.data(), v.size(), tree_a_, tree_b_, out->data());
}

void AugmentedOperators::ApplyBeliefTranspose(const Eigen::VectorXd& x, Eigen::VectorXd* out) const {
  out->resize(space_.num_states());
  EnsureTreeBuffers(static_cast<std::size_t>(space_.size()));
  BeliefTransposeTree<1>(transposed_, space_, x.data(), tree_a_, tree_b_, out->data());
}

void AugmentedOperators::ApplyBelief(const Eigen::MatrixXd& v, RowMatrix* out) const {
  const Eigen::Index k = v.cols();
  out->resize(space_.size(), k);
  EnsureTreeBuffers(static_cast<std::size_t>(space_.size() * k));
  const Eigen::Index stride = v.rows();
  switch (k) {
    case 1: BeliefTree<1>(mdp_, space_, v.data(), stride, tree_a_, tree_b_, out->data()); return;
    case 2: BeliefTree<2>(mdp_, space_, v.data(), stride, tree_a_, tree_b_, out->data()); return;
    case 3: BeliefTree<3>(mdp_, space_, v.data(), stride, tree_a_, tree_b_, out->data()); return;
    case 4: BeliefTree<4>(mdp_, space_, v.data(), stride, tree_a_, tree_b_, out->data()); return;
    default: break;
  }
  Eigen::VectorXd column;
  for (Eigen::Index c = 0; c < k; ++c) {
    ApplyBelief(Eigen::VectorXd(v.col(c)), &column);
    out->col(c) = column;
  }
}

void AugmentedOperators::ApplyBeliefTranspose(const RowMatrix& x, Eigen::MatrixXd* out) const {
  const Eigen::Index k = x.cols();
  out->resize(space_.num_states(), k);
  EnsureTreeBuffers(static_cast<std::size_t>(space_.size() * k));
  switch (k) {
    case 1: BeliefTransposeTree<1>(transposed_, space_, x.data(), tree_a_, tree_b_, out->data()); return;
    case 2: BeliefTransposeTree<2>(transposed_, space_, x.data(), tree_a_, tree_b_, out->data()); return;
    case 3: BeliefTransposeTree<3>(transposed_, space_, x.data(), tree_a_, tree_b_, out->data()); return;
    case 4: BeliefTransposeTree<4>(transposed_, space_, x.data(), tree_a_, tree_b_, out->data()); return;
    default: break;
  }
  Eigen::VectorXd column, result;
  for (Eigen::Index c = 0; c < k; ++c) {
    column = x.col(c);
    ApplyBeliefTranspose(column, &result);
    out->col(c) = result;
  }
}

void AugmentedOperators::ApplyActionTransition(int action, const Eigen::VectorXd& v, Eigen::VectorXd* out) const {
  const int n = space_.num_states(), m = space_.num_actions();
  const std::int64_t j = space_.size(), windows = space_.num_windows(), lead = windows / m;
  out->resize(j);
  const double* in = v.data();
  double* o = out->data();
  ForRanges(std::int64_t{n} * m, 1, ThreadsFor(j), [&](std::int64_t begin, std::int64_t end) {
    for (std::int64_t pair = begin; pair < end; ++pair) {
      const int s = static_cast<int>(pair / m), a1 = static_cast<int>(pair % m);
      double* orow = o + s * windows + a1 * lead;
      std::fill(orow, orow + lead, 0.0);
      for (SparseRowMatrix::InnerIterator it(mdp_.P(a1), s); it; ++it) {
        const double prob = it.value();
        const double* target = in + it.col() * windows + action;
        for (std::int64_t rest = 0; rest < lead; ++rest) orow[rest] += prob * target[rest * m];
      }
    }
  });
}

}  // namespace bpql
