#include "bpql/tabular/tabular_learners.hpp"

#include <fmt/format.h>

#include <algorithm>
#include <cmath>

#include "bpql/delay/policy.hpp"

namespace bpql {

const char* LearnerKindName(LearnerKind kind) {
  switch (kind) {
    case LearnerKind::kBpql: return "bpql";
    case LearnerKind::kAugmented: return "augmented";
    case LearnerKind::kNormal: return "normal";
    case LearnerKind::kModelBased: return "model-based";
    case LearnerKind::kAuxDelay: return "ad-ql";
  }
  return "?";
}

Status ParseLearnerKind(const std::string& text, LearnerKind* kind) {
  for (LearnerKind k : AllLearnerKinds())
    if (text == LearnerKindName(k)) {
      *kind = k;
      return Status::Ok();
    }
  return Status::InvalidArgument(
      fmt::format("'{}' is not bpql, augmented, normal, model-based or ad-ql", text));
}

std::vector<LearnerKind> AllLearnerKinds() {
  return {LearnerKind::kBpql, LearnerKind::kAugmented, LearnerKind::kNormal, LearnerKind::kModelBased,
          LearnerKind::kAuxDelay};
}

double StepSizeSchedule::operator()(std::int64_t n) const {
  return scale * std::pow(offset / (offset + static_cast<double>(n)), exponent);
}

// ---------------------------------------------------------------------------------------
// TabularLearner

TabularLearner::TabularLearner(const FiniteMdp& mdp, const AugmentedSpace& space, const LearnerOptions& options)
    : mdp_(mdp),
      space_(space),
      options_(options),
      n_(mdp.num_states),
      m_(mdp.num_actions),
      gamma_(mdp.discount),
      alpha_(options.temperature.alpha),
      rng_(options.seed ^ 0x6c8e9cf570932bd5ULL),
      p_(static_cast<std::size_t>(mdp.num_actions)),
      log_p_(static_cast<std::size_t>(mdp.num_actions)),
      v_(static_cast<std::size_t>(mdp.num_actions)) {
  target_entropy_ = std::isnan(options.temperature.target_entropy) ? 0.5 * std::log(static_cast<double>(m_))
                                                                     : options.temperature.target_entropy;
}

void TabularLearner::AugmentedPolicyRow(const RowMatrix& learned, std::int64_t s_bar, double* p, double* log_p) const {
  if (options_.evaluation_mode) {
    for (int a = 0; a < m_; ++a) {
      p[a] = options_.fixed_policy(s_bar, a);
      log_p[a] = log_fixed_(s_bar, a);
    }
    return;
  }
  Softmax(&learned(s_bar, 0), p, log_p);
}

void TabularLearner::Softmax(const double* v, double* p, double* log_p) const {
  double top = v[0];
  for (int a = 1; a < m_; ++a) top = std::max(top, v[a]);
  if (alpha_ <= 0.0) {
    int ties = 0;
    for (int a = 0; a < m_; ++a) ties += v[a] == top;
    for (int a = 0; a < m_; ++a) {
      p[a] = v[a] == top ? 1.0 / ties : 0.0;
      log_p[a] = v[a] == top ? -std::log(static_cast<double>(ties)) : -INFINITY;
    }
    return;
  }
  double total = 0.0;
  for (int a = 0; a < m_; ++a) total += std::exp((v[a] - top) / alpha_);
  const double log_total = std::log(total);
  for (int a = 0; a < m_; ++a) {
    log_p[a] = (v[a] - top) / alpha_ - log_total;
    p[a] = std::exp(log_p[a]);
  }
}

RowMatrix TabularLearner::AugmentedSoftmaxPolicy(const RowMatrix& q) const {
  RowMatrix policy(space_.size(), m_);
  std::vector<double> log_p(static_cast<std::size_t>(m_));
  for (std::int64_t i = 0; i < space_.size(); ++i) Softmax(&q(i, 0), &policy(i, 0), log_p.data());
  return policy;
}

RowMatrix TabularLearner::LiftedSoftmaxPolicy(const Eigen::MatrixXd& q,
                                              const std::function<int(std::int64_t)>& state_of) const {
  Eigen::MatrixXd state_policy(n_, m_);
  std::vector<double> v(static_cast<std::size_t>(m_)), p(v.size()), log_p(v.size());
  for (int s = 0; s < n_; ++s) {
    for (int a = 0; a < m_; ++a) v[static_cast<std::size_t>(a)] = q(s, a);
    Softmax(v.data(), p.data(), log_p.data());
    for (int a = 0; a < m_; ++a) state_policy(s, a) = p[static_cast<std::size_t>(a)];
  }
  RowMatrix policy(space_.size(), m_);
  for (std::int64_t i = 0; i < space_.size(); ++i) policy.row(i) = state_policy.row(state_of(i));
  return policy;
}

double TabularLearner::SoftValue(const double* q, const double* p, const double* log_p) const {
  double value = 0.0;
  for (int a = 0; a < m_; ++a)
    if (p[a] > 0.0) value += p[a] * (q[a] - alpha_ * log_p[a]);
  return value;
}

void TabularLearner::TuneTemperature(const double* p, const double* log_p) {
  if (!options_.temperature.automatic || options_.evaluation_mode) return;
  double entropy = 0.0;
  for (int a = 0; a < m_; ++a)
    if (p[a] > 0.0) entropy -= p[a] * log_p[a];
  // Gradient of α (H - target) in log α, without the α factor (as SAC implementations do).
  alpha_ = std::exp(std::log(alpha_) - options_.temperature.rate * (entropy - target_entropy_));
}

namespace {

// log π̄ of a fixed policy, -inf where π̄ = 0.
RowMatrix LogPolicy(const RowMatrix& policy) {
  RowMatrix out(policy.rows(), policy.cols());
  for (Eigen::Index i = 0; i < policy.rows(); ++i)
    for (Eigen::Index a = 0; a < policy.cols(); ++a)
      out(i, a) = policy(i, a) > 0.0 ? std::log(policy(i, a)) : -INFINITY;
  return out;
}

}  // namespace

// ---------------------------------------------------------------------------------------
// BPQL

MeanCriticPolicyLearner::MeanCriticPolicyLearner(const FiniteMdp& mdp, const AugmentedSpace& space,
                                                 const LearnerOptions& options)
    : TabularLearner(mdp, space, options) {
  if (options_.evaluation_mode) {
    log_fixed_ = LogPolicy(options_.fixed_policy);
  } else {
    mean_q_ = RowMatrix::Zero(space.size(), m_);
  }
}

int MeanCriticPolicyLearner::Act(std::int64_t augmented_state) {
  PolicyAt(augmented_state);
  return Sample(p_.data());
}

void MeanCriticPolicyLearner::ImprovePolicy(std::int64_t augmented_state, const Eigen::MatrixXd& q, Eigen::Index row) {
  const double eta = options_.policy_rate;
  for (int a = 0; a < m_; ++a) mean_q_(augmented_state, a) += eta * (q(row, a) - mean_q_(augmented_state, a));
  if (options_.temperature.automatic) {
    PolicyAt(augmented_state);
    TuneTemperature(p_.data(), log_p_.data());
  }
}

void MeanCriticPolicyLearner::CriticStep(const DelayedTransition& tr, Eigen::Index row, Eigen::Index next_row,
                                         Eigen::MatrixXd* q,
                                         Eigen::Matrix<std::int64_t, Eigen::Dynamic, Eigen::Dynamic>* visits) {
  PolicyAt(tr.next_augmented_state);
  for (int a = 0; a < m_; ++a) v_[static_cast<std::size_t>(a)] = (*q)(next_row, a);
  const double target = tr.reward + gamma_ * SoftValue(v_.data(), p_.data(), log_p_.data());
  std::int64_t& count = (*visits)(row, tr.action);
  (*q)(row, tr.action) += options_.critic_step(count) * (target - (*q)(row, tr.action));
  ++count;
  ++updates_;
}

RowMatrix MeanCriticPolicyLearner::AugmentedPolicy() const {
  if (options_.evaluation_mode) return options_.fixed_policy;
  return AugmentedSoftmaxPolicy(mean_q_);
}

BpqlLearner::BpqlLearner(const FiniteMdp& mdp, const AugmentedSpace& space, const LearnerOptions& options)
    : MeanCriticPolicyLearner(mdp, space, options),
      q_(Eigen::MatrixXd::Zero(n_, m_)),
      visits_(Eigen::Matrix<std::int64_t, Eigen::Dynamic, Eigen::Dynamic>::Zero(n_, m_)) {}

void BpqlLearner::Learn(const StepOutcome& outcome) {
  if (!outcome.has_transition) return;
  const DelayedTransition& tr = outcome.transition;
  // Equation (24): the successor's soft value under π̄(·|s̄_{t+1}) with Q_β at s_{t+1}.
  CriticStep(tr, tr.state, tr.next_state, &q_, &visits_);
  if (options_.evaluation_mode) return;
  // Equation (25), tabular: track E[Q_β(s_t, ·) | s̄_t] and act with its softmax.
  ImprovePolicy(tr.augmented_state, q_, tr.state);
}

// ---------------------------------------------------------------------------------------
// AD-QL: BPQL's updates with the critic on the n-delayed augmented state

namespace {

std::int64_t WindowCount(int m, int n) {
  std::int64_t count = 1;
  for (int i = 0; i < n; ++i) count *= m;
  return count;
}

}  // namespace

AuxDelayLearner::AuxDelayLearner(const FiniteMdp& mdp, const AugmentedSpace& space, const LearnerOptions& options)
    : MeanCriticPolicyLearner(mdp, space, options),
      aux_(options.aux_delay),
      window_count_(WindowCount(m_, options.aux_delay)),
      q_(Eigen::MatrixXd::Zero(static_cast<Eigen::Index>(n_ * window_count_), m_)),
      visits_(Eigen::Matrix<std::int64_t, Eigen::Dynamic, Eigen::Dynamic>::Zero(
          static_cast<Eigen::Index>(n_ * window_count_), m_)),
      recent_states_(static_cast<std::size_t>(options.aux_delay) + 1, 0) {}

void AuxDelayLearner::Learn(const StepOutcome& outcome) {
  if (!outcome.has_transition) return;
  const DelayedTransition& tr = outcome.transition;
  // The ring holds the hidden states of tuples τ-n..τ of one unbroken run of this episode;
  // a tuple out of sequence (a new episode) starts the run again.
  if (tr.tau != next_tau_) run_start_ = tr.tau;
  next_tau_ = tr.tau + 1;
  const std::size_t slots = recent_states_.size();
  recent_states_[static_cast<std::size_t>(tr.tau) % slots] = tr.state;
  if (tr.tau - run_start_ < aux_) return;  // x_{τ+d-n} not seen in this run yet
  // ȳ_τ = (x_{τ+d-n}, last n actions of s̄_τ); ȳ_{τ+1} = (x_{τ+1+d-n}, last n of s̄_{τ+1}).
  // The hidden state of tuple τ' is x_{τ'+d}, so x_{τ+d-n} is tuple τ-n's and x_{τ+1+d-n}
  // tuple τ+1-n's (this one's successor x_{τ+d+1} at n = 0).
  const int y = aux_ == 0 ? tr.state : recent_states_[static_cast<std::size_t>(tr.tau - aux_) % slots];
  const int next_y = aux_ == 0 ? tr.next_state : recent_states_[static_cast<std::size_t>(tr.tau + 1 - aux_) % slots];
  const std::int64_t aux_state = y * window_count_ + tr.augmented_state % window_count_;
  const std::int64_t next_aux_state = next_y * window_count_ + tr.next_augmented_state % window_count_;
  CriticStep(tr, aux_state, next_aux_state, &q_, &visits_);
  if (options_.evaluation_mode) return;
  // Track E[Q_n(ȳ_τ, ·) | s̄_τ] (B_n Q_n) and act with its softmax, as BPQL does with n = 0.
  ImprovePolicy(tr.augmented_state, q_, aux_state);
}

// ---------------------------------------------------------------------------------------
// Augmented soft Q-learning

AugmentedLearner::AugmentedLearner(const FiniteMdp& mdp, const AugmentedSpace& space, const LearnerOptions& options)
    : TabularLearner(mdp, space, options),
      q_(RowMatrix::Zero(space.size(), m_)),
      visits_(Eigen::Matrix<std::int64_t, Eigen::Dynamic, Eigen::Dynamic>::Zero(space.size(), m_)) {
  if (options_.evaluation_mode) log_fixed_ = LogPolicy(options_.fixed_policy);
}

int AugmentedLearner::Act(std::int64_t augmented_state) {
  AugmentedPolicyRow(q_, augmented_state, p_.data(), log_p_.data());
  return Sample(p_.data());
}

void AugmentedLearner::Learn(const StepOutcome& outcome) {
  if (!outcome.has_transition) return;
  const DelayedTransition& tr = outcome.transition;
  AugmentedPolicyRow(q_, tr.next_augmented_state, p_.data(), log_p_.data());
  const double target = tr.reward + gamma_ * SoftValue(&q_(tr.next_augmented_state, 0), p_.data(), log_p_.data());
  std::int64_t& visits = visits_(tr.augmented_state, tr.action);
  q_(tr.augmented_state, tr.action) += options_.critic_step(visits) * (target - q_(tr.augmented_state, tr.action));
  ++visits;
  ++updates_;
  if (options_.temperature.automatic && !options_.evaluation_mode) {
    AugmentedPolicyRow(q_, tr.augmented_state, p_.data(), log_p_.data());
    TuneTemperature(p_.data(), log_p_.data());
  }
}

RowMatrix AugmentedLearner::AugmentedPolicy() const {
  if (options_.evaluation_mode) return options_.fixed_policy;
  return AugmentedSoftmaxPolicy(q_);
}

// ---------------------------------------------------------------------------------------
// Normal (delay-ignoring) learning

NormalLearner::NormalLearner(const FiniteMdp& mdp, const AugmentedSpace& space, const LearnerOptions& options)
    : TabularLearner(mdp, space, options),
      q_(Eigen::MatrixXd::Zero(n_, m_)),
      visits_(Eigen::Matrix<std::int64_t, Eigen::Dynamic, Eigen::Dynamic>::Zero(n_, m_)) {}

int NormalLearner::Act(std::int64_t augmented_state) {
  // The state of s̄_t is x_{t-d_o}, the newest observation: all this agent looks at.
  const int o = space_.StateOf(augmented_state);
  for (int a = 0; a < m_; ++a) v_[static_cast<std::size_t>(a)] = q_(o, a);
  Softmax(v_.data(), p_.data(), log_p_.data());
  return Sample(p_.data());
}

void NormalLearner::Learn(const StepOutcome& outcome) {
  if (!outcome.decided || outcome.observed_before < 0 || outcome.observed_after < 0 || !outcome.reward_delivered)
    return;
  const int o = outcome.observed_before, a_t = outcome.action, o_next = outcome.observed_after;
  for (int a = 0; a < m_; ++a) v_[static_cast<std::size_t>(a)] = q_(o_next, a);
  Softmax(v_.data(), p_.data(), log_p_.data());
  const double target = outcome.delivered_reward + gamma_ * SoftValue(v_.data(), p_.data(), log_p_.data());
  std::int64_t& visits = visits_(o, a_t);
  q_(o, a_t) += options_.critic_step(visits) * (target - q_(o, a_t));
  ++visits;
  ++updates_;
  if (options_.temperature.automatic) {
    for (int a = 0; a < m_; ++a) v_[static_cast<std::size_t>(a)] = q_(o, a);
    Softmax(v_.data(), p_.data(), log_p_.data());
    TuneTemperature(p_.data(), log_p_.data());
  }
}

RowMatrix NormalLearner::AugmentedPolicy() const {
  return LiftedSoftmaxPolicy(q_, [this](std::int64_t i) { return space_.StateOf(i); });
}

// ---------------------------------------------------------------------------------------
// Model-based (Delayed-Q-like)

ModelBasedLearner::ModelBasedLearner(const FiniteMdp& mdp, const AugmentedSpace& space, const LearnerOptions& options)
    : TabularLearner(mdp, space, options),
      q_(Eigen::MatrixXd::Zero(n_, m_)),
      visits_(Eigen::Matrix<std::int64_t, Eigen::Dynamic, Eigen::Dynamic>::Zero(n_, m_)),
      row_totals_(Eigen::MatrixXd::Zero(n_, m_)),
      belief_(n_),
      next_belief_(n_) {
  if (options_.counted_model) counts_.assign(static_cast<std::size_t>(m_), Eigen::MatrixXd::Zero(n_, n_));
}

int ModelBasedLearner::PredictState(std::int64_t augmented_state) const {
  belief_.setZero();
  belief_[space_.StateOf(augmented_state)] = 1.0;
  const std::int64_t window = space_.WindowOf(augmented_state);
  const int d = space_.delay();
  std::int64_t weight = space_.num_windows();
  for (int k = 0; k < d; ++k) {
    weight /= m_;
    const int a = static_cast<int>((window / weight) % m_);  // a_{k+1}, oldest first
    next_belief_.setZero();
    if (options_.counted_model) {
      for (int s = 0; s < n_; ++s) {
        if (belief_[s] == 0.0) continue;
        const double total = row_totals_(s, a);
        if (total == 0.0) {
          next_belief_.array() += belief_[s] / n_;
        } else {
          next_belief_ += (belief_[s] / total) * counts_[static_cast<std::size_t>(a)].row(s).transpose();
        }
      }
    } else {
      for (int s = 0; s < n_; ++s) {
        if (belief_[s] == 0.0) continue;
        for (SparseRowMatrix::InnerIterator it(mdp_.P(a), s); it; ++it) next_belief_[it.col()] += belief_[s] * it.value();
      }
    }
    belief_.swap(next_belief_);
  }
  Eigen::Index best;
  belief_.maxCoeff(&best);
  return static_cast<int>(best);
}

int ModelBasedLearner::Act(std::int64_t augmented_state) {
  const int s = PredictState(augmented_state);
  for (int a = 0; a < m_; ++a) v_[static_cast<std::size_t>(a)] = q_(s, a);
  Softmax(v_.data(), p_.data(), log_p_.data());
  return Sample(p_.data());
}

void ModelBasedLearner::Learn(const StepOutcome& outcome) {
  if (!outcome.has_transition) return;
  const DelayedTransition& tr = outcome.transition;
  if (options_.counted_model) {
    counts_[static_cast<std::size_t>(tr.action)](tr.state, tr.next_state) += 1.0;
    row_totals_(tr.state, tr.action) += 1.0;
  }
  // Plain soft Q-learning on the true tuple (s_t, a_t, r_t, s_{t+1}).
  for (int a = 0; a < m_; ++a) v_[static_cast<std::size_t>(a)] = q_(tr.next_state, a);
  Softmax(v_.data(), p_.data(), log_p_.data());
  const double target = tr.reward + gamma_ * SoftValue(v_.data(), p_.data(), log_p_.data());
  std::int64_t& visits = visits_(tr.state, tr.action);
  q_(tr.state, tr.action) += options_.critic_step(visits) * (target - q_(tr.state, tr.action));
  ++visits;
  ++updates_;
  if (options_.temperature.automatic) {
    for (int a = 0; a < m_; ++a) v_[static_cast<std::size_t>(a)] = q_(tr.state, a);
    Softmax(v_.data(), p_.data(), log_p_.data());
    TuneTemperature(p_.data(), log_p_.data());
  }
}

RowMatrix ModelBasedLearner::AugmentedPolicy() const {
  return LiftedSoftmaxPolicy(q_, [this](std::int64_t i) { return PredictState(i); });
}

// ---------------------------------------------------------------------------------------

Status MakeLearner(const FiniteMdp& mdp, const AugmentedSpace& space, const LearnerOptions& options,
                   std::unique_ptr<TabularLearner>* learner) {
  const TemperatureOptions& t = options.temperature;
  if (!(t.alpha >= 0.0) || !std::isfinite(t.alpha))
    return Status::InvalidArgument(fmt::format("--alpha: {} must be finite and >= 0", t.alpha));
  if (t.automatic && !(t.alpha > 0.0))
    return Status::InvalidArgument("--alpha: automatic tuning needs a starting alpha > 0");
  if (t.automatic && !(t.rate > 0.0 && std::isfinite(t.rate)))
    return Status::InvalidArgument(fmt::format("--alpha-rate: {} must be finite and positive", t.rate));
  const double max_entropy = std::log(static_cast<double>(mdp.num_actions));
  if (!std::isnan(t.target_entropy) && !(std::isfinite(t.target_entropy) && t.target_entropy < max_entropy))
    return Status::InvalidArgument(fmt::format(
        "--target-entropy: {} must be finite and below log m = {:.6g} (no policy over {} actions has more entropy)",
        t.target_entropy, max_entropy, mdp.num_actions));
  const StepSizeSchedule& s = options.critic_step;
  // Robbins-Monro needs exponent in (1/2, 1]: the step sizes' sum diverges, their squares' converges.
  if (!(s.scale > 0.0 && s.scale <= 1.0))
    return Status::InvalidArgument(fmt::format("--step-scale: {} is not in (0, 1]", s.scale));
  if (!(s.offset > 0.0 && std::isfinite(s.offset)))
    return Status::InvalidArgument(fmt::format("--step-offset: {} must be finite and positive", s.offset));
  if (!(s.exponent > 0.5 && s.exponent <= 1.0))
    return Status::InvalidArgument(fmt::format("--step-exponent: {} is not in (1/2, 1]", s.exponent));
  if (!(options.policy_rate > 0.0 && options.policy_rate <= 1.0))
    return Status::InvalidArgument(fmt::format("policy rate {} is not in (0, 1]", options.policy_rate));
  if (!(options.exploration >= 0.0 && options.exploration <= 1.0))
    return Status::InvalidArgument(fmt::format("--exploration: {} is not in [0, 1]", options.exploration));
  if (options.evaluation_mode && options.exploration > 0.0)
    return Status::InvalidArgument("--exploration: evaluation mode acts with the fixed policy only");
  if (options.kind == LearnerKind::kAuxDelay) {
    if (options.aux_delay < 0 || options.aux_delay > space.delay())
      return Status::InvalidArgument(
          fmt::format("--aux-delay: {} is not in 0..{} (the delay)", options.aux_delay, space.delay()));
  } else if (options.aux_delay != 0) {
    return Status::InvalidArgument(
        fmt::format("--aux-delay: only for ad-ql, not {}", LearnerKindName(options.kind)));
  }
  if (options.evaluation_mode) {
    if (options.kind != LearnerKind::kBpql && options.kind != LearnerKind::kAugmented &&
        options.kind != LearnerKind::kAuxDelay)
      return Status::InvalidArgument(fmt::format("--policy: evaluation mode is for bpql, augmented and ad-ql, not {}",
                                                 LearnerKindName(options.kind)));
    BPQL_RETURN_IF_ERROR(ValidatePolicy(options.fixed_policy, space, "--policy"));
  }
  switch (options.kind) {
    case LearnerKind::kBpql: *learner = std::make_unique<BpqlLearner>(mdp, space, options); break;
    case LearnerKind::kAugmented: *learner = std::make_unique<AugmentedLearner>(mdp, space, options); break;
    case LearnerKind::kNormal: *learner = std::make_unique<NormalLearner>(mdp, space, options); break;
    case LearnerKind::kModelBased: *learner = std::make_unique<ModelBasedLearner>(mdp, space, options); break;
    case LearnerKind::kAuxDelay: *learner = std::make_unique<AuxDelayLearner>(mdp, space, options); break;
  }
  return Status::Ok();
}

double BetaQWDistance(const RowMatrix& belief, const Eigen::VectorXd& weights, const RowMatrix& policy,
                      const Eigen::MatrixXd& q1, const Eigen::MatrixXd& q2) {
  const Eigen::MatrixXd diff = (q1 - q2).unaryExpr([](double x) { return std::isfinite(x) ? x : 0.0; });
  const RowMatrix projected = belief * diff;  // j x m: b(s̄)ᵀ ΔQ(·, a)
  double total = 0.0;
  for (Eigen::Index i = 0; i < belief.rows(); ++i) {
    if (weights[i] == 0.0) continue;
    double row = 0.0;
    for (Eigen::Index a = 0; a < policy.cols(); ++a) row += policy(i, a) * projected(i, a) * projected(i, a);
    total += weights[i] * row;
  }
  return std::sqrt(total);
}

double MaxAbsDifference(const Eigen::MatrixXd& q1, const Eigen::MatrixXd& q2) {
  double worst = 0.0;
  for (Eigen::Index i = 0; i < q1.rows(); ++i)
    for (Eigen::Index a = 0; a < q1.cols(); ++a)
      if (std::isfinite(q1(i, a)) && std::isfinite(q2(i, a))) worst = std::max(worst, std::abs(q1(i, a) - q2(i, a)));
  return worst;
}

Status Train(const FiniteMdp& mdp, const TrainingOptions& options, TabularLearner* learner) {
  if (options.steps < 0) return Status::InvalidArgument(fmt::format("--steps: {} is negative", options.steps));
  if (options.simulator.total_delay() != learner->space().delay())
    return Status::InvalidArgument(fmt::format("the simulator's total delay {} is not the learner's delay {}",
                                               options.simulator.total_delay(), learner->space().delay()));
  DelayedEnvironment env;
  BPQL_RETURN_IF_ERROR(DelayedEnvironment::Create(mdp, options.simulator, &env));
  StepOutcome outcome;
  for (std::int64_t step = 1; step <= options.steps; ++step) {
    if (env.episode_done()) env.Reset();
    const int action = env.NeedsDecision() ? learner->Act(env.CurrentAugmentedState()) : -1;
    BPQL_RETURN_IF_ERROR(env.Step(action, &outcome));
    learner->Learn(outcome);
    if (options.on_report && options.report_every > 0 && step % options.report_every == 0 && step != options.steps)
      BPQL_RETURN_IF_ERROR(options.on_report(step, *learner));
  }
  if (options.on_report) BPQL_RETURN_IF_ERROR(options.on_report(options.steps, *learner));
  return Status::Ok();
}

}  // namespace bpql
