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
#include "bpql/tabular/learn_settings.hpp"
#include "bpql/tabular/learn_experiment.hpp"
#include "bpql/tabular/tabular_learners.hpp"
#include "bpql/verify/verify.hpp"
#include "bpql/support/file_io.hpp"
#include "commands.hpp"
#include "parse_options.hpp"
#include "learn_options.hpp"
#include "option_rows.hpp"
#include "problem_options.hpp"

namespace po = boost::program_options;

namespace bpql::cli {

namespace {

// The report on stdout: the run, then what it learned against the exact answers.
std::string LearnReport(const LearnerOptions& lo, const FiniteMdp& mdp, const TrainingOptions& to, const LearnArgs& learn,
                        const ProblemArgs& problem, bool evaluation, const LearnExperimentResult& result) {
  const nlohmann::json& doc = result.document;
  const TabularLearner& learner = *result.learner;
  const int d = to.simulator.total_delay();
  std::string report = fmt::format(
      "bpql learn: {} on {} (n = {}, m = {}, gamma = {}), delay d = {} (observation {}, action {}), {} steps, seed {}\n",
      LearnerKindName(lo.kind), PrintableText(mdp.name), mdp.num_states, mdp.num_actions, mdp.discount, d,
      to.simulator.observation_delay, to.simulator.action_delay, learn.steps, problem.seed);
  if (lo.kind == LearnerKind::kBpql && evaluation) {
    const auto& b = static_cast<const BpqlLearner&>(learner);
    const Eigen::MatrixXd& q = result.beta_q;
    const Eigen::MatrixXd& sampled = result.exact.beta_q_sampled.q;
    const Eigen::MatrixXd& projected = result.exact.beta_q_projected.direct;
    const auto distance = [&](const char* key, const char* which) { return doc.at(key).at(which).get<double>(); };
    report += fmt::format("evaluation mode: policy {} fixed, alpha = {}; learned Q_beta against the exact fixed points\n",
                          problem.policy, learn.alpha);
    report += fmt::format("  {:>3} {:>3} {:>10} {:>14} {:>16} {:>8}\n", "s", "a", "learned", "beta_q_sampled",
                          "beta_q_projected", "visits");
    for (Eigen::Index s = 0; s < q.rows(); ++s)
      for (Eigen::Index a = 0; a < q.cols(); ++a)
        report += fmt::format("  {:>3} {:>3} {:>10.5f} {:>14.5f} {:>16.5f} {:>8}\n", s, a, q(s, a), sampled(s, a),
                              projected(s, a), b.visits()(s, a));
    report += fmt::format("  distance to beta_q_sampled:   W {:.3g}   max |.| {:.3g}\n", distance("distance_to_sampled", "w"),
                          distance("distance_to_sampled", "max_abs"));
    report += fmt::format("  distance to beta_q_projected: W {:.3g}   max |.| {:.3g}\n",
                          distance("distance_to_projected", "w"), distance("distance_to_projected", "max_abs"));
    report += fmt::format("  gap between the fixed points: W {:.3g}   max |.| {:.3g}\n", distance("fixed_point_gap", "w"),
                          distance("fixed_point_gap", "max_abs"));
    report += "  (W: ||B dQ|| weighted by rho(s_bar) pi(a|s_bar); unvisited pairs count with their initial 0)\n";
  } else if (lo.kind == LearnerKind::kAugmented && evaluation) {
    report += fmt::format("evaluation mode: max |learned Q_bar - exact Q_bar| = {:.3g}\n",
                          doc.at("max_abs_augmented_q_error").get<double>());
  } else if (lo.kind == LearnerKind::kAuxDelay && evaluation) {
    report += fmt::format(
        "evaluation mode: auxiliary delay n = {}; max |learned Q_n - exact sampled n-critic| = {:.3g} over the {} "
        "visited pairs of {}\n",
        lo.aux_delay, doc.at("max_abs_aux_q_error").get<double>(),
        (static_cast<const AuxDelayLearner&>(learner).visits().array() > 0).count(), result.aux_q.size());
  }
  if (!evaluation)
    report += fmt::format("exact return from the first step (alpha = 0): final policy {:.6f}; optimal augmented {:.6f}; uniform {:.6f}; final alpha {:.4g}\n",
                          result.final_return, result.optimal_return, result.uniform_return, learner.alpha());
  if (!evaluation && lo.kind == LearnerKind::kBpql && learner.alpha() > 0.0) {
    report += fmt::format("exact BPQL policy iteration with the {} critic (alpha {:.4g}): return {:.6f} after {} iterations\n",
                          BetaCriticName(BetaCritic::kSampled), learner.alpha(), result.pi_return_sampled,
                          result.pi_iterations_sampled);
    report += fmt::format("exact BPQL policy iteration with the {} critic (alpha {:.4g}): return {:.6f} after {} iterations\n",
                          BetaCriticName(BetaCritic::kProjected), learner.alpha(), result.pi_return_projected,
                          result.pi_iterations_projected);
  }
  return report;
}

// The command's own options: the learner, the outputs, the report.
struct LearnCommandArgs {
  std::string json, curve, write_policy;
  bool quiet = false;
};

const OptionRow<LearnCommandArgs> kLearnRows[] = {
    {.name = "json", .form = OptionForm::kText, .field = OptionMember<&LearnCommandArgs::json>(),
     .help = "write the bpql-learn/1 result to OUT (atomically)", .show_default = false, .value_name = "OUT"},
    {.name = "curve", .form = OptionForm::kText, .field = OptionMember<&LearnCommandArgs::curve>(),
     .help = "write a learning curve: evaluation mode, W-weighted distances to the fixed points; otherwise, the "
             "policy's exact return",
     .show_default = false, .value_name = "CSV"},
    {.name = "write-policy", .form = OptionForm::kText, .field = OptionMember<&LearnCommandArgs::write_policy>(),
     .help = "write the final augmented policy (bpql-policy/1)", .show_default = false, .value_name = "FILE"},
    {.name = "quiet", .form = OptionForm::kSwitch, .field = OptionMember<&LearnCommandArgs::quiet>(),
     .help = "no report on stdout"},
};

// The whole command: prints its help or its report; the outcome goes to the one exit path.
Status Learn(const std::vector<std::string>& argv) {
  ProblemArgs problem;
  problem.toy = "ring";
  problem.policy = "";
  LearnRunSettings run;  // --delay, --algo, --seed, --curve-points: bpql.learn's too
  LearnArgs learn;
  LearnCommandArgs command;
  po::options_description desc(
      "bpql learn: run a tabular learner (BPQL or a baseline) in the CDMDP simulator and compare it\n"
      "with the exact answers. With --policy (evaluation mode) the policy is fixed and only the critic\n"
      "learns: for bpql the learned Q_beta is shown beside beta_q_sampled and beta_q_projected.\n\n"
      "usage: bpql learn [OPTIONS]\n\noptions");
  AddProblemOptions(desc, problem, ProblemRowSet::kSourceAndPolicy);
  AddOptionRows(LearnRunRows(), run, &desc);
  AddLearnOptions(desc, learn);
  AddOptionRows(std::span<const OptionRow<LearnCommandArgs>>(kLearnRows), command, &desc);
  AddHelpOption(&desc);
  po::variables_map vm;
  BPQL_RETURN_IF_ERROR(ParseArguments("learn", desc, argv, &vm));
  if (vm.count("help")) {
    std::cout << desc
              << "\n--seed seeds the run (learner and simulator) and the Garnet generator.\n"
                 "--policy takes the specs of bpql verify (FILE, uniform, softmax:SEED:TEMP, ...) over the total delay.\n"
                 "Exit status: 0 success, 2 bad input, 1 a failure while running, 3 a non-finite result.\n";
    return Status::Ok();
  }
  BPQL_RETURN_IF_ERROR(ApplyProblemOptions(vm, ProblemRowSet::kSourceAndPolicy, &problem));
  BPQL_RETURN_IF_ERROR(ApplyOptionRows(LearnRunRows(), vm, &run));
  BPQL_RETURN_IF_ERROR(CheckOptionRanges(LearnRunRows(), run));
  problem.delay = run.delay;
  problem.seed = run.seed;  // also the Garnet generator's
  BPQL_RETURN_IF_ERROR(ApplyLearnOptions(vm, &learn));
  BPQL_RETURN_IF_ERROR(ApplyOptionRows(std::span<const OptionRow<LearnCommandArgs>>(kLearnRows), vm, &command));
  BPQL_RETURN_IF_ERROR(CheckOptionRanges(std::span<const OptionRow<LearnCommandArgs>>(kLearnRows), command));
  const std::string &json_path = command.json, &curve_path = command.curve, &write_policy = command.write_policy;
  const bool quiet = command.quiet;

  LearnerOptions lo;
  lo.kind = run.algo;
  // Outputs are checked before the learning, not after it, and two of them may not be one file.
  std::vector<NamedOutput> named;
  for (const auto& [path, option] : {std::pair{json_path, "--json"}, std::pair{curve_path, "--curve"},
                                     std::pair{write_policy, "--write-policy"}})
    if (Given(vm, option + 2)) named.push_back({option, path});
  BPQL_RETURN_IF_ERROR(CheckWritableOutputs(named));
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
  LearnExperimentOptions experiment;
  experiment.learner = lo;
  experiment.training = to;
  experiment.alpha = learn.alpha;
  experiment.curve_points = curve_path.empty() ? 0 : run.curve_points;
  LearnExperimentResult result;
  BPQL_RETURN_IF_ERROR(RunLearnExperiment(mdp, experiment, &result));
  const nlohmann::json& doc = result.document;
  const RowMatrix& final_policy = result.final_policy;
  const std::string report = LearnReport(lo, mdp, to, learn, problem, evaluation, result);
  StagedOutputs outputs;  // all of them, or none
  if (!json_path.empty())
    BPQL_RETURN_IF_ERROR(outputs.Stage(json_path, doc.dump(1) + "\n"));
  if (!curve_path.empty())
    BPQL_RETURN_IF_ERROR(outputs.Stage(curve_path, result.curve_csv));
  if (!write_policy.empty())
    BPQL_RETURN_IF_ERROR(StagePolicyFile(&outputs, write_policy, space, final_policy));
  BPQL_RETURN_IF_ERROR(outputs.Commit());
  if (!quiet) std::fputs(report.c_str(), stdout);
  return Status::Ok();
}

}  // namespace

int RunLearn(const std::vector<std::string>& args) { return ReportFailure("learn", Learn(args)); }

}  // namespace bpql::cli
