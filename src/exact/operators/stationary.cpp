#include "bpql/operators/stationary.hpp"

#include <Eigen/SparseCore>
#include <Eigen/UmfPackSupport>
#include <fmt/format.h>

#include <algorithm>

namespace bpql {

namespace {

using ColSparse = Eigen::SparseMatrix<double, Eigen::ColMajor, int>;

// ρᵀ P̄ - ρᵀ in the l1 norm.
double StationaryResidual(const SparseRowMatrix& chain, const Eigen::VectorXd& rho) {
  const Eigen::VectorXd flow = chain.transpose() * rho;
  return (flow - rho).lpNorm<1>();
}

}  // namespace

const char* SolveMethodName(SolveMethod method) {
  switch (method) {
    case SolveMethod::kAuto: return "auto";
    case SolveMethod::kDirect: return "direct (UMFPACK sparse LU)";
    case SolveMethod::kIterative: return "iterative";
  }
  return "?";
}

namespace {

// Tarjan's strongly connected components over an implicit graph: Degree(v) edges per node,
// Neighbor(v, k) the k-th successor or -1 for an edge of probability zero. Iterative (an
// explicit stack of (node, next edge)), O(edges) time, 4 ints + 1 byte per node.
template <typename Degree, typename Neighbor>
ChainClasses AnalyzeClasses(int j, const Degree& degree, const Neighbor& neighbor) {
  std::vector<int> index(j, -1), low(j, 0), component(j, -1);
  std::vector<char> on_stack(j, 0);
  std::vector<int> scc_stack;
  std::vector<std::pair<int, int>> call_stack;
  int next_index = 0, num_components = 0;
  for (int root = 0; root < j; ++root) {
    if (index[root] >= 0) continue;
    call_stack.emplace_back(root, 0);
    index[root] = low[root] = next_index++;
    scc_stack.push_back(root);
    on_stack[root] = 1;
    while (!call_stack.empty()) {
      auto& [v, edge] = call_stack.back();
      if (edge < degree(v)) {
        const int w = neighbor(v, edge++);
        if (w < 0) continue;
        if (index[w] < 0) {
          index[w] = low[w] = next_index++;
          scc_stack.push_back(w);
          on_stack[w] = 1;
          call_stack.emplace_back(w, 0);
        } else if (on_stack[w]) {
          low[v] = std::min(low[v], index[w]);
        }
      } else {
        const int finished = v;
        call_stack.pop_back();
        if (!call_stack.empty()) low[call_stack.back().first] = std::min(low[call_stack.back().first], low[finished]);
        if (low[finished] == index[finished]) {
          int w;
          do {
            w = scc_stack.back();
            scc_stack.pop_back();
            on_stack[w] = 0;
            component[w] = num_components;
          } while (w != finished);
          ++num_components;
        }
      }
    }
  }
  // A component is closed when no edge leaves it.
  std::vector<char> leaks(num_components, 0);
  for (int v = 0; v < j; ++v) {
    const int deg = degree(v);
    for (int e = 0; e < deg; ++e) {
      const int w = neighbor(v, e);
      if (w >= 0 && component[w] != component[v]) leaks[component[v]] = 1;
    }
  }
  std::vector<int> closed_id(num_components, -1);
  ChainClasses classes;
  classes.closed_class_of.assign(j, -1);
  for (int v = 0; v < j; ++v) {
    const int c = component[v];
    if (leaks[c]) {
      ++classes.num_transient;
      if (classes.transient_examples.size() < 8) classes.transient_examples.push_back(v);
      continue;
    }
    if (closed_id[c] < 0) {
      closed_id[c] = classes.num_closed_classes();
      classes.closed_class_sizes.push_back(0);
    }
    classes.closed_class_of[v] = closed_id[c];
    ++classes.closed_class_sizes[closed_id[c]];
  }
  return classes;
}

}  // namespace

ChainClasses AnalyzeChainClasses(const SparseRowMatrix& chain) {
  const int* outer = chain.outerIndexPtr();
  const int* inner = chain.innerIndexPtr();
  const double* value = chain.valuePtr();
  return AnalyzeClasses(
      static_cast<int>(chain.rows()), [&](int v) { return outer[v + 1] - outer[v]; },
      [&](int v, int k) { return value[outer[v] + k] != 0.0 ? inner[outer[v] + k] : -1; });
}

ChainClasses AnalyzeAugmentedChainClasses(const FiniteMdp& mdp, const AugmentedSpace& space, const RowMatrix& policy) {
  const int m = space.num_actions();
  if ((policy.array() > 0.0).all()) {
    // With every action possible everywhere, the pending actions are free and the observed
    // state moves along the union graph of the P_a: (s, w) and (s', w') communicate iff s and
    // s' do there. So the classes are those of the n-state union graph, lifted to windows.
    SparseRowMatrix any = mdp.P(0);
    for (int a = 1; a < m; ++a) any += mdp.P(a);
    const ChainClasses small = AnalyzeChainClasses(any);
    ChainClasses classes;
    classes.closed_class_sizes.assign(small.closed_class_sizes.size(), 0);
    classes.closed_class_of.resize(static_cast<std::size_t>(space.size()));
    for (std::int64_t i = 0; i < space.size(); ++i) {
      const int c = small.closed_class_of[space.StateOf(i)];
      classes.closed_class_of[i] = c;
      if (c < 0) {
        ++classes.num_transient;
        if (classes.transient_examples.size() < 8) classes.transient_examples.push_back(i);
      } else {
        ++classes.closed_class_sizes[c];
      }
    }
    return classes;
  }
  return AnalyzeClasses(
      static_cast<int>(space.size()),
      [&](int v) {
        const SparseRowMatrix& p = mdp.P(space.EffectiveAction(space.WindowOf(v), 0));
        const int s = space.StateOf(v);
        return (p.outerIndexPtr()[s + 1] - p.outerIndexPtr()[s]) * m;
      },
      [&](int v, int k) {
        const int a = k % m;
        const std::int64_t w = space.WindowOf(v);
        const SparseRowMatrix& p = mdp.P(space.EffectiveAction(w, a));
        const int e = p.outerIndexPtr()[space.StateOf(v)] + k / m;
        if (policy(v, a) == 0.0 || p.valuePtr()[e] == 0.0) return -1;
        return static_cast<int>(space.Index(p.innerIndexPtr()[e], space.NextWindow(w, a)));
      });
}

namespace {

// Stationary law of one closed class: (I - P_CC)ᵀ x = 0 with the first equation replaced
// by sum x = 1, which makes the system nonsingular for an irreducible class.
Status SolveClosedClass(const SparseRowMatrix& chain, const std::vector<int>& members,
                        const std::vector<int>& local, Eigen::VectorXd* law) {
  const int size = static_cast<int>(members.size());
  std::vector<Eigen::Triplet<double, int>> t;
  t.reserve(static_cast<std::size_t>(size) * 4);
  for (int c = 0; c < size; ++c) {
    t.emplace_back(0, c, 1.0);
    if (c != 0) t.emplace_back(c, c, 1.0);
  }
  for (int c = 0; c < size; ++c)
    for (SparseRowMatrix::InnerIterator it(chain, members[c]); it; ++it) {
      const int r = local[it.col()];  // row of the transposed system
      if (r > 0) t.emplace_back(r, c, -it.value());
    }
  ColSparse a(size, size);
  a.setFromTriplets(t.begin(), t.end());
  Eigen::UmfPackLU<ColSparse> lu;
  lu.compute(a);
  if (lu.info() != Eigen::Success)
    return Status::NumericalError("stationary distribution: the sparse LU factorisation failed");
  Eigen::VectorXd rhs = Eigen::VectorXd::Zero(size);
  rhs[0] = 1.0;
  *law = lu.solve(rhs);
  if (lu.info() != Eigen::Success) return Status::NumericalError("stationary distribution: the sparse solve failed");
  return Status::Ok();
}

Status DirectStationary(const SparseRowMatrix& chain, const ChainClasses& classes, Eigen::VectorXd* rho) {
  const int j = static_cast<int>(chain.rows());
  const int num_closed = classes.num_closed_classes();
  // Weight of each closed class: its share of the uniform start plus what the transient
  // states feed into it, h = μ_T (I - P_TT)^{-1}.
  std::vector<double> class_mass(num_closed, 0.0);
  for (int v = 0; v < j; ++v)
    if (classes.closed_class_of[v] >= 0) class_mass[classes.closed_class_of[v]] += 1.0 / j;
  if (num_closed > 1 && classes.num_transient > 0) {
    std::vector<int> transient, local(j, -1);
    for (int v = 0; v < j; ++v)
      if (classes.closed_class_of[v] < 0) {
        local[v] = static_cast<int>(transient.size());
        transient.push_back(v);
      }
    const int size = static_cast<int>(transient.size());
    std::vector<Eigen::Triplet<double, int>> t;
    for (int c = 0; c < size; ++c) {
      t.emplace_back(c, c, 1.0);
      for (SparseRowMatrix::InnerIterator it(chain, transient[c]); it; ++it)
        if (local[it.col()] >= 0) t.emplace_back(local[it.col()], c, -it.value());
    }
    ColSparse a(size, size);
    a.setFromTriplets(t.begin(), t.end());
    Eigen::UmfPackLU<ColSparse> lu;
    lu.compute(a);
    if (lu.info() != Eigen::Success) return Status::NumericalError("absorption probabilities: sparse LU failed");
    const Eigen::VectorXd start = Eigen::VectorXd::Constant(size, 1.0 / j);
    const Eigen::VectorXd h = lu.solve(start);
    for (int c = 0; c < size; ++c)
      for (SparseRowMatrix::InnerIterator it(chain, transient[c]); it; ++it) {
        const int k = classes.closed_class_of[it.col()];
        if (k >= 0) class_mass[k] += h[c] * it.value();
      }
  } else if (num_closed == 1) {
    class_mass[0] = 1.0;
  }
  rho->setZero(j);
  std::vector<std::vector<int>> members(num_closed);
  std::vector<int> local(j, -1);
  for (int v = 0; v < j; ++v) {
    const int k = classes.closed_class_of[v];
    if (k < 0) continue;
    local[v] = static_cast<int>(members[k].size());
    members[k].push_back(v);
  }
  for (int k = 0; k < num_closed; ++k) {
    Eigen::VectorXd law;
    BPQL_RETURN_IF_ERROR(SolveClosedClass(chain, members[k], local, &law));
    for (std::size_t c = 0; c < members[k].size(); ++c) (*rho)[members[k][c]] = class_mass[k] * std::max(0.0, law[c]);
  }
  *rho /= rho->sum();
  return Status::Ok();
}

Status IterativeStationary(const SparseRowMatrix& chain, const StationaryOptions& options, Eigen::VectorXd* rho,
                           int* iterations) {
  const Eigen::Index j = chain.rows();
  Eigen::VectorXd current = Eigen::VectorXd::Constant(j, 1.0 / static_cast<double>(j));
  Eigen::VectorXd next(j);
  // The lazy chain (I + P̄)/2 has the same stationary laws and is aperiodic.
  const auto transposed = chain.transpose();
  for (int k = 1; k <= options.max_iterations; ++k) {
    next.noalias() = transposed * current;
    next = 0.5 * (next + current);
    next /= next.sum();
    const double change = (next - current).lpNorm<1>();
    current.swap(next);
    if (change <= options.tolerance) {
      *rho = current;
      *iterations = k;
      return Status::Ok();
    }
  }
  *rho = current;
  *iterations = options.max_iterations;
  return Status::NotConverged(fmt::format("stationary distribution: no convergence to {:g} in {} iterations",
                                          options.tolerance, options.max_iterations));
}

}  // namespace

Status StationaryDistribution(const SparseRowMatrix& chain, const StationaryOptions& options,
                              StationaryResult* result) {
  StationaryResult out;
  out.classes = AnalyzeChainClasses(chain);
  SolveMethod method = options.method;
  if (method == SolveMethod::kAuto)
    method = chain.rows() <= options.direct_limit ? SolveMethod::kDirect : SolveMethod::kIterative;
  out.method_used = method;
  if (method == SolveMethod::kDirect) {
    BPQL_RETURN_IF_ERROR(DirectStationary(chain, out.classes, &out.distribution));
  } else {
    BPQL_RETURN_IF_ERROR(IterativeStationary(chain, options, &out.distribution, &out.iterations));
  }
  out.residual_l1 = StationaryResidual(chain, out.distribution);
  out.irreducible = out.classes.num_closed_classes() == 1 && out.classes.num_transient == 0 &&
                    (out.distribution.array() > 0.0).all();
  *result = std::move(out);
  return Status::Ok();
}

}  // namespace bpql
