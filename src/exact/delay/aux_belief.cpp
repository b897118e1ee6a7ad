#include "bpql/delay/aux_belief.hpp"

#include <fmt/format.h>

#include <algorithm>
#include <cmath>
#include <vector>

namespace bpql {

MemoryEstimate EstimateAuxBeliefMemory(const AugmentedSpace& space, int aux_delay, int max_branching) {
  const double j = static_cast<double>(space.size());
  const double n = space.num_states(), m = space.num_actions();
  const int steps = std::max(0, space.delay() - aux_delay);
  const double per_row = std::min(n, std::pow(std::max(1, max_branching), steps));
  const double sparse = j * per_row * 12.0 + j * 4.0;
  const double rollout = n * std::pow(m, steps) * n * 8.0;  // dense belief rows of delay d - n
  MemoryEstimate e;
  e.bytes = SaturatedBytes(sparse + rollout);
  e.breakdown = fmt::format("aux-belief matrix {} (j = {}, at most {:g} entries a row), rollout table {}",
                            FormatBytes(SaturatedBytes(sparse)), space.size(), per_row,
                            FormatBytes(SaturatedBytes(rollout)));
  return e;
}

Status AuxBeliefMatrix(const FiniteMdp& mdp, const AugmentedSpace& space, int aux_delay, AugmentedSpace* aux_space,
                       SparseRowMatrix* aux_belief) {
  const int d = space.delay(), n = space.num_states(), m = space.num_actions();
  if (aux_delay < 0 || aux_delay > d)
    return Status::InvalidArgument(fmt::format("--aux-delay: {} is not in 0..{} (the delay)", aux_delay, d));
  AugmentedSpace aux, rollout_space;
  BPQL_RETURN_IF_ERROR(AugmentedSpace::Create(n, m, aux_delay, &aux));
  BPQL_RETURN_IF_ERROR(AugmentedSpace::Create(n, m, d - aux_delay, &rollout_space));
  // Row (x, a_1..a_{d-n}) of the delay-(d-n) belief matrix is e_x P_{a_1} ... P_{a_{d-n}}.
  const RowMatrix rollout = BeliefMatrix(mdp, rollout_space);
  const std::int64_t suffixes = aux.num_windows();  // m^n
  std::vector<Eigen::Triplet<double, int>> entries;
  entries.reserve(static_cast<std::size_t>(space.size()));
  for (std::int64_t i = 0; i < space.size(); ++i) {
    const int x = space.StateOf(i);
    const std::int64_t w = space.WindowOf(i);
    const std::int64_t prefix = w / suffixes, suffix = w % suffixes;
    const auto row = rollout.row(rollout_space.Index(x, prefix));
    for (int y = 0; y < n; ++y)
      if (row[y] != 0.0)
        entries.emplace_back(static_cast<int>(i), static_cast<int>(aux.Index(y, suffix)), row[y]);
  }
  SparseRowMatrix b(space.size(), aux.size());
  b.setFromTriplets(entries.begin(), entries.end());
  b.makeCompressed();
  *aux_space = aux;
  *aux_belief = std::move(b);
  return Status::Ok();
}

SparseRowMatrix AugmentedActionMatrix(const FiniteMdp& mdp, const AugmentedSpace& space, int action) {
  std::vector<Eigen::Triplet<double, int>> entries;
  for (std::int64_t i = 0; i < space.size(); ++i) {
    const int s = space.StateOf(i);
    const std::int64_t w = space.WindowOf(i);
    const std::int64_t next_window = space.NextWindow(w, action);
    for (SparseRowMatrix::InnerIterator it(mdp.P(space.EffectiveAction(w, action)), s); it; ++it)
      entries.emplace_back(static_cast<int>(i), static_cast<int>(space.Index(static_cast<int>(it.col()), next_window)),
                           it.value());
  }
  SparseRowMatrix p(space.size(), space.size());
  p.setFromTriplets(entries.begin(), entries.end());
  p.makeCompressed();
  return p;
}

}  // namespace bpql
