// Tabular learners in the CDMDP simulator: BPQL (equations (24) and (25) with tables), and
// the paper's baselines made tabular: augmented soft Q-learning, "normal" learning that
// ignores the delay, and a model-based agent in the spirit of Delayed-Q.
//
// All learners act on the augmented state s̄ the simulator exposes, learn from what a step
// delivers (StepOutcome) and can report the augmented policy π̄ (j x m) they act with, so
// that its true return can be computed exactly (policy_iteration.hpp). Randomness comes
// from the learner's own seeded Rng.
#pragma once

#include <Eigen/Dense>
#include <cstdint>
#include <functional>
#include <limits>
#include <memory>
#include <string>
#include <vector>

#include "bpql/delay/augmented.hpp"
#include "bpql/mdp/mdp.hpp"
#include "bpql/support/random.hpp"
#include "bpql/delay/simulator.hpp"
#include "bpql/support/status.hpp"

namespace bpql {

enum class LearnerKind { kBpql, kAugmented, kNormal, kModelBased, kAuxDelay };
const char* LearnerKindName(LearnerKind kind);
/// "bpql" | "augmented" | "normal" | "model-based" | "ad-ql"; InvalidArgument otherwise, its
/// message without an option's name (the caller's: --algo, --algos).
Status ParseLearnerKind(const std::string& text, LearnerKind* kind);
std::vector<LearnerKind> AllLearnerKinds();

/// Step size of the critic's N-th update of an entry (N = 0, 1, ...):
///   λ_N = scale * (offset / (offset + N))^exponent.
/// With 1/2 < exponent <= 1 the sums of λ diverge and of λ² converge (Robbins–Monro), so a
/// tabular critic trained on a stationary stream converges to its fixed point.
struct StepSizeSchedule {
  double scale = 1.0;
  double offset = 10.0;
  double exponent = 0.85;
  double operator()(std::int64_t n) const;
};

/// Temperature α of the soft targets and the softmax policies.
struct TemperatureOptions {
  double alpha = 0.05;        // fixed α >= 0, or the starting α when automatic
  bool automatic = false;     // SAC's tuning: log α ← log α - rate (H(π̄(·|s̄)) - target)
  double target_entropy = std::numeric_limits<double>::quiet_NaN();  // NaN: 0.5 log m
  double rate = 1e-3;
};

struct LearnerOptions {
  LearnerKind kind = LearnerKind::kBpql;
  TemperatureOptions temperature;
  StepSizeSchedule critic_step;
  /// BPQL's policy improvement: the rate η of the running mean M(s̄, ·) of Q_β(s_t, ·)
  /// over tuples with s̄_t = s̄ (see BpqlLearner).
  double policy_rate = 0.05;
  /// Evaluation mode (bpql, augmented and ad-ql): act with `fixed_policy` (j x m) and learn only
  /// the critic.
  bool evaluation_mode = false;
  RowMatrix fixed_policy;
  /// Behaviour exploration: with probability ε act uniformly instead of sampling π̄ (the
  /// learned and reported policy stay π̄). Soft targets make the critics off-policy, so this
  /// only widens what the samples cover; it keeps greedy-looking small-α softmax policies
  /// from locking in on an early estimate.
  double exploration = 0.0;
  /// Model-based: predict with transition counts (true) or the known model (false).
  bool counted_model = false;
  /// ad-ql: the auxiliary delay n (0 <= n <= d) of the critic's input (docs/aux-delay.md).
  int aux_delay = 0;
  std::uint64_t seed = 0;
};

/// Base class: one tabular agent.
class TabularLearner {
 public:
  virtual ~TabularLearner() = default;
  /// Samples a_t from π̄(·|s̄) for the augmented state the simulator exposes.
  virtual int Act(std::int64_t augmented_state) = 0;
  /// Learns from one step (each learner uses what it is entitled to see).
  virtual void Learn(const StepOutcome& outcome) = 0;
  /// The augmented policy π̄ (j x m) the agent acts with now.
  virtual RowMatrix AugmentedPolicy() const = 0;
  double alpha() const { return alpha_; }
  /// Critic updates so far.
  std::int64_t updates() const { return updates_; }
  LearnerKind kind() const { return options_.kind; }
  const AugmentedSpace& space() const { return space_; }

