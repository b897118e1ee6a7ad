#include "bpql/operators/aux_delay.hpp"

#include <Eigen/Eigenvalues>
#include <fmt/format.h>

#include <algorithm>
#include <cmath>

#include "bpql/delay/aux_belief.hpp"
#include "bpql/delay/policy.hpp"

namespace bpql {

namespace {

using Triplet = Eigen::Triplet<double, int>;

// The n x n Gram blocks of B_nᵀ diag(weights) B_n, one per window of the n-delayed space:
// block w, entry (y1, y2) is column y1·m^n + w against column y2·m^n + w.
std::vector<Eigen::MatrixXd> GramBlocks(const SparseRowMatrix& b, const AugmentedSpace& aux,
                                        const Eigen::VectorXd& weights) {
  const int n = aux.num_states();
  const std::int64_t windows = aux.num_windows();
  std::vector<Eigen::MatrixXd> blocks(static_cast<std::size_t>(windows), Eigen::MatrixXd::Zero(n, n));
  std::vector<int> ys;
  std::vector<double> vs;
  for (Eigen::Index i = 0; i < b.rows(); ++i) {
    const double w = weights[i];
    if (w == 0.0) continue;
    ys.clear();
    vs.clear();
    std::int64_t window = 0;
    for (SparseRowMatrix::InnerIterator it(b, i); it; ++it) {
      ys.push_back(aux.StateOf(it.col()));
      vs.push_back(it.value());
      window = aux.WindowOf(it.col());  // every entry of a row shares the window
    }
    Eigen::MatrixXd& g = blocks[static_cast<std::size_t>(window)];
    for (std::size_t p = 0; p < ys.size(); ++p)
      for (std::size_t q = 0; q < ys.size(); ++q) g(ys[p], ys[q]) += w * vs[p] * vs[q];
  }
  for (auto& g : blocks) g = 0.5 * (g + g.transpose());
  return blocks;
}

// Sparse matrix from triplets.
SparseRowMatrix FromTriplets(Eigen::Index rows, Eigen::Index cols, const std::vector<Triplet>& entries) {
  SparseRowMatrix out(rows, cols);
  out.setFromTriplets(entries.begin(), entries.end());
  out.makeCompressed();
  return out;
}

// The j x j_n operator F = G⁺ B_nᵀ diag(weights) as a sparse j_n x j matrix.
SparseRowMatrix WeightedSolveOperator(const SparseRowMatrix& b, const AuxGramInverse& pinv,
                                      const Eigen::VectorXd& weights) {
  const SparseRowMatrix bt_d = SparseRowMatrix(b.transpose()) * weights.asDiagonal();
  SparseRowMatrix f = pinv.inverse * bt_d;
  f.prune(0.0);
  return f;
}

}  // namespace

MemoryEstimate EstimateAuxDelayMemory(const AugmentedSpace& space, int aux_delay, int max_branching,
                                      std::int64_t dense_limit) {
  const double j = static_cast<double>(space.size());
  const double n = space.num_states(), m = space.num_actions();
  const double b = std::max(1, max_branching);
  double jn = n;
  for (int k = 0; k < aux_delay; ++k) jn *= m;
  const MemoryEstimate belief = EstimateAuxBeliefMemory(space, aux_delay, max_branching);
  const double chain = j * m * b * 12.0 + j * 4.0;
  const double moved = j * b * n * 12.0;                    // P̄_π B_n and each P̄_a diag(π̄_a') B_n
  const double solve_ops = (m + 1) * j * n * 12.0;          // G_n⁺B_nᵀD and the m F_a
  const double gram = 3.0 * jn * n * 8.0 * (m + 1);         // blocks, G⁺ and its root, per action too
  const double systems = jn * m * n * 12.0 + jn * m * n * m * m * 12.0;  // M_n and the Q system
  const double lu = 30.0 * (jn * m * n + jn * m * m * n) * 16.0;        // UMFPACK fill allowance
  const double vectors = 12.0 * j * m * 8.0 + 8.0 * jn * m * 8.0 + n * std::pow(m, std::max(0, space.delay() - aux_delay)) * n * 8.0;
  const double dense = jn <= static_cast<double>(dense_limit) ? 10.0 * jn * jn * 8.0 : 0.0;
  const double total = static_cast<double>(belief.bytes) + chain + moved + solve_ops + gram + systems + lu + vectors + dense;
  MemoryEstimate e;
  e.bytes = SaturatedBytes(total);
  e.breakdown = fmt::format(
      "auxiliary delay {} (j_n = {:g}): {}, augmented chain {}, sparse products {}, sparse systems {}, sparse LU {}, "
      "dense contraction arrays {}",
      aux_delay, jn, belief.breakdown, FormatBytes(SaturatedBytes(chain)),
      FormatBytes(SaturatedBytes(moved + solve_ops + gram + vectors)), FormatBytes(SaturatedBytes(systems)),
      FormatBytes(SaturatedBytes(lu)), FormatBytes(SaturatedBytes(dense)));
  return e;
}

AuxGramInverse AuxGramPseudoInverse(const SparseRowMatrix& aux_belief, const AugmentedSpace& aux_space,
                                    const Eigen::VectorXd& weights, double relative_tolerance) {
  const int n = aux_space.num_states();
  const std::vector<Eigen::MatrixXd> blocks = GramBlocks(aux_belief, aux_space, weights);
  std::vector<Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd>> eig(blocks.size());
  double max_eigenvalue = 0.0;
  for (std::size_t k = 0; k < blocks.size(); ++k) {
    eig[k].compute(blocks[k]);
    max_eigenvalue = std::max(max_eigenvalue, eig[k].eigenvalues().maxCoeff());
  }
  const double cutoff = relative_tolerance * max_eigenvalue;
  AuxGramInverse out;
  double smallest_kept = max_eigenvalue;
  std::vector<Triplet> inv, inv_sqrt;
  for (std::size_t k = 0; k < blocks.size(); ++k) {
    const Eigen::VectorXd& l = eig[k].eigenvalues();
    Eigen::VectorXd a = Eigen::VectorXd::Zero(n), r = Eigen::VectorXd::Zero(n);
    for (int i = 0; i < n; ++i)
      if (l[i] > cutoff && l[i] > 0.0) {
        a[i] = 1.0 / l[i];
        r[i] = 1.0 / std::sqrt(l[i]);
        ++out.rank;
        smallest_kept = std::min(smallest_kept, l[i]);
      }
    if (a.isZero()) continue;
    const Eigen::MatrixXd& u = eig[k].eigenvectors();
    const Eigen::MatrixXd bi = u * a.asDiagonal() * u.transpose();
    const Eigen::MatrixXd br = u * r.asDiagonal() * u.transpose();
    for (int y1 = 0; y1 < n; ++y1)
      for (int y2 = 0; y2 < n; ++y2) {
        const int row = static_cast<int>(aux_space.Index(y1, static_cast<std::int64_t>(k)));
        const int col = static_cast<int>(aux_space.Index(y2, static_cast<std::int64_t>(k)));
        if (bi(y1, y2) != 0.0) inv.emplace_back(row, col, bi(y1, y2));
        if (br(y1, y2) != 0.0) inv_sqrt.emplace_back(row, col, br(y1, y2));
      }
  }
  out.inverse = FromTriplets(aux_space.size(), aux_space.size(), inv);
  out.inverse_sqrt = FromTriplets(aux_space.size(), aux_space.size(), inv_sqrt);
  out.condition = out.rank > 0 ? max_eigenvalue / smallest_kept : INFINITY;
  return out;
}

AuxProjection::AuxProjection(const SparseRowMatrix& aux_belief, const AugmentedSpace& aux_space,
                             const Eigen::VectorXd& weights)
    : belief_(&aux_belief), aux_space_(&aux_space), weights_(&weights),
      pinv_(AuxGramPseudoInverse(aux_belief, aux_space, weights)) {}

Eigen::VectorXd AuxProjection::Coefficients(const Eigen::VectorXd& x) const {
  const Eigen::VectorXd weighted = weights_->cwiseProduct(x);
  const Eigen::VectorXd bt = belief_->transpose() * weighted;
  return pinv_.inverse * bt;
}

Eigen::VectorXd AuxProjection::Apply(const Eigen::VectorXd& x) const { return (*belief_) * Coefficients(x); }

Status SolveAuxBetaValues(const AuxProjection& projection, const SparseRowMatrix& chain, double gamma,
                          const Eigen::VectorXd& soft_reward, const ProjectedIterationOptions& options,
                          const LinearSolveOptions& solve, AuxBetaValues* result) {
  const SparseRowMatrix& b = projection.aux_belief();
  AuxBetaValues out;
  const SparseRowMatrix f = WeightedSolveOperator(b, projection.gram_inverse(), projection.weights());
  const SparseRowMatrix pb = chain * b;
  out.m = f * pb;
  out.m.prune(0.0);
  const Eigen::VectorXd c = f * soft_reward;
  int solve_iterations = 0;
  BPQL_RETURN_IF_ERROR(SolveDiscountedSystem(out.m, gamma, c, solve, &out.direct, &out.method_used, &solve_iterations));
  if (!out.direct.allFinite())
    return Status::NumericalError("aux-delay beta values: I - γ M_n is singular (the projected operator has eigenvalue 1)");
  out.iterated = Eigen::VectorXd::Zero(b.cols());
  if (options.run_iteration) {
    Eigen::VectorXd target;
    const auto step = [&](const Eigen::VectorXd& v, Eigen::VectorXd* next) {
      const Eigen::VectorXd bv = b * v;
      target = soft_reward;
      target.noalias() += gamma * (chain * bv);
      *next = f * target;
    };
    RunProjectedIteration(step, gamma, options, &out.iterated, &out.iterations, &out.converged);
    out.max_difference = (out.direct - out.iterated).lpNorm<Eigen::Infinity>();
  }
  *result = std::move(out);
  return Status::Ok();
}

Status SolveAuxBetaQProjected(const FiniteMdp& mdp, const AugmentedSpace& space, const AuxProjection& projection,
                              const RowMatrix& augmented_rewards, const RowMatrix& policy, double alpha,
                              const ProjectedIterationOptions& options, const LinearSolveOptions& solve,
                              AuxBetaQ* result) {
  const int m = space.num_actions();
  const double gamma = mdp.discount;
  const SparseRowMatrix& b = projection.aux_belief();
  const AugmentedSpace& aux = projection.aux_space();
  const Eigen::Index jn = aux.size();
  const Eigen::VectorXd entropy = PolicyEntropy(policy);
  AuxBetaQ out;
  std::vector<SparseRowMatrix> f(m), moves(m);
  for (int a = 0; a < m; ++a) {
    const Eigen::VectorXd wa = projection.weights().cwiseProduct(policy.col(a));
    const AuxGramInverse pinv = AuxGramPseudoInverse(b, aux, wa);
    out.gram_ranks.push_back(pinv.rank);
    f[a] = WeightedSolveOperator(b, pinv, wa);
    moves[a] = AugmentedActionMatrix(mdp, space, a);
  }
  // Direct: vec(Q) stacked by action; block (a, a') = F_a P̄_a diag(π̄_a') B_n (γ applied by the solve).
  std::vector<Triplet> entries;
  Eigen::VectorXd rhs(jn * m);
  for (int a2 = 0; a2 < m; ++a2) {
    const SparseRowMatrix pi_b = policy.col(a2).asDiagonal() * b;
    for (int a = 0; a < m; ++a) {
      const SparseRowMatrix block = f[a] * (moves[a] * pi_b);
      for (Eigen::Index r = 0; r < block.outerSize(); ++r)
        for (SparseRowMatrix::InnerIterator it(block, r); it; ++it)
          if (it.value() != 0.0)
            entries.emplace_back(static_cast<int>(a * jn + r), static_cast<int>(a2 * jn + it.col()), it.value());
    }
  }
  for (int a = 0; a < m; ++a) {
    const Eigen::VectorXd target = augmented_rewards.col(a) + gamma * alpha * (moves[a] * entropy);
    rhs.segment(a * jn, jn) = f[a] * target;
  }
  const SparseRowMatrix system = FromTriplets(jn * m, jn * m, entries);
  Eigen::VectorXd q;
  int solve_iterations = 0;
  BPQL_RETURN_IF_ERROR(SolveDiscountedSystem(system, gamma, rhs, solve, &q, &out.method_used, &solve_iterations));
  if (!q.allFinite()) return Status::NumericalError("aux-delay beta Q-values (projected): the system is singular");
  out.direct = Eigen::Map<const Eigen::MatrixXd>(q.data(), jn, m);
  out.iterated = Eigen::MatrixXd::Zero(jn, m);
  if (options.run_iteration) {
    const auto step = [&](const Eigen::MatrixXd& iterate, Eigen::MatrixXd* next) {
      const RowMatrix bq = b * iterate;  // j x m
      const Eigen::VectorXd value = bq.cwiseProduct(policy).rowwise().sum() + alpha * entropy;
      next->resize(jn, m);
      for (int a = 0; a < m; ++a) {
        const Eigen::VectorXd target = augmented_rewards.col(a) + gamma * (moves[a] * value);
        next->col(a) = f[a] * target;
      }
    };
    RunProjectedIteration(step, gamma, options, &out.iterated, &out.iterations, &out.converged);
    out.max_difference = (out.direct - out.iterated).lpNorm<Eigen::Infinity>();
  }
  *result = std::move(out);
  return Status::Ok();
}

Status SolveAuxBetaQSampled(const FiniteMdp& mdp, const AugmentedSpace& space, const AugmentedSpace& aux_space,
                            const RowMatrix& policy, const Eigen::VectorXd& stationary, double alpha,
                            const LinearSolveOptions& solve, AuxSampledQ* result) {
  const int n = space.num_states(), m = space.num_actions(), d = space.delay(), na = aux_space.delay();
  const double gamma = mdp.discount;
  if (na < 0 || na > d)
    return Status::InvalidArgument(fmt::format("--aux-delay: {} is not in 0..{} (the delay)", na, d));
  const Eigen::Index jn = aux_space.size();
  const Eigen::VectorXd entropy = PolicyEntropy(policy);
  // The reward given ȳ: B^(n) R, B^(n) the belief matrix of delay n.
  const RowMatrix aux_rewards = BeliefMatrix(mdp, aux_space) * mdp.rewards;
  AuxSampledQ out;
  out.weight = Eigen::MatrixXd::Zero(jn, m);
  // Row (ȳ, a) of K as (column pair, value) before division by c; entropy_next likewise.
  std::vector<Eigen::MatrixXd> accumulated;  // n < d: A_a(ȳ, a')
  Eigen::MatrixXd entropy_next = Eigen::MatrixXd::Zero(jn, m);
  if (na == d) {
    for (std::int64_t i = 0; i < space.size(); ++i)
      for (int a = 0; a < m; ++a) out.weight(i, a) = stationary[i] * policy(i, a);
  } else {
    accumulated.assign(m, Eigen::MatrixXd::Zero(jn, m));
    // β'(x') = e_{x'} P_{a_2} ... P_{a_{d-n}}: rows of the belief matrix of delay d - n - 1.
    AugmentedSpace partial_space;
    BPQL_RETURN_IF_ERROR(AugmentedSpace::Create(n, m, d - na - 1, &partial_space));
    const RowMatrix partial = BeliefMatrix(mdp, partial_space);
    const std::int64_t suffixes = aux_space.num_windows();        // m^n
    const std::int64_t partial_windows = partial_space.num_windows();  // m^(d-n-1)
    for (std::int64_t i = 0; i < space.size(); ++i) {
      const double rho = stationary[i];
      if (rho == 0.0) continue;
      const int x = space.StateOf(i);
      const std::int64_t w = space.WindowOf(i);
      const int a1 = space.EffectiveAction(w, 0);
      const std::int64_t suffix = w % suffixes;
      const std::int64_t rest = (w / suffixes) % partial_windows;  // a_2..a_{d-n}
      for (SparseRowMatrix::InnerIterator it(mdp.P(a1), x); it; ++it) {
        const int x_next = static_cast<int>(it.col());
        const auto beta = partial.row(partial_space.Index(x_next, rest));
        for (int a = 0; a < m; ++a) {
          const double omega = rho * policy(i, a) * it.value();
          if (omega == 0.0) continue;
          const std::int64_t next = space.Index(x_next, space.NextWindow(w, a));  // s̄_{t+1}
          for (int y = 0; y < n; ++y) {
            const double by = beta[y];
            if (by == 0.0) continue;
            const std::int64_t row = aux_space.Index(y, suffix);
            out.weight(row, a) += omega * by;
            entropy_next(row, a) += omega * by * entropy[next];
            accumulated[a].row(row) += (omega * by) * policy.row(next);
          }
        }
      }
    }
  }
  out.defined = (out.weight.array() > 0.0);
  std::vector<int> pair_index(static_cast<std::size_t>(jn * m), -1);
  std::vector<std::pair<std::int64_t, int>> pairs;
  for (int a = 0; a < m; ++a)
    for (Eigen::Index y = 0; y < jn; ++y)
      if (out.defined(y, a)) {
        pair_index[static_cast<std::size_t>(a * jn + y)] = static_cast<int>(pairs.size());
        pairs.emplace_back(y, a);
      }
  const int k = static_cast<int>(pairs.size());
  std::vector<Triplet> entries;
  Eigen::VectorXd rhs(k);
  for (int r = 0; r < k; ++r) {
    const auto [y, a] = pairs[r];
    const double c = out.weight(y, a);
    const int s = aux_space.StateOf(y);
    const std::int64_t w = aux_space.WindowOf(y);
    const std::int64_t next_window = aux_space.NextWindow(w, a);
    double expected_entropy = 0.0;
    for (SparseRowMatrix::InnerIterator it(mdp.P(aux_space.EffectiveAction(w, a)), s); it; ++it) {
      const std::int64_t y2 = aux_space.Index(static_cast<int>(it.col()), next_window);
      if (na == d) expected_entropy += it.value() * entropy[y2];
      for (int a2 = 0; a2 < m; ++a2) {
        const double kernel = na == d ? it.value() * policy(y2, a2) : accumulated[a](y, a2) * it.value() / c;
        if (kernel == 0.0) continue;
        const int col = pair_index[static_cast<std::size_t>(a2 * jn + y2)];
        if (col < 0)
          return Status::NumericalError(fmt::format(
              "aux-delay beta_q_sampled: pair ({}, a={}) is reached from ({}, a={}) but has no stationary weight; "
              "the weights are not stationary for this policy",
              aux_space.Describe(y2), a2, aux_space.Describe(y), a));
        entries.emplace_back(r, col, kernel);
      }
    }
    rhs[r] = aux_rewards(y, a) + gamma * alpha * (na == d ? expected_entropy : entropy_next(y, a) / c);
  }
  const SparseRowMatrix kernel = FromTriplets(k, k, entries);
  Eigen::VectorXd q;
  int solve_iterations = 0;
  if (k > 0) {
    BPQL_RETURN_IF_ERROR(SolveDiscountedSystem(kernel, gamma, rhs, solve, &q, &out.method_used, &solve_iterations));
    out.bellman_residual = (q - gamma * (kernel * q) - rhs).lpNorm<Eigen::Infinity>();
  }
  out.q = Eigen::MatrixXd::Constant(jn, m, std::nan(""));
  for (int r = 0; r < k; ++r) out.q(pairs[r].first, pairs[r].second) = q[r];
  *result = std::move(out);
  return Status::Ok();
}

AuxContraction CheckAuxContraction(const AuxProjection& projection, const SparseRowMatrix& chain, double gamma,
                                   const SparseRowMatrix& m, std::int64_t dense_limit) {
  AuxContraction out;
  out.check.gamma = gamma;
  const SparseRowMatrix& b = projection.aux_belief();
  const Eigen::Index jn = b.cols();
  if (jn > dense_limit) {
    out.skipped_reason = fmt::format("j_n = {} n-delayed states exceeds the dense limit {}", jn, dense_limit);
    return out;
  }
  const Eigen::VectorXd& w = projection.weights();
  // Y = P̄ᵀ D B_n (j x j_n); rows where w = 0 must vanish, else the seminorm norm is infinite.
  const SparseRowMatrix db = w.asDiagonal() * b;
  const SparseRowMatrix y = SparseRowMatrix(chain.transpose()) * db;
  double scale = 0.0;
  for (Eigen::Index i = 0; i < y.outerSize(); ++i)
    for (SparseRowMatrix::InnerIterator it(y, i); it; ++it) scale = std::max(scale, std::abs(it.value()));
  Eigen::VectorXd inv_w = Eigen::VectorXd::Zero(w.size());
  for (Eigen::Index i = 0; i < w.size(); ++i) {
    if (w[i] > 0.0) {
      inv_w[i] = 1.0 / w[i];
    } else {
      for (SparseRowMatrix::InnerIterator it(y, i); it; ++it)
        if (std::abs(it.value()) > 1e-14 * std::max(1.0, scale)) out.check.bounded = false;
    }
  }
  const SparseRowMatrix yt = y.transpose();
  const Eigen::MatrixXd s = Eigen::MatrixXd(yt * inv_w.asDiagonal() * y);
  const Eigen::MatrixXd root = Eigen::MatrixXd(projection.gram_inverse().inverse_sqrt);
  Eigen::MatrixXd core = root * s * root;
  core = 0.5 * (core + core.transpose());
  const double top =
      jn > 0 ? Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd>(core, Eigen::EigenvaluesOnly).eigenvalues().maxCoeff() : 0.0;
  out.check.modulus = out.check.bounded ? gamma * std::sqrt(std::max(0.0, top)) : INFINITY;
  out.check.spectral_radius = ProjectedSpectralRadius(Eigen::MatrixXd(m), gamma);
  out.computed = true;
  return out;
}

}  // namespace bpql
