// An independent dense computation of the contract's quantities, for small cases only.
//
// It shares no code with the library beyond FiniteMdp: augmented states are decoded with
// their own loops, every operator is a dense matrix, fixed points use the LSTD normal
// equations instead of the projected iteration, and beta_q_sampled comes from the Markov
// chain of the full hidden window (s_{t-d}, ..., s_t, a_{t-d}, ..., a_{t-1}).
#pragma once

#include <Eigen/Dense>
#include <vector>

#include "bpql/mdp/mdp.hpp"

namespace bpql::testing {

struct DenseReference {
  int n = 0, m = 0, d = 0, j = 0;
  Eigen::MatrixXd belief;          // j x n
  Eigen::MatrixXd chain;           // j x j
  Eigen::VectorXd stationary;      // j
  Eigen::VectorXd values;          // j
  Eigen::MatrixXd q;               // j x m
  Eigen::MatrixXd projection;      // j x j, Π_W with the stationary weights
  Eigen::VectorXd beta_values;     // n
  Eigen::MatrixXd beta_q_projected;// n x m
  Eigen::MatrixXd beta_q_sampled;  // n x m, NaN where undefined
  double modulus = 0.0, spectral_radius = 0.0;
  // From the hidden-window chain: the marginal law of s̄ and the conditional law of s_t.
  Eigen::VectorXd window_marginal; // j
  Eigen::MatrixXd window_belief;   // j x n
};

namespace detail {

inline std::vector<int> Digits(long long value, int base, int count) {
  std::vector<int> out(count);
  for (int k = count - 1; k >= 0; --k) {
    out[k] = static_cast<int>(value % base);
    value /= base;
  }
  return out;
}

inline long long Pow(int base, int exponent) {
  long long r = 1;
  for (int k = 0; k < exponent; ++k) r *= base;
  return r;
}

// Stationary law of an irreducible dense chain: (P - I)ᵀ x = 0 with sum x = 1, solved as a
// least-squares problem (so no row is singled out).
inline Eigen::VectorXd DenseStationary(const Eigen::MatrixXd& p) {
  const Eigen::Index k = p.rows();
  Eigen::MatrixXd a(k + 1, k);
  a.topRows(k) = (p - Eigen::MatrixXd::Identity(k, k)).transpose();
  a.row(k).setOnes();
  Eigen::VectorXd rhs = Eigen::VectorXd::Zero(k + 1);
  rhs[k] = 1.0;
  return a.colPivHouseholderQr().solve(rhs);
}

// The augmented state (s, a_1..a_d)'s index in the contract's order.
inline int AugmentedIndex(int s, const std::vector<int>& acts, int m, long long windows) {
  long long w = 0;
  for (int a : acts) w = w * m + a;
  return static_cast<int>(s * windows + w);
}

  // beta_q_projected: LSTD over pair features φ(s̄, a) = b(s̄) ⊗ e_a with weights ρ π̄.
inline void DenseBetaQProjected(const Eigen::MatrixXd& policy, const Eigen::MatrixXd& rewards,
                                const std::vector<Eigen::MatrixXd>& action_chain, const Eigen::VectorXd& entropy,
                                double gamma, double alpha, DenseReference* out) {
  DenseReference& r = *out;
  const int n = r.n, m = r.m, j = r.j;
  const int k = j * m, f = n * m;
  Eigen::MatrixXd phi = Eigen::MatrixXd::Zero(k, f), next_phi = Eigen::MatrixXd::Zero(k, f);
  Eigen::VectorXd xi(k), target_const(k);
  for (int i = 0; i < j; ++i)
    for (int a = 0; a < m; ++a) {
      const int row = i * m + a;
      phi.block(row, a * n, 1, n) = r.belief.row(i);
      xi[row] = r.stationary[i] * policy(i, a);
      double c = rewards(i, a);
      for (int i2 = 0; i2 < j; ++i2) {
        const double pr = action_chain[a](i, i2);
        if (pr == 0.0) continue;
        c += gamma * pr * alpha * entropy[i2];
        for (int a2 = 0; a2 < m; ++a2) next_phi.block(row, a2 * n, 1, n) += pr * policy(i2, a2) * r.belief.row(i2);
      }
      target_const[row] = c;
    }
  const Eigen::MatrixXd a_mat = phi.transpose() * xi.asDiagonal() * (phi - gamma * next_phi);
  const Eigen::VectorXd theta = a_mat.colPivHouseholderQr().solve(phi.transpose() * xi.asDiagonal() * target_const);
  r.beta_q_projected = Eigen::Map<const Eigen::MatrixXd>(theta.data(), n, m);
  // As for V_β: the features' Gram is block diagonal, G_a = Bᵀ diag(ρ π̄_a) B, and the
  // contract's Q_β(:, a) is the component in range(G_a).
  for (int a = 0; a < m; ++a) {
    const Eigen::MatrixXd g_a = r.belief.transpose() * (r.stationary.cwiseProduct(policy.col(a))).asDiagonal() * r.belief;
    const Eigen::MatrixXd g_a_pinv = g_a.completeOrthogonalDecomposition().pseudoInverse();
    r.beta_q_projected.col(a) = g_a_pinv * (g_a * r.beta_q_projected.col(a));
  }
}