 protected:
  TabularLearner(const FiniteMdp& mdp, const AugmentedSpace& space, const LearnerOptions& options);
  /// p = softmax(v / α) over m actions (α = 0: uniform over the maximisers); log_p as well.
  void Softmax(const double* v, double* p, double* log_p) const;
  /// The augmented policy of a critic on augmented states: Softmax of each row of `q` (j x m).
  RowMatrix AugmentedSoftmaxPolicy(const RowMatrix& q) const;
  /// The augmented policy of a critic on states: Softmax of each row of `q` (n x m), each
  /// augmented state i acting by the row of state_of(i) (its observed state, or a predicted one).
  RowMatrix LiftedSoftmaxPolicy(const Eigen::MatrixXd& q, const std::function<int(std::int64_t)>& state_of) const;
  /// sum_a p(a) (q(a) - α log p(a)), terms with p = 0 left out: the soft state value.
  double SoftValue(const double* q, const double* p, const double* log_p) const;
  /// Automatic temperature step at a state whose policy has log-probabilities log_p.
  void TuneTemperature(const double* p, const double* log_p);
  /// π̄(·|s̄) and its logarithm for the learners on augmented states: the fixed policy in
  /// evaluation mode (from log_fixed_), otherwise softmax(learned(s̄, ·)/α).
  void AugmentedPolicyRow(const RowMatrix& learned, std::int64_t s_bar, double* p, double* log_p) const;
  /// Draws the behaviour action: uniform with probability ε, otherwise from p.
  int Sample(const double* p) {
    if (options_.exploration > 0.0 && rng_.Uniform() < options_.exploration)
      return static_cast<int>(rng_.UniformInt(static_cast<std::uint64_t>(m_)));
    return rng_.Categorical(p, m_);
  }

  const FiniteMdp& mdp_;
  AugmentedSpace space_;
  LearnerOptions options_;
  int n_, m_;
  double gamma_;
  double alpha_;
  double target_entropy_;
  std::int64_t updates_ = 0;
  Rng rng_;
  mutable std::vector<double> p_, log_p_, v_;  // scratch of size m
  RowMatrix log_fixed_;  // log π̄ of the fixed policy, set by learners that evaluate one
};

/// The policy of the learners whose critic does not see s̄ (bpql, ad-ql): the tabular minimiser
/// of equation (25), π̄(·|s̄) ∝ exp(E[Q(critic input, ·) | s̄_t = s̄] / α), with that conditional
/// mean kept as a running mean M(s̄, ·) (rate policy_rate) over the tuples; in evaluation mode
/// the fixed policy.
class MeanCriticPolicyLearner : public TabularLearner {
 public:
  int Act(std::int64_t augmented_state) override;
  RowMatrix AugmentedPolicy() const override;

 protected:
  MeanCriticPolicyLearner(const FiniteMdp& mdp, const AugmentedSpace& space, const LearnerOptions& options);
  /// M(s̄, ·) += η (Q(row, ·) - M(s̄, ·)), then the automatic temperature step at s̄ (learning
  /// mode only: the caller returns before it in evaluation mode).
  void ImprovePolicy(std::int64_t augmented_state, const Eigen::MatrixXd& q, Eigen::Index row);
  /// π̄(·|s̄) of the successor for the soft target, into p_ and log_p_.
  void PolicyAt(std::int64_t augmented_state) const { AugmentedPolicyRow(mean_q_, augmented_state, p_.data(), log_p_.data()); }
  /// Equation (24) on the critic's table q with visit counts `visits`: q(row, a_t) moves by
  /// the step size of its visit count towards r_t + γ sum_a' π̄(a'|s̄_{t+1})(q(next_row, a') -
  /// α log π̄(a'|s̄_{t+1})), π̄ of `transition`'s successor. BPQL's rows are hidden states,
  /// AD-QL's n-delayed augmented states.
  void CriticStep(const DelayedTransition& transition, Eigen::Index row, Eigen::Index next_row, Eigen::MatrixXd* q,
                  Eigen::Matrix<std::int64_t, Eigen::Dynamic, Eigen::Dynamic>* visits);

