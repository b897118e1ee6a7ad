#include "bpql/delay/policy.hpp"

#include <fmt/format.h>

#include <algorithm>
#include <cmath>
#include <vector>

#include "bpql/support/random.hpp"

namespace bpql {

RowMatrix UniformPolicy(const AugmentedSpace& space) {
  return RowMatrix::Constant(space.size(), space.num_actions(), 1.0 / space.num_actions());
}

namespace {

// One row of SoftmaxPolicy from its m normals z: softmax(z / temperature), shifted by the
// largest logit. Every function below builds its rows with it, so they agree to the bit.
template <typename Row>
void SoftmaxRow(const double* z, int m, double temperature, Row&& row) {
  double max_logit = -INFINITY;
  for (int a = 0; a < m; ++a) {
    row[a] = z[a] / temperature;
    max_logit = std::max(max_logit, row[a]);
  }
  double total = 0.0;
  for (int a = 0; a < m; ++a) total += (row[a] = std::exp(row[a] - max_logit));
  row /= total;
}

// The m normals of the next row.
void DrawRow(Rng* rng, int m, std::vector<double>* z) {
  for (int a = 0; a < m; ++a) (*z)[static_cast<std::size_t>(a)] = rng->Normal();
}

}  // namespace

Status CheckSoftmaxTemperature(double temperature) {
  if (std::isfinite(temperature) && temperature >= 1e-300) return Status::Ok();
  return Status::InvalidArgument(fmt::format("softmax temperature {} is not finite and >= 1e-300", temperature));
}

RowMatrix SoftmaxPolicy(const AugmentedSpace& space, std::uint64_t seed, double temperature) {
  return SoftmaxPolicyRows(space, seed, temperature, 0, space.size());
}

RowMatrix SoftmaxPolicyRows(const AugmentedSpace& space, std::uint64_t seed, double temperature, std::int64_t first,
                            std::int64_t last) {
  const int m = space.num_actions();
  Rng rng(seed);
  std::vector<double> z(static_cast<std::size_t>(m));
  for (std::int64_t i = 0; i < first; ++i) DrawRow(&rng, m, &z);
  RowMatrix policy(last - first, m);
  for (std::int64_t r = 0; r < last - first; ++r) {
    DrawRow(&rng, m, &z);
    SoftmaxRow(z.data(), m, temperature, policy.row(r));
  }
  return policy;
}

void SoftmaxPolicyPlaced(const AugmentedSpace& space, std::uint64_t seed, double temperature,
                         const std::function<std::int64_t(std::int64_t)>& place, RowMatrix* rows) {
  const int m = space.num_actions();
  Rng rng(seed);
  std::vector<double> z(static_cast<std::size_t>(m));
  for (std::int64_t c = 0; c < space.size(); ++c) {
    DrawRow(&rng, m, &z);  // drawn for every row, kept or not
    const std::int64_t r = place(c);
    if (r >= 0) SoftmaxRow(z.data(), m, temperature, rows->row(r));
  }
}

RowMatrix LiftPolicy(const RowMatrix& belief, const RowMatrix& state_policy) {
  RowMatrix lifted = belief * state_policy;
  return lifted;
}

Status ValidatePolicy(const RowMatrix& policy, const AugmentedSpace& space, const std::string& source) {
  if (policy.rows() != space.size() || policy.cols() != space.num_actions())
    return Status::InvalidArgument(fmt::format("{}: probabilities: {}x{} instead of {}x{} (n*m^d rows, m columns)",
                                               source, policy.rows(), policy.cols(), space.size(),
                                               space.num_actions()));
  for (std::int64_t i = 0; i < policy.rows(); ++i) {
    double sum = 0.0;
    for (int a = 0; a < policy.cols(); ++a) {
      const double p = policy(i, a);
      if (!std::isfinite(p) || p < 0.0)
        return Status::InvalidArgument(
            fmt::format("{}: probabilities[{}][{}] = {} is negative or not finite", source, i, a, p));
      sum += p;
    }
    if (std::abs(sum - 1.0) > kStochasticTolerance)
      return Status::InvalidArgument(fmt::format("{}: probabilities[{}] (augmented state {}) sums to {:.17g}, not 1",
                                                 source, i, space.Describe(i), sum));
  }
  return Status::Ok();
}

Eigen::VectorXd PolicyEntropy(const RowMatrix& policy) {
  Eigen::VectorXd h(policy.rows());
  for (Eigen::Index i = 0; i < policy.rows(); ++i) {
    double e = 0.0;
    for (Eigen::Index a = 0; a < policy.cols(); ++a) {
      const double p = policy(i, a);
      if (p > 0.0) e -= p * std::log(p);
    }
    h[i] = e;
  }
  return h;
}

SparseRowMatrix AugmentedChain(const FiniteMdp& mdp, const AugmentedSpace& space, const RowMatrix& policy) {
  const std::int64_t j = space.size();
  const int m = space.num_actions();
  if (space.delay() == 0) {
    // Different actions can reach the same successor: sum duplicates through triplets.
    std::vector<Eigen::Triplet<double, int>> t;
    for (int s = 0; s < j; ++s)
      for (int a = 0; a < m; ++a) {
        const double pa = policy(s, a);
        if (pa == 0.0) continue;
        for (SparseRowMatrix::InnerIterator it(mdp.P(a), s); it; ++it)
          t.emplace_back(s, static_cast<int>(it.col()), pa * it.value());
      }
    SparseRowMatrix chain(j, j);
    chain.setFromTriplets(t.begin(), t.end());
    chain.makeCompressed();
    return chain;
  }
  // d >= 1: successors (s', shift(w, a)) are distinct for distinct (s', a), and looping s'
  // outer, a inner yields sorted columns, so the compressed arrays are filled directly.
  std::int64_t nnz = 0;
  for (std::int64_t i = 0; i < j; ++i) {
    int actions = 0;
    for (int a = 0; a < m; ++a) actions += policy(i, a) > 0.0;
    const SparseRowMatrix& p = mdp.P(space.EffectiveAction(space.WindowOf(i), 0));
    const int s = space.StateOf(i);
    nnz += static_cast<std::int64_t>(actions) * (p.outerIndexPtr()[s + 1] - p.outerIndexPtr()[s]);
  }
  SparseRowMatrix chain(j, j);
  chain.resizeNonZeros(nnz);
  int* outer = chain.outerIndexPtr();
  int* inner = chain.innerIndexPtr();
  double* value = chain.valuePtr();
  std::int64_t k = 0;
  for (std::int64_t i = 0; i < j; ++i) {
    outer[i] = static_cast<int>(k);
    const int s = space.StateOf(i);
    const std::int64_t w = space.WindowOf(i);
    const SparseRowMatrix& p = mdp.P(space.EffectiveAction(w, 0));
    for (SparseRowMatrix::InnerIterator it(p, s); it; ++it)
      for (int a = 0; a < m; ++a) {
        const double pa = policy(i, a);
        if (pa == 0.0) continue;
        inner[k] = static_cast<int>(space.Index(static_cast<int>(it.col()), space.NextWindow(w, a)));
        value[k++] = pa * it.value();
      }
  }
  outer[j] = static_cast<int>(k);
  return chain;
}

}  // namespace bpql