  // beta_q_sampled from the hidden-window chain h = (s_{t-d}, ..., s_t; a_{t-d}, ..., a_{t-1}).
inline void DenseBetaQSampled(const FiniteMdp& mdp, const std::vector<Eigen::MatrixXd>& p, const Eigen::MatrixXd& policy,
                              const Eigen::VectorXd& entropy, double alpha, DenseReference* out) {
  DenseReference& r = *out;
  const int n = r.n, m = r.m, d = r.d, j = r.j;
  const double gamma = mdp.discount;
  const long long windows = Pow(m, d);
  auto index_of = [&](int s, const std::vector<int>& acts) { return AugmentedIndex(s, acts, m, windows); };
  const long long states = detail::Pow(n, d + 1);
  const int hsize = static_cast<int>(states * windows);
  auto decode = [&](int h, std::vector<int>* ss, std::vector<int>* acts) {
    *ss = detail::Digits(h / windows, n, d + 1);
    *acts = detail::Digits(h % windows, m, d);
  };
  auto encode = [&](const std::vector<int>& ss, const std::vector<int>& acts) {
    long long x = 0, w = 0;
    for (int s : ss) x = x * n + s;
    for (int a : acts) w = w * m + a;
    return static_cast<int>(x * windows + w);
  };
  Eigen::MatrixXd hchain = Eigen::MatrixXd::Zero(hsize, hsize);
  std::vector<int> ss, acts;
  for (int h = 0; h < hsize; ++h) {
    decode(h, &ss, &acts);
    const int aug = index_of(ss[0], acts);
    for (int a = 0; a < m; ++a) {
      if (policy(aug, a) == 0.0) continue;
      for (int s2 = 0; s2 < n; ++s2) {
        const double pr = p[a](ss[d], s2);
        if (pr == 0.0) continue;
        std::vector<int> nss(ss.begin() + 1, ss.end()), nacts;
        nss.push_back(s2);
        if (d > 0) {
          nacts.assign(acts.begin() + 1, acts.end());
          nacts.push_back(a);
        }
        hchain(h, encode(nss, nacts)) += policy(aug, a) * pr;
      }
    }
  }
  // Restrict to the states reachable in the stationary regime: iterate the law from a
  // uniform start (the window chain can have transient states, e.g. impossible paths).
  Eigen::VectorXd mu = Eigen::VectorXd::Constant(hsize, 1.0 / hsize);
  for (int it = 0; it < 20000; ++it) {
    Eigen::VectorXd next = 0.5 * (mu + hchain.transpose() * mu);
    const double change = (next - mu).lpNorm<1>();
    mu = next;
    if (change < 1e-15) break;
  }
  r.window_marginal = Eigen::VectorXd::Zero(j);
  r.window_belief = Eigen::MatrixXd::Zero(j, n);
  Eigen::MatrixXd c = Eigen::MatrixXd::Zero(n, m), rhs_h = Eigen::MatrixXd::Zero(n, m);
  // kernel[(s,a)] over (s'', a'): accumulated expected successor pairs.
  Eigen::MatrixXd kernel = Eigen::MatrixXd::Zero(n * m, n * m);
  for (int h = 0; h < hsize; ++h) {
    if (mu[h] <= 0.0) continue;
    decode(h, &ss, &acts);
    const int aug = index_of(ss[0], acts);
    r.window_marginal[aug] += mu[h];
    r.window_belief(aug, ss[d]) += mu[h];
    const int st = ss[d];
    for (int a = 0; a < m; ++a) {
      const double w = mu[h] * policy(aug, a);
      if (w == 0.0) continue;
      c(st, a) += w;
      for (int s2 = 0; s2 < n; ++s2) {
        const double pr = p[a](st, s2);
        if (pr == 0.0) continue;
        int next_aug;
        if (d == 0) {
          next_aug = s2;
        } else {
          std::vector<int> nacts(acts.begin() + 1, acts.end());
          nacts.push_back(a);
          next_aug = index_of(ss[1], nacts);
        }
        for (int a2 = 0; a2 < m; ++a2) kernel(a * n + st, a2 * n + s2) += w * pr * policy(next_aug, a2);
        rhs_h(st, a) += w * pr * alpha * entropy[next_aug];
      }
    }
  }
  for (int i = 0; i < j; ++i)
    if (r.window_marginal[i] > 0) r.window_belief.row(i) /= r.window_marginal[i];
  // Fixed-point iteration Q ← R + γ (K Q + αH)/c on defined pairs.
  Eigen::VectorXd qv = Eigen::VectorXd::Zero(n * m);
  for (int it = 0; it < 100000; ++it) {
    Eigen::VectorXd next(n * m);
    for (int a = 0; a < m; ++a)
      for (int s = 0; s < n; ++s) {
        const int row = a * n + s;
        next[row] = c(s, a) > 1e-12 ? mdp.rewards(s, a) + gamma * (kernel.row(row).dot(qv) + rhs_h(s, a)) / c(s, a) : 0.0;
      }
    const double change = (next - qv).lpNorm<Eigen::Infinity>();
    qv = next;
    if (change < 1e-15 * (1 + qv.lpNorm<Eigen::Infinity>())) break;
  }
  r.beta_q_sampled.resize(n, m);
  for (int a = 0; a < m; ++a)
    for (int s = 0; s < n; ++s) r.beta_q_sampled(s, a) = c(s, a) > 1e-12 ? qv[a * n + s] : std::nan("");
}

}  // namespace detail

/// Computes everything densely; `policy` is j x m in the contract's index order.
inline DenseReference ComputeDenseReference(const FiniteMdp& mdp, int d, const Eigen::MatrixXd& policy,
                                            double alpha) {
  DenseReference r;
  const int n = mdp.num_states, m = mdp.num_actions;
  const double gamma = mdp.discount;
  const long long windows = detail::Pow(m, d);
  const int j = static_cast<int>(n * windows);
  r.n = n;
  r.m = m;
  r.d = d;
  r.j = j;
  std::vector<Eigen::MatrixXd> p(m);
  for (int a = 0; a < m; ++a) p[a] = Eigen::MatrixXd(mdp.P(a));
  auto index_of = [&](int s, const std::vector<int>& acts) { return detail::AugmentedIndex(s, acts, m, windows); };
  auto log_term = [&](int i, int a) { return policy(i, a) > 0 ? std::log(policy(i, a)) : 0.0; };
  // Belief, augmented chain, rewards.
  r.belief.resize(j, n);
  r.chain = Eigen::MatrixXd::Zero(j, j);
  std::vector<Eigen::MatrixXd> action_chain(m, Eigen::MatrixXd::Zero(j, j));
  for (int i = 0; i < j; ++i) {
    const int s = static_cast<int>(i / windows);
    const std::vector<int> acts = detail::Digits(i % windows, m, d);
    Eigen::RowVectorXd row = Eigen::RowVectorXd::Unit(n, s);
    for (int a : acts) row = row * p[a];
    r.belief.row(i) = row;
    for (int a = 0; a < m; ++a) {
      const int first = d == 0 ? a : acts[0];
      std::vector<int> next_acts;
      if (d > 0) {
        next_acts.assign(acts.begin() + 1, acts.end());
        next_acts.push_back(a);
      }
      for (int s2 = 0; s2 < n; ++s2) {
        const double pr = p[first](s, s2);
        if (pr == 0.0) continue;
        action_chain[a](i, index_of(s2, next_acts)) += pr;
      }
    }
  }
  for (int a = 0; a < m; ++a) r.chain += policy.col(a).asDiagonal() * action_chain[a];
  const Eigen::MatrixXd rewards = r.belief * mdp.rewards;  // j x m
  Eigen::VectorXd entropy(j), soft_reward(j);
  for (int i = 0; i < j; ++i) {
    double h = 0.0, sr = 0.0;
    for (int a = 0; a < m; ++a) {
      h -= policy(i, a) * log_term(i, a);
      sr += policy(i, a) * (rewards(i, a) - alpha * log_term(i, a));
    }
    entropy[i] = h;
    soft_reward[i] = sr;
  }
  r.stationary = detail::DenseStationary(r.chain);
  r.values = (Eigen::MatrixXd::Identity(j, j) - gamma * r.chain).fullPivLu().solve(soft_reward);
  r.q.resize(j, m);
  for (int a = 0; a < m; ++a) r.q.col(a) = rewards.col(a) + gamma * action_chain[a] * r.values;
  // Projection and beta values through the LSTD normal equations BᵀD(B - γP̄B)V = BᵀD R.
  const Eigen::MatrixXd dmat = r.stationary.asDiagonal();
  const Eigen::MatrixXd gram = r.belief.transpose() * dmat * r.belief;
  const Eigen::MatrixXd gram_pinv = gram.completeOrthogonalDecomposition().pseudoInverse();
  r.projection = r.belief * gram_pinv * r.belief.transpose() * dmat;
  const Eigen::MatrixXd lstd = r.belief.transpose() * dmat * (r.belief - gamma * r.chain * r.belief);
  r.beta_values = lstd.colPivHouseholderQr().solve(r.belief.transpose() * dmat * soft_reward);
  // With transient states the Gram matrix can be singular, and LSTD's solutions then differ by
  // null(G) (directions B z that vanish wherever ρ > 0). The contract's V_β is the iteration
  // from 0 with G⁺, which stays in range(G): the component G⁺G V of any solution V.
  r.beta_values = gram_pinv * (gram * r.beta_values);
  // W-norm of Π_W γP̄ and spectral radius, from the j x j matrices. With transient states the
  // W-norm is a seminorm: the operator norm is taken on the support S of ρ (entries at most
  // 1e-14 of the largest count as 0, since a dense solve leaves rounding there), and it is
  // infinite when the operator moves mass from outside S into S.
  const Eigen::MatrixXd op = gamma * r.projection * r.chain;
  std::vector<int> support, outside;
  for (int i = 0; i < j; ++i)
    (r.stationary[i] > 1e-14 * r.stationary.maxCoeff() ? support : outside).push_back(i);
  const int ns = static_cast<int>(support.size());
  Eigen::MatrixXd scaled(ns, ns);
  double leak = 0.0;
  for (int a = 0; a < ns; ++a) {
    const double root_a = std::sqrt(r.stationary[support[a]]);
    for (int b = 0; b < ns; ++b) scaled(a, b) = root_a * op(support[a], support[b]) / std::sqrt(r.stationary[support[b]]);
    for (int o : outside) leak = std::max(leak, root_a * std::abs(op(support[a], o)));
  }
  r.modulus = leak > 1e-12 ? INFINITY : Eigen::JacobiSVD<Eigen::MatrixXd>(scaled).singularValues()[0];
  r.spectral_radius = Eigen::EigenSolver<Eigen::MatrixXd>(op, false).eigenvalues().cwiseAbs().maxCoeff();
  detail::DenseBetaQProjected(policy, rewards, action_chain, entropy, gamma, alpha, &r);
  detail::DenseBetaQSampled(mdp, p, policy, entropy, alpha, &r);
  return r;
}

}  // namespace bpql::testing