 private:
  RowMatrix mean_q_;  // M (j x m)
};

/// Tabular BPQL. The beta critic Q_β (n x m) is trained on Algorithm 1's tuples with the
/// sampled target of equation (24) (the table is its own target network):
///   Q_β(s_t, a_t) += λ_N [r_t + γ sum_a' π̄(a'|s̄_{t+1})(Q_β(s_{t+1}, a') - α log π̄(a'|s̄_{t+1})) - Q_β(s_t, a_t)].
/// Policy improvement (equation (25)): for a tabular π̄ the minimiser of
/// E_{(s̄_t, s_t)}[sum_a π̄(a|s̄_t)(α log π̄(a|s̄_t) - Q_β(s_t, a))] is, per s̄,
/// π̄(·|s̄) ∝ exp(E[Q_β(s_t, ·) | s̄_t = s̄] / α). The learner keeps that conditional mean as
/// a running mean M(s̄, ·) += η (Q_β(s_t, ·) - M(s̄, ·)) over the tuples and acts with
/// softmax(M(s̄, ·)/α). In evaluation mode π̄ is fixed and only Q_β learns; its limit is
/// the contract's beta_q_sampled for π̄ (continuing simulator, stationary stream).
class BpqlLearner : public MeanCriticPolicyLearner {
 public:
  BpqlLearner(const FiniteMdp& mdp, const AugmentedSpace& space, const LearnerOptions& options);
  void Learn(const StepOutcome& outcome) override;
  const Eigen::MatrixXd& beta_q() const { return q_; }
  /// Updates of each (s, a): 0 marks a pair never visited.
  const Eigen::Matrix<std::int64_t, Eigen::Dynamic, Eigen::Dynamic>& visits() const { return visits_; }

 private:
  Eigen::MatrixXd q_;
  Eigen::Matrix<std::int64_t, Eigen::Dynamic, Eigen::Dynamic> visits_;
};

/// Tabular AD-QL: BPQL with the critic on the n-delayed augmented state ȳ_t = (x_{t-n},
/// u_{t-n..t-1}) instead of x_t (docs/aux-delay.md, section 4), the tabular form of AD-RL's
/// auxiliary critic. Q_n (j_n x m, contract order of the delay-n space) is trained on the
/// tuples with the target of equation (24) written on ȳ:
///   Q_n(ȳ_τ, u) += λ_N [r + γ Σ_a' π̄(a'|s̄_{τ+1})(Q_n(ȳ_{τ+1}, a') - α log π̄(a'|s̄_{τ+1})) - Q_n(ȳ_τ, u)].
/// ȳ_τ is formed in hindsight: its state x_{τ+d-n} is the hidden state of the tuple n steps
/// earlier, its actions the last n of s̄_τ; so the first n tuples of an episode train nothing.
/// The policy is improved as BPQL's, from the running mean of Q_n(ȳ_τ, ·) over tuples with
/// s̄_τ = s̄ (E[Q_n(ȳ, ·) | s̄] = B_n Q_n, the improvement of AuxPolicyIteration). n = 0 is
/// BpqlLearner update for update (tested); in evaluation mode the limit is the sampled
/// n-critic of SolveAuxBetaQSampled, and at n = d the augmented Q̄.
class AuxDelayLearner : public MeanCriticPolicyLearner {
 public:
  AuxDelayLearner(const FiniteMdp& mdp, const AugmentedSpace& space, const LearnerOptions& options);
  void Learn(const StepOutcome& outcome) override;
  /// Q_n, j_n x m.
  const Eigen::MatrixXd& aux_q() const { return q_; }
  /// Updates of each (ȳ, a): 0 marks a pair never visited.
  const Eigen::Matrix<std::int64_t, Eigen::Dynamic, Eigen::Dynamic>& visits() const { return visits_; }
  int aux_delay() const { return aux_; }

 private:
  int aux_;
  std::int64_t window_count_;  // m^n: the action windows of ȳ
  Eigen::MatrixXd q_;
  Eigen::Matrix<std::int64_t, Eigen::Dynamic, Eigen::Dynamic> visits_;
  std::vector<int> recent_states_;  // ring of the last n + 1 tuples' hidden states, by τ mod (n + 1)
  std::int64_t next_tau_ = 0;       // τ the next tuple must have to continue the run
  std::int64_t run_start_ = 0;      // τ of the first tuple of the current unbroken run
};

/// Augmented soft Q-learning: a table Q̄ (j x m) trained on (s̄_t, a_t, r_t, s̄_{t+1}) with
/// the target of equation (26); the policy is its exact minimiser of (27),
/// π̄(·|s̄) = softmax(Q̄(s̄, ·)/α). Evaluation mode keeps a fixed π̄.
class AugmentedLearner : public TabularLearner {
 public:
  AugmentedLearner(const FiniteMdp& mdp, const AugmentedSpace& space, const LearnerOptions& options);
  int Act(std::int64_t augmented_state) override;
  void Learn(const StepOutcome& outcome) override;
  RowMatrix AugmentedPolicy() const override;
  const RowMatrix& augmented_q() const { return q_; }

