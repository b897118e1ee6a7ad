#include "bpql/tabular/learn_experiment.hpp"

#include <charconv>
#include <cmath>
#include <sstream>

#include <fmt/format.h>

#include "bpql/delay/augmented.hpp"
#include "bpql/delay/policy.hpp"
#include "bpql/delay/simulator.hpp"
#include "bpql/solvers/policy_iteration.hpp"
#include "bpql/verify/verify_request.hpp"

namespace bpql {

namespace {

struct Distances {
  double max_sampled = 0, w_sampled = 0, max_projected = 0, w_projected = 0;
};

// The document's run and return keys (bpql-learn/1), before what the learner learned.
void StartLearnDocument(const FiniteMdp& mdp, const TrainingOptions& to, const LearnerOptions& lo, double alpha,
                        const TabularLearner& learner, LearnExperimentResult* result) {
  LearnExperimentResult& out = *result;
  const int d = to.simulator.total_delay();
  const bool evaluation = lo.evaluation_mode;
  nlohmann::json& doc = out.document;
  doc = nlohmann::json();
  doc["format"] = "bpql-learn/1";
  doc["mdp_name"] = mdp.name;
  doc["num_states"] = mdp.num_states;
  doc["num_actions"] = mdp.num_actions;
  doc["observation_delay"] = to.simulator.observation_delay;
  doc["action_delay"] = to.simulator.action_delay;
  doc["delay"] = d;
  doc["discount"] = mdp.discount;
  doc["algo"] = LearnerKindName(lo.kind);
  doc["evaluation_mode"] = evaluation;
  doc["steps"] = to.steps;
  doc["seed"] = lo.seed;
  doc["updates"] = learner.updates();
  doc["alpha"] = alpha;
  doc["final_alpha"] = learner.alpha();
  doc["return"] = out.final_return;
  doc["optimal_return"] = out.optimal_return;
  doc["uniform_return"] = out.uniform_return;
}

// The learned beta Q's distances to both fixed points: max |.| and the W distance.
Distances BpqlDistances(const BpqlLearner& b, const VerifyResult& exact, const RowMatrix& belief,
                        const RowMatrix& fixed_policy) {
  Distances dist;
  const Eigen::MatrixXd& sampled = exact.beta_q_sampled.q;
  const Eigen::MatrixXd& projected = exact.beta_q_projected.direct;
  const Eigen::VectorXd& rho = exact.weights;
  dist.max_sampled = MaxAbsDifference(b.beta_q(), sampled);
  dist.max_projected = MaxAbsDifference(b.beta_q(), projected);
  dist.w_sampled = BetaQWDistance(belief, rho, fixed_policy, b.beta_q(), sampled);
  dist.w_projected = BetaQWDistance(belief, rho, fixed_policy, b.beta_q(), projected);
  return dist;
}

// What the learner learned, in the document and the result: BPQL's beta Q and visits (and in
// evaluation mode both fixed points and the distances), the augmented learner's Q error, the
// auxiliary-delay learner's n-critic (and its exact limit).
void AddLearnedFindings(const LearnerOptions& lo, const TabularLearner& learner, const RowMatrix& belief,
                        LearnExperimentResult* result) {
  LearnExperimentResult& out = *result;
  nlohmann::json& doc = out.document;
  const VerifyResult& exact = out.exact;
  const bool evaluation = lo.evaluation_mode;
  const bool bpql_eval = evaluation && lo.kind == LearnerKind::kBpql;
  const bool aux_eval = evaluation && lo.kind == LearnerKind::kAuxDelay;
  if (lo.kind == LearnerKind::kBpql) {
    const auto& b = static_cast<const BpqlLearner&>(learner);
    out.beta_q = b.beta_q();
    for (Eigen::Index s = 0; s < out.beta_q.rows(); ++s)
      for (Eigen::Index a = 0; a < out.beta_q.cols(); ++a)
        if (b.visits()(s, a) == 0) out.beta_q(s, a) = std::nan("");  // never visited: null
    doc["beta_q"] = MatrixToJson(out.beta_q);
    doc["visits"] = MatrixToJson(b.visits().cast<double>());
    if (bpql_eval) {
      const Distances dist = BpqlDistances(b, exact, belief, lo.fixed_policy);
      const Eigen::MatrixXd& sampled = exact.beta_q_sampled.q;
      const Eigen::MatrixXd& projected = exact.beta_q_projected.direct;
      const double gap_max = MaxAbsDifference(sampled, projected);
      const double gap_w = BetaQWDistance(belief, exact.weights, lo.fixed_policy, sampled, projected);
      doc["beta_q_sampled"] = MatrixToJson(sampled);
      doc["beta_q_projected"] = MatrixToJson(projected);
      doc["distance_to_sampled"] = {{"w", dist.w_sampled}, {"max_abs", dist.max_sampled}};
      doc["distance_to_projected"] = {{"w", dist.w_projected}, {"max_abs", dist.max_projected}};
      doc["fixed_point_gap"] = {{"w", gap_w}, {"max_abs", gap_max}};
    }
  } else if (lo.kind == LearnerKind::kAugmented && evaluation) {
    const RowMatrix& q = static_cast<const AugmentedLearner&>(learner).augmented_q();
    doc["max_abs_augmented_q_error"] = (q - exact.augmented.q).cwiseAbs().maxCoeff();
  } else if (lo.kind == LearnerKind::kAuxDelay) {
    const auto& l = static_cast<const AuxDelayLearner&>(learner);
    out.aux_q = l.aux_q();
    for (Eigen::Index y = 0; y < out.aux_q.rows(); ++y)
      for (Eigen::Index a = 0; a < out.aux_q.cols(); ++a)
        if (l.visits()(y, a) == 0) out.aux_q(y, a) = std::nan("");  // never visited: null
    doc["aux_delay"] = lo.aux_delay;
    doc["aux_q"] = MatrixToJson(out.aux_q);
    doc["aux_visits"] = MatrixToJson(l.visits().cast<double>());
    if (aux_eval) {
      doc["aux_q_sampled"] = MatrixToJson(out.aux_sampled.q);
      doc["max_abs_aux_q_error"] = MaxAbsDifference(l.aux_q(), out.aux_sampled.q);
    }
  }
}

}  // namespace

Status BuildLearnOptions(const LearnSettings& a, int observation_delay, int num_actions, LearnerOptions* learner,
                         SimulatorOptions* simulator) {
  if (a.action_delay < 0) return Status::InvalidArgument(fmt::format("--action-delay: {} is negative", a.action_delay));
  if (observation_delay < 0) return Status::InvalidArgument(fmt::format("--delay: {} is negative", observation_delay));
  if (a.steps < 0) return Status::InvalidArgument(fmt::format("--steps: {} is negative", a.steps));
  if (a.horizon < 0) return Status::InvalidArgument(fmt::format("--horizon: {} is negative", a.horizon));
  if (a.target_entropy_given && !std::isfinite(a.target_entropy))
    return Status::InvalidArgument(fmt::format("--target-entropy: {} is not a finite number", a.target_entropy));
  int filler = -1;
  if (a.filler != "uniform") {
    const char* end = a.filler.data() + a.filler.size();
    auto [ptr, ec] = std::from_chars(a.filler.data(), end, filler);
    if (ec != std::errc() || ptr != end || filler < 0 || filler >= num_actions)
      return Status::InvalidArgument(
          fmt::format("--filler: '{}' is not uniform or an action 0..{}", a.filler, num_actions - 1));
  }
  simulator->observation_delay = observation_delay;
  simulator->action_delay = a.action_delay;
  simulator->horizon = a.horizon;
  simulator->filler_action = filler;
  learner->temperature.alpha = a.alpha;
  learner->temperature.automatic = a.auto_alpha;
  learner->temperature.target_entropy = a.target_entropy;
  learner->temperature.rate = a.alpha_rate;
  learner->critic_step = {a.step_scale, a.step_offset, a.step_exponent};
  learner->policy_rate = a.policy_rate;
  learner->aux_delay = a.aux_delay;
  learner->counted_model = a.counted_model;
  learner->exploration = a.exploration;
  return Status::Ok();
}

nlohmann::json MatrixToJson(const Eigen::MatrixXd& x) {
  nlohmann::json rows = nlohmann::json::array();
  for (Eigen::Index i = 0; i < x.rows(); ++i) {
    nlohmann::json row = nlohmann::json::array();
    for (Eigen::Index k = 0; k < x.cols(); ++k) {
      if (std::isfinite(x(i, k))) row.push_back(x(i, k));
      else row.push_back(nullptr);
    }
    rows.push_back(std::move(row));
  }
  return rows;
}

Status RunLearnExperiment(const FiniteMdp& mdp, const LearnExperimentOptions& options, LearnExperimentResult* result) {
  const LearnerOptions& lo = options.learner;
  TrainingOptions to = options.training;
  const int d = to.simulator.total_delay();
  AugmentedSpace space;
  BPQL_RETURN_IF_ERROR(AugmentedSpace::Create(mdp.num_states, mdp.num_actions, d, &space));
  BPQL_RETURN_IF_ERROR(EstimateVerifyMemory(mdp, space).Check(0));
  if (options.curve_points < 0) return Status::InvalidArgument("curve points: must be >= 0");
  const bool evaluation = lo.evaluation_mode;
  LearnExperimentResult& out = *result;
  BPQL_RETURN_IF_ERROR(MakeLearner(mdp, space, lo, &out.learner));
  TabularLearner& learner = *out.learner;

  // Exact references.
  const RowMatrix belief = BeliefMatrix(mdp, space);
  const Eigen::VectorXd law = InitialAugmentedLaw(mdp, space, to.simulator.filler_action);
  VerifyResult& exact = out.exact;
  if (evaluation) {
    VerifyOptions vo;
    vo.delay = d;
    vo.alpha = options.alpha;
    BPQL_RETURN_IF_ERROR(RunVerify(mdp, lo.fixed_policy, vo, &exact));
  }
  OptimalAugmented optimal;
  BPQL_RETURN_IF_ERROR(OptimalAugmentedPolicy(mdp, space, 0.0, {}, &optimal));
  // Returns from the CDMDP's first step: the filler steps, then γ^d times the augmented value.
  const double filler = FillerReturn(mdp, d, to.simulator.filler_action), scale = std::pow(mdp.discount, d);
  const double optimal_return = filler + scale * law.dot(optimal.values);

  const bool bpql_eval = evaluation && lo.kind == LearnerKind::kBpql;
  const bool aux_eval = evaluation && lo.kind == LearnerKind::kAuxDelay;
  if (aux_eval) {
    // The exact limit of the learned n-critic under the fixed policy (docs/aux-delay.md, 4).
    AugmentedSpace aux_space;
    BPQL_RETURN_IF_ERROR(AugmentedSpace::Create(mdp.num_states, mdp.num_actions, lo.aux_delay, &aux_space));
    BPQL_RETURN_IF_ERROR(EstimateAuxDelayMemory(space, lo.aux_delay, mdp.MaxBranching(), 0).Check(0));
    BPQL_RETURN_IF_ERROR(SolveAuxBetaQSampled(mdp, space, aux_space, lo.fixed_policy, exact.stationary.distribution,
                                              options.alpha, {}, &out.aux_sampled));
  }
  auto aux_error = [&](const AuxDelayLearner& l) { return MaxAbsDifference(l.aux_q(), out.aux_sampled.q); };
  auto distances = [&](const BpqlLearner& b) { return BpqlDistances(b, exact, belief, lo.fixed_policy); };
  std::ostringstream curve;
  if (bpql_eval) {
    curve << "step,w_distance_sampled,w_distance_projected,max_abs_sampled,max_abs_projected\n";
  } else if (aux_eval) {
    curve << "step,max_abs_aux_sampled\n";
  } else if (evaluation) {
    curve << "step,max_abs_augmented_q\n";
  } else {
    curve << "step,return,alpha\n";
  }
  const bool with_curve = options.curve_points > 0;
  to.report_every = std::max<std::int64_t>(1, to.steps / std::max<std::int64_t>(1, options.curve_points));
  to.on_report = [&](std::int64_t step, const TabularLearner& l) -> Status {
    if (!with_curve) return Status::Ok();
    if (bpql_eval) {
      const Distances dist = distances(static_cast<const BpqlLearner&>(l));
      curve << fmt::format("{},{:.17g},{:.17g},{:.17g},{:.17g}\n", step, dist.w_sampled, dist.w_projected,
                           dist.max_sampled, dist.max_projected);
    } else if (aux_eval) {
      curve << fmt::format("{},{:.17g}\n", step, aux_error(static_cast<const AuxDelayLearner&>(l)));
    } else if (evaluation) {
      const RowMatrix& q = static_cast<const AugmentedLearner&>(l).augmented_q();
      curve << fmt::format("{},{:.17g}\n", step, (q - exact.augmented.q).cwiseAbs().maxCoeff());
    } else {
      double value = 0.0;
      BPQL_RETURN_IF_ERROR(ExactReturn(mdp, space, l.AugmentedPolicy(), 0.0, law, &value));
      curve << fmt::format("{},{:.17g},{:.17g}\n", step, filler + scale * value, l.alpha());
    }
    return Status::Ok();
  };
  BPQL_RETURN_IF_ERROR(Train(mdp, to, &learner));

  out.final_policy = learner.AugmentedPolicy();
  double final_return = 0.0, uniform_return = 0.0;
  BPQL_RETURN_IF_ERROR(ExactReturn(mdp, space, out.final_policy, 0.0, law, &final_return));
  BPQL_RETURN_IF_ERROR(ExactReturn(mdp, space, UniformPolicy(space), 0.0, law, &uniform_return));
  out.final_return = filler + scale * final_return;
  out.uniform_return = filler + scale * uniform_return;
  out.optimal_return = optimal_return;

  StartLearnDocument(mdp, to, lo, options.alpha, learner, &out);
  nlohmann::json& doc = out.document;
  AddLearnedFindings(lo, learner, belief, &out);
  if (!evaluation && lo.kind == LearnerKind::kBpql && learner.alpha() > 0.0) {
    // What the same improvement reaches with an exact critic, at the final temperature.
    for (BetaCritic critic : {BetaCritic::kSampled, BetaCritic::kProjected}) {
      double value = 0.0;
      int iterations = 0;
      BPQL_RETURN_IF_ERROR(BpqlPolicyIterationReturn(mdp, space, critic, learner.alpha(), law, &value, &iterations));
      value = filler + scale * value;
      doc[fmt::format("bpql_pi_{}_return", BetaCriticName(critic))] = value;
      (critic == BetaCritic::kSampled ? out.pi_return_sampled : out.pi_return_projected) = value;
      (critic == BetaCritic::kSampled ? out.pi_iterations_sampled : out.pi_iterations_projected) = iterations;
    }
  }
  // A learned return or temperature that is not finite is a failure, not a result.
  for (const auto& [name, value] : {std::pair{"return", out.final_return}, std::pair{"optimal_return", out.optimal_return},
                                    std::pair{"uniform_return", out.uniform_return},
                                    std::pair{"final_alpha", learner.alpha()}})
    if (!std::isfinite(value)) return Status::NonFinite(fmt::format("{} is {} (not finite)", name, value));
  if (with_curve) out.curve_csv = curve.str();
  return Status::Ok();
}

}  // namespace bpql
