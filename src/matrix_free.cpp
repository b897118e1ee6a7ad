#include "bpql/matrix_free.hpp"

#include <omp.h>

#include <algorithm>

namespace bpql {

AugmentedOperators::AugmentedOperators(const FiniteMdp& mdp, const AugmentedSpace& space, const RowMatrix& policy)
    : mdp_(mdp), space_(space), policy_(policy) {
  for (const auto& p : mdp.transitions) {
    SparseRowMatrix t = p.transpose();
    t.makeCompressed();
    transposed_.push_back(std::move(t));
  }
  tree_a_.resize(space.size());
  tree_b_.resize(space.size());
}

void AugmentedOperators::ApplyBelief(const Eigen::VectorXd& v, Eigen::VectorXd* out) const {
  const int n = space_.num_states(), m = space_.num_actions(), d = space_.delay();
  const std::int64_t windows = space_.num_windows();
  // Level L holds u_σ = P_{σ_1} ... P_{σ_L} v for every suffix σ of length L, stored σ-major
  // (σ in base m, first action most significant), n entries each.
  double* current = tree_a_.data();
  double* next = tree_b_.data();
  std::copy(v.data(), v.data() + n, current);
  std::int64_t count = 1;  // m^L
  for (int level = 1; level <= d; ++level) {
#pragma omp parallel for collapse(2) schedule(static)
    for (int a = 0; a < m; ++a)
      for (std::int64_t sigma = 0; sigma < count; ++sigma) {
        const SparseRowMatrix& p = mdp_.P(a);
        const double* in = current + sigma * n;
        double* o = next + (a * count + sigma) * n;  // prepend a: most significant digit
        for (int s = 0; s < n; ++s) {
          double acc = 0.0;
          for (SparseRowMatrix::InnerIterator it(p, s); it; ++it) acc += it.value() * in[it.col()];
          o[s] = acc;
        }
      }
    std::swap(current, next);
    count *= m;
  }
  out->resize(space_.size());
  double* o = out->data();
  // (B v)(s, w) = u_w(s): transpose the window-major tree into the state-major index.
#pragma omp parallel for schedule(static)
  for (int s = 0; s < n; ++s)
    for (std::int64_t w = 0; w < windows; ++w) o[s * windows + w] = current[w * n + s];
}

void AugmentedOperators::ApplyBeliefTranspose(const Eigen::VectorXd& x, Eigen::VectorXd* out) const {
  const int n = space_.num_states(), m = space_.num_actions(), d = space_.delay();
  const std::int64_t windows = space_.num_windows();
  double* current = tree_a_.data();
  double* next = tree_b_.data();
  // Window-major copy y_w(s) = x(s, w).
#pragma omp parallel for schedule(static)
  for (std::int64_t w = 0; w < windows; ++w)
    for (int s = 0; s < n; ++s) current[w * n + s] = x[s * windows + w];
  // Bᵀx = sum_w y_wᵀ P_{a_1} ... P_{a_d}: fold the oldest action first,
  // z_rest = sum_{a} y_{(a, rest)}ᵀ P_a, until one row vector is left.
  std::int64_t count = windows;
  for (int level = d; level >= 1; --level) {
    const std::int64_t rest_count = count / m;
#pragma omp parallel for schedule(static)
    for (std::int64_t rest = 0; rest < rest_count; ++rest) {
      double* o = next + rest * n;
      std::fill(o, o + n, 0.0);
      for (int a = 0; a < m; ++a) {
        const double* in = current + (a * rest_count + rest) * n;
        const SparseRowMatrix& pt = transposed_[a];  // row s' of P_aᵀ lists the s with P_a(s, s') > 0
        for (int s2 = 0; s2 < n; ++s2) {
          double acc = 0.0;
          for (SparseRowMatrix::InnerIterator it(pt, s2); it; ++it) acc += in[it.col()] * it.value();
          o[s2] += acc;
        }
      }
    }
    std::swap(current, next);
    count = rest_count;
  }
  out->resize(n);
  std::copy(current, current + n, out->data());
}

void AugmentedOperators::ApplyChain(const Eigen::VectorXd& v, Eigen::VectorXd* out) const {
  const int m = space_.num_actions();
  const std::int64_t j = space_.size(), windows = space_.num_windows(), lead = windows / m;
  out->resize(j);
  const double* pi = policy_.data();
  const double* in = v.data();
  double* o = out->data();
#pragma omp parallel for schedule(static)
  for (std::int64_t i = 0; i < j; ++i) {
    const int s = static_cast<int>(i / windows);
    const std::int64_t w = i % windows;
    const SparseRowMatrix& p = mdp_.P(static_cast<int>(w / lead));
    const std::int64_t base = (w % lead) * m;  // successors (s', base + a) for a = 0..m-1 are contiguous
    const double* row_pi = pi + i * m;
    double acc = 0.0;
    for (SparseRowMatrix::InnerIterator it(p, s); it; ++it) {
      const double* target = in + it.col() * windows + base;
      double dot = 0.0;
      for (int a = 0; a < m; ++a) dot += row_pi[a] * target[a];
      acc += it.value() * dot;
    }
    o[i] = acc;
  }
}

void AugmentedOperators::ApplyChainTranspose(const Eigen::VectorXd& x, Eigen::VectorXd* out) const {
  const int m = space_.num_actions();
  const std::int64_t j = space_.size(), windows = space_.num_windows(), lead = windows / m;
  out->resize(j);
  const double* pi = policy_.data();
  const double* in = x.data();
  double* o = out->data();
  // Gather: target (s', rest * m + a) is reached from (s, a_1 * lead + rest) under action a,
  // with probability π̄(a | source) P_{a_1}(s, s').
#pragma omp parallel for schedule(static)
  for (std::int64_t t = 0; t < j; ++t) {
    const int s2 = static_cast<int>(t / windows);
    const std::int64_t w2 = t % windows;
    const int a = static_cast<int>(w2 % m);
    const std::int64_t rest = w2 / m;
    double acc = 0.0;
    for (int a1 = 0; a1 < m; ++a1) {
      const std::int64_t source_window = a1 * lead + rest;
      for (SparseRowMatrix::InnerIterator it(transposed_[a1], s2); it; ++it) {
        const std::int64_t source = it.col() * windows + source_window;
        acc += in[source] * pi[source * m + a] * it.value();
      }
    }
    o[t] = acc;
  }
}

Eigen::MatrixXd AugmentedOperators::BeliefGram(const Eigen::VectorXd& weights) const {
  const int n = space_.num_states(), d = space_.delay(), m = space_.num_actions();
  const std::int64_t windows = space_.num_windows();
  constexpr int kBlock = 256;
  const int threads = omp_get_max_threads();
  std::vector<Eigen::MatrixXd> partial(threads, Eigen::MatrixXd::Zero(n, n));
#pragma omp parallel
  {
    const int tid = omp_get_thread_num();
    RowMatrix block(kBlock, n);
    Eigen::VectorXd block_weights(kBlock);
    std::vector<Eigen::VectorXd> level(d + 1, Eigen::VectorXd::Zero(n));
    std::vector<int> digits(d, 0);
#pragma omp for schedule(dynamic)
    for (int s = 0; s < n; ++s) {
      // Depth-first over windows: level[k] = e_s P_{a_1} ... P_{a_k}, recomputed from the
      // most significant changed digit only.
      std::fill(digits.begin(), digits.end(), 0);
      level[0].setZero();
      level[0][s] = 1.0;
      int first_changed = 0, filled = 0;
      for (std::int64_t w = 0; w < windows; ++w) {
        for (int k = first_changed; k < d; ++k) {
          const SparseRowMatrix& p = mdp_.P(digits[k]);
          Eigen::VectorXd& nxt = level[k + 1];
          nxt.setZero();
          for (int x = 0; x < n; ++x) {
            const double px = level[k][x];
            if (px == 0.0) continue;
            for (SparseRowMatrix::InnerIterator it(p, x); it; ++it) nxt[it.col()] += px * it.value();
          }
        }
        block.row(filled) = level[d].transpose();
        block_weights[filled] = weights[s * windows + w];
        if (++filled == kBlock) {
          partial[tid].noalias() += block.transpose() * block_weights.asDiagonal() * block;
          filled = 0;
        }
        int k = d - 1;
        while (k >= 0 && ++digits[k] == m) digits[k--] = 0;
        first_changed = k < 0 ? 0 : k;
      }
      if (filled > 0)
        partial[tid].noalias() += block.topRows(filled).transpose() * block_weights.head(filled).asDiagonal() *
                                  block.topRows(filled);
    }
  }
  Eigen::MatrixXd gram = Eigen::MatrixXd::Zero(n, n);
  for (const auto& p : partial) gram += p;
  return 0.5 * (gram + gram.transpose());
}

}  // namespace bpql
