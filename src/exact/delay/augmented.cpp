#include "bpql/delay/augmented.hpp"

#include <fmt/format.h>

#include <fstream>
#include <limits>
#include <sstream>

namespace bpql {

Status AugmentedSpace::Create(int n, int m, int d, AugmentedSpace* space) {
  if (n <= 0 || m <= 0) return Status::InvalidArgument("augmented space: sizes must be positive");
  if (d < 0) return Status::InvalidArgument(fmt::format("--delay: {} is negative", d));
  // j must fit the 32-bit indices of the sparse matrices; check in floating point first
  // so that m^d itself cannot overflow.
  const double j_estimate = static_cast<double>(n) * std::pow(static_cast<double>(m), d);
  const double index_limit = static_cast<double>(std::numeric_limits<int>::max());
  if (j_estimate > index_limit)
    return Status::ResourceExhausted(fmt::format(
        "augmented space of n*m^d = {}*{}^{} = {:.3g} states exceeds the index limit of {} states", n, m, d,
        j_estimate, std::numeric_limits<int>::max()));
  AugmentedSpace s;
  s.n_ = n;
  s.m_ = m;
  s.d_ = d;
  s.windows_ = 1;
  for (int k = 0; k < d; ++k) s.windows_ *= m;
  s.lead_ = d == 0 ? 1 : s.windows_ / m;
  *space = s;
  return Status::Ok();
}

std::vector<int> AugmentedSpace::ActionsOf(std::int64_t window) const {
  std::vector<int> actions(d_);
  for (int k = d_ - 1; k >= 0; --k) {
    actions[k] = static_cast<int>(window % m_);
    window /= m_;
  }
  return actions;
}

std::int64_t AugmentedSpace::WindowOf(const std::vector<int>& actions) const {
  std::int64_t w = 0;
  for (int a : actions) w = w * m_ + a;
  return w;
}

std::string AugmentedSpace::Describe(std::int64_t index) const {
  std::string out = fmt::format("({}", StateOf(index));
  for (int a : ActionsOf(WindowOf(index))) out += fmt::format(", {}", a);
  return out + ")";
}

RowMatrix BeliefMatrix(const FiniteMdp& mdp, const AugmentedSpace& space) {
  const int n = space.num_states(), m = space.num_actions(), d = space.delay();
  const std::int64_t windows = space.num_windows();
  RowMatrix belief(space.size(), n);
  // Depth-first over windows in index order: level[k] holds e_s P_{a_1} ... P_{a_k}; when
  // the k-th pending action changes, only levels k..d are recomputed.
  std::vector<Eigen::VectorXd> level(d + 1, Eigen::VectorXd::Zero(n));
  std::vector<int> digits(d, 0);
  for (int s = 0; s < n; ++s) {
    level[0].setZero();
    level[0][s] = 1.0;
    int first_changed = 0;
    for (std::int64_t w = 0; w < windows; ++w) {
      for (int k = first_changed; k < d; ++k) {
        const SparseRowMatrix& p = mdp.P(digits[k]);
        Eigen::VectorXd& next = level[k + 1];
        next.setZero();
        const Eigen::VectorXd& prev = level[k];
        for (int x = 0; x < n; ++x) {
          const double px = prev[x];
          if (px == 0.0) continue;
          for (SparseRowMatrix::InnerIterator it(p, x); it; ++it) next[it.col()] += px * it.value();
        }
      }
      belief.row(space.Index(s, w)) = level[d].transpose();
      // Odometer increment of the window digits; remember the most significant change.
      int k = d - 1;
      while (k >= 0 && ++digits[k] == m) digits[k--] = 0;
      first_changed = k < 0 ? 0 : k;
    }
  }
  return belief;
}

RowMatrix AugmentedRewards(const FiniteMdp& mdp, const RowMatrix& belief) {
  RowMatrix r = belief * mdp.rewards;
  return r;
}

void ApplyAugmentedActionTransition(const FiniteMdp& mdp, const AugmentedSpace& space, int action,
                                    const RowMatrix& v, RowMatrix* out) {
  const std::int64_t j = space.size();
  out->resize(j, v.cols());
  for (std::int64_t i = 0; i < j; ++i) {
    const int s = space.StateOf(i);
    const std::int64_t w = space.WindowOf(i);
    const SparseRowMatrix& p = mdp.P(space.EffectiveAction(w, action));
    const std::int64_t next_window = space.NextWindow(w, action);
    auto row = out->row(i);
    row.setZero();
    for (SparseRowMatrix::InnerIterator it(p, s); it; ++it)
      row += it.value() * v.row(space.Index(static_cast<int>(it.col()), next_window));
  }
}

}  // namespace bpql
