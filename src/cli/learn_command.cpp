// bpql learn: run one tabular learner in the CDMDP simulator and compare what it learned
// with the exact answers (both beta Q fixed points in evaluation mode, the optimal
// augmented return otherwise).
#include <boost/program_options.hpp>
#include <fmt/format.h>

#include <cmath>
#include <cstdio>
#include <iostream>
#include <sstream>

#include "bpql/io/mdp_io.hpp"
#include "bpql/delay/policy.hpp"
#include "bpql/solvers/policy_iteration.hpp"
#include "bpql/delay/simulator.hpp"
#include "bpql/tabular/tabular_learners.hpp"
#include "bpql/verify/verify.hpp"
#include "bpql/support/file_io.hpp"
#include "commands.hpp"
#include "parse_options.hpp"
#include "learn_options.hpp"
#include "problem_options.hpp"

namespace po = boost::program_options;

namespace bpql::cli {

namespace {

struct Distances {
  double max_sampled = 0, w_sampled = 0, max_projected = 0, w_projected = 0;
};

// The whole command: prints its help or its report; the outcome goes to the one exit path.
Status Learn(const std::vector<std::string>& argv) {
  ProblemArgs problem;
  LearnArgs learn;
  std::string algo = "bpql", json_path, curve_path, write_policy;
  std::int64_t curve_points = 100;
  bool quiet = false, help = false;
  po::options_description desc(
      "bpql learn: run a tabular learner (BPQL or a baseline) in the CDMDP simulator and compare it\n"
      "with the exact answers. With --policy (evaluation mode) the policy is fixed and only the critic\n"
      "learns: for bpql the learned Q_beta is shown beside beta_q_sampled and beta_q_projected.\n\n"
      "usage: bpql learn [OPTIONS]\n\noptions");
  AddProblemOptions(desc, problem, "ring", 2, "");
  AddLearnOptions(desc, learn, 0.0);
  desc.add_options()
      ("algo", po::value(&algo)->default_value(algo), "bpql, augmented, normal or model-based")
      ("json", po::value(&json_path)->value_name("OUT"), "write the bpql-learn/1 result to OUT (atomically)")
      ("curve", po::value(&curve_path)->value_name("CSV"),
       "write a learning curve: evaluation mode, W-weighted distances to the fixed points; otherwise, the "
       "policy's exact return")
      ("curve-points", po::value(&curve_points)->default_value(curve_points), "rows of the curve")
      ("write-policy", po::value(&write_policy)->value_name("FILE"), "write the final augmented policy (bpql-policy/1)")
      ("quiet", po::bool_switch(&quiet), "no report on stdout")
      ("help,h", po::bool_switch(&help), "show this help");
  po::variables_map vm;
  BPQL_RETURN_IF_ERROR(ParseArguments("learn", desc, argv, &vm));
  if (help) {
    std::cout << desc
              << "\n--seed seeds the run (learner and simulator) and the Garnet generator.\n"
                 "--policy takes the specs of bpql verify (FILE, uniform, softmax:SEED:TEMP, ...) over the total delay.\n"
                 "Exit status: 0 success, 2 bad input, 1 a failure while running, 3 a non-finite result.\n";
    return Status::Ok();
  }
  problem.discount_given = vm.count("discount") > 0;
  if (problem.mdp_file.empty() && problem.garnet.empty() && problem.toy.empty()) problem.toy = "ring";

  LearnerOptions lo;
  BPQL_RETURN_IF_ERROR(ParseLearnerKind(algo, &lo.kind));
  if (curve_points <= 0) return Status::InvalidArgument("--curve-points: must be positive");
  // Outputs are checked before the learning, not after it.
  for (const auto& [path, option] : {std::pair{json_path, "--json"}, std::pair{curve_path, "--curve"},
                                     std::pair{write_policy, "--write-policy"}})
    if (vm.count(option + 2))
      BPQL_RETURN_IF_ERROR(CheckWritableOutput(path, option));
  FiniteMdp mdp;
  BPQL_RETURN_IF_ERROR(LoadProblemMdp(problem, &mdp));
  TrainingOptions to;
  BPQL_RETURN_IF_ERROR(BuildLearnOptions(learn, problem.delay, mdp.num_actions, &lo, &to.simulator));
  const int d = to.simulator.total_delay();
  AugmentedSpace space;
  BPQL_RETURN_IF_ERROR(AugmentedSpace::Create(mdp.num_states, mdp.num_actions, d, &space));
  BPQL_RETURN_IF_ERROR(EstimateVerifyMemory(mdp, space).Check(0));
  const bool evaluation = !problem.policy.empty();
  if (evaluation) {
    if (learn.auto_alpha) return Status::InvalidArgument("--auto-alpha: not with --policy (evaluation keeps alpha fixed)");
    lo.evaluation_mode = true;
    BPQL_RETURN_IF_ERROR(LoadProblemPolicy(problem, mdp, space, &lo.fixed_policy));
  }
  lo.seed = problem.seed;
  to.simulator.seed = problem.seed + 1;
  to.steps = learn.steps;
  std::unique_ptr<TabularLearner> learner;
  BPQL_RETURN_IF_ERROR(MakeLearner(mdp, space, lo, &learner));

  // Exact references.
  const RowMatrix belief = BeliefMatrix(mdp, space);
  const Eigen::VectorXd law = InitialAugmentedLaw(mdp, space, to.simulator.filler_action);
  VerifyResult exact;
  if (evaluation) {
    VerifyOptions vo;
    vo.delay = d;
    vo.alpha = learn.alpha;
    BPQL_RETURN_IF_ERROR(bpql::RunVerify(mdp, lo.fixed_policy, vo, &exact));
  }
  OptimalAugmented optimal;
  BPQL_RETURN_IF_ERROR(OptimalAugmentedPolicy(mdp, space, 0.0, {}, &optimal));
  // Returns from the CDMDP's first step: the filler steps, then γ^d times the augmented value.
  const double filler = FillerReturn(mdp, d, to.simulator.filler_action), scale = std::pow(mdp.discount, d);
  const double optimal_return = filler + scale * law.dot(optimal.values);

  const bool bpql_eval = evaluation && lo.kind == LearnerKind::kBpql;
  auto distances = [&](const BpqlLearner& b) {
    Distances out;
    const Eigen::MatrixXd& sampled = exact.beta_q_sampled.q;
    const Eigen::MatrixXd& projected = exact.beta_q_projected.direct;
    const Eigen::VectorXd& rho = exact.weights;
    out.max_sampled = MaxAbsDifference(b.beta_q(), sampled);
    out.max_projected = MaxAbsDifference(b.beta_q(), projected);
    out.w_sampled = BetaQWDistance(belief, rho, lo.fixed_policy, b.beta_q(), sampled);
    out.w_projected = BetaQWDistance(belief, rho, lo.fixed_policy, b.beta_q(), projected);
    return out;
  };
  std::ostringstream curve;
  if (bpql_eval) {
    curve << "step,w_distance_sampled,w_distance_projected,max_abs_sampled,max_abs_projected\n";
  } else if (evaluation) {
    curve << "step,max_abs_augmented_q\n";
  } else {
    curve << "step,return,alpha\n";
  }
  to.report_every = std::max<std::int64_t>(1, learn.steps / curve_points);
  to.on_report = [&](std::int64_t step, const TabularLearner& l) -> Status {
    if (curve_path.empty()) return Status::Ok();
    if (bpql_eval) {
      const Distances dist = distances(static_cast<const BpqlLearner&>(l));
      curve << fmt::format("{},{:.17g},{:.17g},{:.17g},{:.17g}\n", step, dist.w_sampled, dist.w_projected,
                           dist.max_sampled, dist.max_projected);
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
  BPQL_RETURN_IF_ERROR(Train(mdp, to, learner.get()));

  const RowMatrix final_policy = learner->AugmentedPolicy();
  double final_return = 0.0, uniform_return = 0.0;
  BPQL_RETURN_IF_ERROR(ExactReturn(mdp, space, final_policy, 0.0, law, &final_return));
  BPQL_RETURN_IF_ERROR(ExactReturn(mdp, space, UniformPolicy(space), 0.0, law, &uniform_return));
  final_return = filler + scale * final_return;
  uniform_return = filler + scale * uniform_return;

  nlohmann::json doc;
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
  doc["steps"] = learn.steps;
  doc["seed"] = problem.seed;
  doc["updates"] = learner->updates();
  doc["alpha"] = learn.alpha;
  doc["final_alpha"] = learner->alpha();
  doc["return"] = final_return;
  doc["optimal_return"] = optimal_return;
  doc["uniform_return"] = uniform_return;
  std::string report = fmt::format(
      "bpql learn: {} on {} (n = {}, m = {}, gamma = {}), delay d = {} (observation {}, action {}), {} steps, seed {}\n",
      LearnerKindName(lo.kind), PrintableText(mdp.name), mdp.num_states, mdp.num_actions, mdp.discount, d,
      to.simulator.observation_delay, to.simulator.action_delay, learn.steps, problem.seed);
  if (lo.kind == LearnerKind::kBpql) {
    const auto& b = static_cast<const BpqlLearner&>(*learner);
    Eigen::MatrixXd q = b.beta_q();
    for (Eigen::Index s = 0; s < q.rows(); ++s)
      for (Eigen::Index a = 0; a < q.cols(); ++a)
        if (b.visits()(s, a) == 0) q(s, a) = std::nan("");  // never visited: null
    doc["beta_q"] = MatrixToJson(q);
    doc["visits"] = MatrixToJson(b.visits().cast<double>());
    if (bpql_eval) {
      const Distances dist = distances(b);
      const Eigen::MatrixXd& sampled = exact.beta_q_sampled.q;
      const Eigen::MatrixXd& projected = exact.beta_q_projected.direct;
      const double gap_max = MaxAbsDifference(sampled, projected);
      const double gap_w = BetaQWDistance(belief, exact.weights, lo.fixed_policy, sampled, projected);
      doc["beta_q_sampled"] = MatrixToJson(sampled);
      doc["beta_q_projected"] = MatrixToJson(projected);
      doc["distance_to_sampled"] = {{"w", dist.w_sampled}, {"max_abs", dist.max_sampled}};
      doc["distance_to_projected"] = {{"w", dist.w_projected}, {"max_abs", dist.max_projected}};
      doc["fixed_point_gap"] = {{"w", gap_w}, {"max_abs", gap_max}};
      report += fmt::format("evaluation mode: policy {} fixed, alpha = {}; learned Q_beta against the exact fixed points\n",
                            problem.policy, learn.alpha);
      report += fmt::format("  {:>3} {:>3} {:>10} {:>14} {:>16} {:>8}\n", "s", "a", "learned", "beta_q_sampled",
                            "beta_q_projected", "visits");
      for (Eigen::Index s = 0; s < q.rows(); ++s)
        for (Eigen::Index a = 0; a < q.cols(); ++a)
          report += fmt::format("  {:>3} {:>3} {:>10.5f} {:>14.5f} {:>16.5f} {:>8}\n", s, a, q(s, a), sampled(s, a),
                                projected(s, a), b.visits()(s, a));
      report += fmt::format("  distance to beta_q_sampled:   W {:.3g}   max |.| {:.3g}\n", dist.w_sampled, dist.max_sampled);
      report += fmt::format("  distance to beta_q_projected: W {:.3g}   max |.| {:.3g}\n", dist.w_projected,
                            dist.max_projected);
      report += fmt::format("  gap between the fixed points: W {:.3g}   max |.| {:.3g}\n", gap_w, gap_max);
      report += "  (W: ||B dQ|| weighted by rho(s_bar) pi(a|s_bar); unvisited pairs count with their initial 0)\n";
    }
  } else if (lo.kind == LearnerKind::kAugmented && evaluation) {
    const RowMatrix& q = static_cast<const AugmentedLearner&>(*learner).augmented_q();
    const double err = (q - exact.augmented.q).cwiseAbs().maxCoeff();
    doc["max_abs_augmented_q_error"] = err;
    report += fmt::format("evaluation mode: max |learned Q_bar - exact Q_bar| = {:.3g}\n", err);
  }
  if (!evaluation)
    report += fmt::format("exact return from the first step (alpha = 0): final policy {:.6f}; optimal augmented {:.6f}; uniform {:.6f}; final alpha {:.4g}\n",
                          final_return, optimal_return, uniform_return, learner->alpha());
  if (!evaluation && lo.kind == LearnerKind::kBpql && learner->alpha() > 0.0) {
    // What the same improvement reaches with an exact critic, at the final temperature.
    for (BetaCritic critic : {BetaCritic::kSampled, BetaCritic::kProjected}) {
      BpqlPolicyIterationOptions pio;
      pio.critic = critic;
      pio.alpha = learner->alpha();
      pio.initial_law = law;
      pio.max_iterations = 100;
      BpqlPolicyIterationResult pir;
      BPQL_RETURN_IF_ERROR(BpqlPolicyIteration(mdp, space, pio, &pir));
      double value = 0.0;
      BPQL_RETURN_IF_ERROR(ExactReturn(mdp, space, pir.policy, 0.0, law, &value));
      value = filler + scale * value;
      doc[fmt::format("bpql_pi_{}_return", BetaCriticName(critic))] = value;
      report += fmt::format("exact BPQL policy iteration with the {} critic (alpha {:.4g}): return {:.6f} after {} iterations\n",
                            BetaCriticName(critic), pio.alpha, value, pir.iterations);
    }
  }
  // A learned return or temperature that is not finite is a failure, not a result.
  for (const auto& [name, value] : {std::pair{"return", final_return}, std::pair{"optimal_return", optimal_return},
                                    std::pair{"uniform_return", uniform_return}, std::pair{"final_alpha", learner->alpha()}})
    if (!std::isfinite(value)) return Status::NonFinite(fmt::format("{} is {} (not finite)", name, value));
  StagedOutputs outputs;  // all of them, or none
  if (!json_path.empty())
    BPQL_RETURN_IF_ERROR(outputs.Stage(json_path, doc.dump(1) + "\n"));
  if (!curve_path.empty())
    BPQL_RETURN_IF_ERROR(outputs.Stage(curve_path, curve.str()));
  if (!write_policy.empty())
    BPQL_RETURN_IF_ERROR(StagePolicyFile(&outputs, write_policy, space, final_policy));
  BPQL_RETURN_IF_ERROR(outputs.Commit());
  if (!quiet) std::fputs(report.c_str(), stdout);
  return Status::Ok();
}

}  // namespace

int RunLearn(const std::vector<std::string>& args) { return ReportFailure("learn", Learn(args)); }

}  // namespace bpql::cli