 private:
  RowMatrix q_;
  Eigen::Matrix<std::int64_t, Eigen::Dynamic, Eigen::Dynamic> visits_;
};

/// "Normal" learning that ignores the delay: soft Q-learning on Q(o, a) (n x m) over the
/// newest observed state o_t = x_{t-d_o}, with the naive tuple (o_t, a_t, r delivered at
/// t, o_{t+1}); acts with softmax(Q(o_t, ·)/α). As an augmented policy:
/// π̄(a|s̄) = π(a|state of s̄).
class NormalLearner : public TabularLearner {
 public:
  NormalLearner(const FiniteMdp& mdp, const AugmentedSpace& space, const LearnerOptions& options);
  int Act(std::int64_t augmented_state) override;
  void Learn(const StepOutcome& outcome) override;
  RowMatrix AugmentedPolicy() const override;
  const Eigen::MatrixXd& q() const { return q_; }

 private:
  Eigen::MatrixXd q_;
  Eigen::Matrix<std::int64_t, Eigen::Dynamic, Eigen::Dynamic> visits_;
};

/// Model-based, in the spirit of Delayed-Q: soft Q-learning of Q(s, a) on the TRUE tuples
/// (x_{τ+d}, u_{τ+d}, r, x_{τ+d+1}), acting with softmax(Q(ŝ, ·)/α) at the predicted current
/// state ŝ = argmax_s b̂(s̄)[s], the belief propagated d times through the known model P_a
/// or the counted one P̂_a (transition counts of the true tuples; uniform rows while a pair
/// is unseen).
class ModelBasedLearner : public TabularLearner {
 public:
  ModelBasedLearner(const FiniteMdp& mdp, const AugmentedSpace& space, const LearnerOptions& options);
  int Act(std::int64_t augmented_state) override;
  void Learn(const StepOutcome& outcome) override;
  RowMatrix AugmentedPolicy() const override;
  const Eigen::MatrixXd& q() const { return q_; }
  /// ŝ for s̄ under the current model.
  int PredictState(std::int64_t augmented_state) const;

 private:
  Eigen::MatrixXd q_;
  Eigen::Matrix<std::int64_t, Eigen::Dynamic, Eigen::Dynamic> visits_;
  std::vector<Eigen::MatrixXd> counts_;  // per action, n x n (counted model only)
  Eigen::MatrixXd row_totals_;           // n x m
  mutable Eigen::VectorXd belief_, next_belief_;
};

/// Builds the learner of `options.kind`. Checks the options: α >= 0 (and > 0 when
/// automatic), schedule and rates positive, a fixed policy (validated) only for bpql,
/// augmented and ad-ql, 0 <= aux_delay <= d (and 0 for the other learners).
Status MakeLearner(const FiniteMdp& mdp, const AugmentedSpace& space, const LearnerOptions& options,
                   std::unique_ptr<TabularLearner>* learner);

/// The W-weighted distance between two beta Q tables, in the norm the belief projection
/// of Q-values is defined in (weight ρ(s̄) π̄(a|s̄) on the pair (s̄, a)):
///   ||B (Q1 - Q2)||_{W π̄} = sqrt( sum_s̄ ρ(s̄) sum_a π̄(a|s̄) (b(s̄)ᵀ (Q1 - Q2)(·, a))² ).
/// NaN entries (undefined pairs of beta_q_sampled) count as no difference; they carry no
/// weight when ρ is stationary for π̄.
double BetaQWDistance(const RowMatrix& belief, const Eigen::VectorXd& weights, const RowMatrix& policy,
                      const Eigen::MatrixXd& q1, const Eigen::MatrixXd& q2);
/// max |Q1 - Q2| over entries where both are finite.
double MaxAbsDifference(const Eigen::MatrixXd& q1, const Eigen::MatrixXd& q2);

struct TrainingOptions {
  std::int64_t steps = 0;
  SimulatorOptions simulator;
  /// Call `on_report(step, learner)` every `report_every` steps (0: never) and after the last.
  std::int64_t report_every = 0;
  std::function<Status(std::int64_t, const TabularLearner&)> on_report;
};

/// Runs the learner in a fresh simulator for `steps` steps (resetting at each horizon).
/// The simulator's total delay must be the learner's augmented delay.
Status Train(const FiniteMdp& mdp, const TrainingOptions& options, TabularLearner* learner);

}  // namespace bpql
