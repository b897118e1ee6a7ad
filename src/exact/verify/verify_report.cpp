// VerifyReport: the terminal report of a VerifyResult (verify.hpp).
#include "bpql/verify/verify.hpp"

#include <fmt/format.h>

#include <cmath>
#include <string>
#include <vector>

#include "bpql/io/mdp_io.hpp"
#include "bpql/support/file_io.hpp"
#include "bpql/support/json_stream.hpp"

namespace bpql {

std::string VerifyReport(const FiniteMdp& mdp, const VerifyResult& r) {
  const AugmentedSpace& sp = r.space;
  std::string o;
  o += fmt::format("BPQL exact verifier: {}\n", mdp.name.empty() ? "(unnamed MDP)" : PrintableText(mdp.name));
  o += fmt::format("  states n = {}, actions m = {}, delay d = {}, augmented states j = n*m^d = {}\n", sp.num_states(),
                   sp.num_actions(), sp.delay(), sp.size());
  o += fmt::format("  discount gamma = {}, temperature alpha = {}, projection weights: {}\n", r.gamma, r.alpha,
                   r.weight_source);
  o += fmt::format("  engine: {}, {}\n\n", r.engine, r.threads);
  const auto& st = r.stationary;
  o += "Stationary distribution of the augmented chain\n";
  o += fmt::format("  method: {}, residual ||rho P - rho||_1 = {:.2e}\n", SolveMethodName(st.method_used), st.residual_l1);
  o += fmt::format("  rho ranges over [{:.4g}, {:.4g}]; closed classes: {}; transient states: {}\n",
                   r.rows_split ? r.rho_min : st.distribution.minCoeff(),
                   r.rows_split ? r.rho_max : st.distribution.maxCoeff(), st.classes.num_closed_classes(),
                   st.classes.num_transient);
  if (st.irreducible) {
    // Proposition 3.2 is about the stationary weights: say which weights the projection uses.
    if (r.weight_source == "stationary")
      o += "  irreducible: yes (one closed class, rho > 0): Proposition 3.2 applies to the projection below\n";
    else
      o += fmt::format("  irreducible: yes (one closed class, rho > 0): Proposition 3.2 holds for the stationary weights;\n"
                       "    the projection below uses the {} weights, about which it says nothing\n",
                       PrintableText(r.weight_source));
  } else {
    o += "  irreducible: NO";
    if (!st.classes.transient_examples.empty()) {
      o += "; transient e.g.";
      for (auto i : st.classes.transient_examples) o += fmt::format(" {}", sp.Describe(i));
    }
    o += "\n";
  }
  o += fmt::format("\nExact augmented evaluation: {}, Bellman residual {:.2e}\n", SolveMethodName(r.augmented.method_used),
                   r.augmented.bellman_residual);
  o += fmt::format("  V-bar ranges over [{:.6g}, {:.6g}]\n", r.rows_split ? r.values_min : r.augmented.values.minCoeff(),
                   r.rows_split ? r.values_max : r.augmented.values.maxCoeff());
  o += fmt::format("\nBelief projection: Gram B'DB rank {} of {}, condition {:.3g}\n", r.gram.rank, sp.num_states(),
                   r.gram.condition);
  const auto& c = r.contraction;
  if (!r.modulus_exact && r.modulus_method == "power")
    o += fmt::format("  (power method, {} iterations, last relative change {:.1e}: a lower bound; {:.3f} s)\n",
                     r.modulus_iterations, r.modulus_change, r.seconds_modulus);
  else if (!r.modulus_exact)
    o += fmt::format("  ({}, {} iterations, tolerance {:.1e}; {:.3f} s)\n", r.modulus_method, r.modulus_iterations,
                     r.modulus_change, r.seconds_modulus);
  o += fmt::format("  ||Pi_W gamma P-bar||_W = {} (gamma = {}): {}\n",
                   c.bounded ? fmt::format("{:.12g}", c.modulus) : std::string("unbounded"), r.gamma,
                   c.bounded && c.modulus <= r.gamma * (1 + 1e-10) ? "a gamma-contraction" : "NOT a gamma-contraction");
  o += fmt::format("  spectral radius of Pi_W gamma P-bar = {:.12g}\n", c.spectral_radius);
  o += fmt::format("  projected iteration: {} after {} iterations, |iterated - direct| = {:.2e}\n",
                   r.beta_values.converged ? "converged" : "did NOT converge", r.beta_values.iterations,
                   r.beta_values.max_difference);
  o += "\nBeta values V_beta (fixed point of the projected iteration) and the W-closest fit G+B'D V-bar\n";
  for (int s = 0; s < sp.num_states(); ++s)
    o += fmt::format("  s = {:3d}   {:>14.8f}   {:>14.8f}\n", s, r.beta_values.direct[s], r.beta_values_least_squares[s]);
  o += "\nBeta Q-values: belief projection (eq. 18) | sampled critic fixed point (eq. 24) | difference\n";
  o += fmt::format("  {:>10}", "(s, a)");
  o += fmt::format("   {:>14}   {:>14}   {:>11}\n", "projected", "sampled", "difference");
  double max_diff = 0.0;
  for (int s = 0; s < sp.num_states(); ++s)
    for (int a = 0; a < sp.num_actions(); ++a) {
      const double p = r.beta_q_projected.direct(s, a);
      const double q = r.beta_q_sampled.q(s, a);
      const bool defined = r.beta_q_sampled.defined(s, a);
      if (defined) max_diff = std::max(max_diff, std::abs(p - q));
      o += fmt::format("  ({:3d}, {:2d})   {:>14.8f}   {:>14}   {:>11}\n", s, a, p,
                       defined ? fmt::format("{:.8f}", q) : std::string("undefined"),
                       defined ? fmt::format("{:+.2e}", q - p) : std::string("-"));
    }
  o += fmt::format("  largest difference: {:.3e}\n", max_diff);
  o += "\nResiduals\n";
  o += fmt::format("  equation (11): ||V-bar - B V_beta||_W       = {:.6e}\n", r.residual_w_norm);
  o += fmt::format("  projection:    ||V-bar - Pi_W V-bar||_W     = {:.6e}\n", r.projection_w_error);
  o += fmt::format("  equation (12): ||Q-bar - B Q_beta||_(W pi)  = {:.6e}\n", r.q_residual_w_norm);
  o += fmt::format("\nTime: {:.3f} s in all, of which {:.3f} s for the sampled fixed point\n", r.seconds_total,
                   r.seconds_sampled);
  return o;
}

}  // namespace bpql
