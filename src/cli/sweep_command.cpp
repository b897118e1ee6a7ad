// bpql sweep: every learner's final true return against the delay, over several seeds,
// beside the exact optimum and exact BPQL policy iteration: the paper's Table 1 on problems
// whose truth is known. Writes a table, a CSV and (with gnuplot) a PNG.
#include <boost/program_options.hpp>
#include <fmt/format.h>

#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <iostream>
#include <sstream>

#include "bpql/io/mdp_io.hpp"
#include "bpql/delay/policy.hpp"
#include "bpql/solvers/policy_iteration.hpp"
#include "bpql/delay/simulator.hpp"
#include "bpql/tabular/tabular_learners.hpp"
#include "bpql/verify/verify.hpp"
#include "bpql/support/file_io.hpp"
#include "aux_sweep.hpp"
#include "commands.hpp"
#include "gnuplot.hpp"
#include "parse_options.hpp"
#include "learn_options.hpp"
#include "problem_options.hpp"

namespace po = boost::program_options;

namespace bpql::cli {

namespace {

struct Summary {
  double mean = 0, std = 0, min = 0, max = 0;
  int runs = 0;
};

Summary Summarise(const std::vector<double>& x) {
  Summary s;
  s.runs = static_cast<int>(x.size());
  if (x.empty()) return s;
  s.min = s.max = x[0];
  for (double v : x) {
    s.mean += v;
    s.min = std::min(s.min, v);
    s.max = std::max(s.max, v);
  }
  s.mean /= static_cast<double>(x.size());
  for (double v : x) s.std += (v - s.mean) * (v - s.mean);
  // Sample standard deviation (n - 1), as the paper's ± over seeds.
  s.std = x.size() > 1 ? std::sqrt(s.std / static_cast<double>(x.size() - 1)) : 0.0;
  return s;
}

// Every comma-separated item, empty ones included, so that a stray comma ("bpql,") names an
// empty learner instead of being dropped; an empty text is no item.
std::vector<std::string> SplitList(const std::string& text) {
  std::vector<std::string> out;
  if (text.empty()) return out;
  std::size_t start = 0;
  for (std::size_t end; (end = text.find(',', start)) != std::string::npos; start = end + 1)
    out.push_back(text.substr(start, end - start));
  out.push_back(text.substr(start));
  return out;
}

// The whole command: prints its help or its report; the outcome goes to the one exit path.
Status Sweep(const std::vector<std::string>& argv) {
  ProblemArgs problem;
  LearnArgs learn;
  std::string algos_text = "bpql,augmented,normal,model-based", csv_path, plot_path;
  int max_delay = 4, seeds = 3;
  double pi_alpha = 0.05;
  std::string delay_kind = "observation";
  bool quiet = false, help = false;
  AuxTableArgs aux_table;
  po::options_description desc(
      "bpql sweep: over delays 0..D (observation or action) and several seeds, every learner's final exact return\n"
      "(mean +- std over seeds) beside the optimal augmented return and exact BPQL policy iteration.\n\n"
      "usage: bpql sweep [OPTIONS]\n\noptions");
  AddProblemOptions(desc, problem, "ring", 0, "");
  AddLearnOptions(desc, learn, 0.1);
  desc.add_options()
      ("max-delay", po::value(&max_delay)->default_value(max_delay), "largest swept delay D (the sweep is 0..D)")
      ("delay-kind", po::value(&delay_kind)->default_value(delay_kind),
       "which delay is swept: observation (plus a fixed --action-delay) or action (no observation delay)")
      ("seeds", po::value(&seeds)->default_value(seeds), "runs per (algorithm, delay), seeded 0..K-1")
      ("algos", po::value(&algos_text)->default_value(algos_text), "comma-separated learners")
      ("pi-alpha", RealOption(&pi_alpha), "temperature of the exact BPQL policy iteration columns")
      ("csv", po::value(&csv_path)->value_name("OUT"), "write the results as CSV")
      ("plot", po::value(&plot_path)->value_name("FILE"), "plot return against delay with gnuplot (.png, .svg or .pdf)")
      ("aux-table", po::value(&aux_table.sizes)->value_name("N,M,D"),
       "instead of the learners: the auxiliary-delay table (docs/aux-delay.md) on Garnet(N, M, b) at delay D, the "
       "gap to the optimum of exact policy iteration from each auxiliary delay n = 0..D, over --branchings and --seeds")
      ("branchings", po::value(&aux_table.branchings)->default_value("1,2,3,4")->value_name("B,..."),
       "--aux-table: the Garnet branchings swept (the stochasticity knob)")
      ("concentrations", po::value(&aux_table.concentrations)->value_name("C,..."),
       "--aux-table: also sweep the Dirichlet concentration of the Garnet's successor weights (small: nearly "
       "deterministic, large: even over the b successors; default: uniform cut points)")
      ("quiet", po::bool_switch(&quiet), "no table on stdout")
      ("help,h", po::bool_switch(&help), "show this help");
  po::variables_map vm;
  BPQL_RETURN_IF_ERROR(ParseArguments("sweep", desc, argv, &vm));
  if (!help && vm.count("aux-table")) {
    for (const char* unused : {"mdp", "madupite-prob", "madupite-cost", "madupite-mode", "garnet", "concentration", "toy",
                               "max-delay", "algos", "delay-kind"})
      if (vm.count(unused) && !vm[unused].defaulted())
        return Status::InvalidArgument(fmt::format("--{}: not used with --aux-table", unused));
    aux_table.seeds = seeds;
    aux_table.discount = problem.discount;
    aux_table.alpha = pi_alpha;
    aux_table.csv_path = csv_path;
    aux_table.plot_path = plot_path;
    aux_table.quiet = quiet;
    return AuxDelayTable(aux_table);
  }
  if (help) {
    std::cout << desc
              << "\nReturns are exact: the discounted return from the CDMDP's first step (the d filler steps, then\n"
                 "the alpha = 0 value of the final augmented policy from the law of the first augmented state). --seed seeds the Garnet generator; run k uses seed k. --delay and --policy are\n"
                 "not used. Exit status: 0 success, 2 bad input, 1 a failure while running.\n";
    return Status::Ok();
  }
  if (vm.count("delay") && !vm["delay"].defaulted()) return Status::InvalidArgument("--delay: not used by sweep (see --max-delay)");
  for (const char* aux_only : {"concentrations", "branchings"})
    if (vm.count(aux_only) && !vm[aux_only].defaulted())
      return Status::InvalidArgument(fmt::format("--{}: only used with --aux-table", aux_only));
  if (!problem.policy.empty()) return Status::InvalidArgument("--policy: not used by sweep");
  if (max_delay < 0 || max_delay > 12) return Status::InvalidArgument(fmt::format("--max-delay: {} is not in 0..12", max_delay));
  if (delay_kind != "observation" && delay_kind != "action")
    return Status::InvalidArgument(fmt::format("--delay-kind: '{}' is not observation or action", delay_kind));
  const bool sweep_action = delay_kind == "action";
  if (sweep_action && learn.action_delay != 0)
    return Status::InvalidArgument("--action-delay: not with --delay-kind action (the swept delay is the action delay)");
  if (seeds <= 0) return Status::InvalidArgument(fmt::format("--seeds: {} must be positive", seeds));
  if (!(pi_alpha > 0.0) || !std::isfinite(pi_alpha)) return Status::InvalidArgument("--pi-alpha: must be positive");
  std::vector<LearnerKind> kinds;
  for (const std::string& name : SplitList(algos_text)) {
    LearnerKind k;
    if (Status st = ParseLearnerKind(name, &k); !st.ok())
      return Status::InvalidArgument(fmt::format("--algos: '{}' is not bpql, augmented, normal, model-based or ad-ql", name));
    kinds.push_back(k);
  }
  if (kinds.empty()) return Status::InvalidArgument("--algos: empty list");
  // Outputs are checked before hours of learning, not after.
  std::vector<NamedOutput> named;
  if (!csv_path.empty()) named.push_back({"--csv", csv_path});
  if (!plot_path.empty()) {
    std::string terminal;
    BPQL_RETURN_IF_ERROR(GnuplotTerminalFor(plot_path, "--plot", &terminal));
    named.push_back({"--plot", plot_path});
  }
  BPQL_RETURN_IF_ERROR(CheckWritableOutputs(named));
  problem.discount_given = vm.count("discount") > 0;
  if (!HasProblemSource(problem)) problem.toy = "ring";
  FiniteMdp mdp;
  BPQL_RETURN_IF_ERROR(LoadProblemMdp(problem, &mdp));
  LearnerOptions base;
  SimulatorOptions sim;
  BPQL_RETURN_IF_ERROR(BuildLearnOptions(learn, 0, mdp.num_actions, &base, &sim));
  // Refuse the largest augmented space up front rather than after hours of smaller ones.
  {
    AugmentedSpace largest;
    BPQL_RETURN_IF_ERROR(AugmentedSpace::Create(mdp.num_states, mdp.num_actions, max_delay + learn.action_delay, &largest));
    BPQL_RETURN_IF_ERROR(EstimateVerifyMemory(mdp, largest).Check(0));
  }

  // columns: optimal, uniform, bpql-pi-sampled, bpql-pi-projected, then the learners.
  std::vector<std::string> names = {"optimal", "uniform", "bpql-pi-sampled", "bpql-pi-projected"};
  for (LearnerKind k : kinds) names.push_back(LearnerKindName(k));
  std::vector<std::vector<Summary>> table;  // [delay][column]
  for (int delay = 0; delay <= max_delay; ++delay) {
    const int d = delay + learn.action_delay;
    AugmentedSpace space;
    BPQL_RETURN_IF_ERROR(AugmentedSpace::Create(mdp.num_states, mdp.num_actions, d, &space));
    const Eigen::VectorXd law = InitialAugmentedLaw(mdp, space, sim.filler_action);
    // Returns from the CDMDP's first step (the filler steps included), comparable across d.
    const double filler = FillerReturn(mdp, d, sim.filler_action), scale = std::pow(mdp.discount, d);
    auto from_start = [&](double j) { return filler + scale * j; };
    std::vector<Summary> row;
    OptimalAugmented optimal;
    BPQL_RETURN_IF_ERROR(OptimalAugmentedPolicy(mdp, space, 0.0, {}, &optimal));
    row.push_back(Summarise({from_start(law.dot(optimal.values))}));
    double uniform = 0.0;
    BPQL_RETURN_IF_ERROR(ExactReturn(mdp, space, UniformPolicy(space), 0.0, law, &uniform));
    row.push_back(Summarise({from_start(uniform)}));
    for (BetaCritic critic : {BetaCritic::kSampled, BetaCritic::kProjected}) {
      double value = 0.0;
      BPQL_RETURN_IF_ERROR(BpqlPolicyIterationReturn(mdp, space, critic, pi_alpha, law, &value, nullptr));
      row.push_back(Summarise({from_start(value)}));
    }
    for (LearnerKind kind : kinds) {
      std::vector<double> returns;
      for (int seed = 0; seed < seeds; ++seed) {
        LearnerOptions lo = base;
        lo.kind = kind;
        lo.seed = static_cast<std::uint64_t>(seed);
        TrainingOptions to;
        to.steps = learn.steps;
        to.simulator = sim;
        to.simulator.observation_delay = sweep_action ? 0 : delay;
        to.simulator.action_delay = sweep_action ? delay : learn.action_delay;
        to.simulator.seed = static_cast<std::uint64_t>(seed) + 1;
        std::unique_ptr<TabularLearner> learner;
        BPQL_RETURN_IF_ERROR(MakeLearner(mdp, space, lo, &learner));
        BPQL_RETURN_IF_ERROR(Train(mdp, to, learner.get()));
        double value = 0.0;
        BPQL_RETURN_IF_ERROR(ExactReturn(mdp, space, learner->AugmentedPolicy(), 0.0, law, &value));
        returns.push_back(from_start(value));
      }
      row.push_back(Summarise(returns));
    }
    table.push_back(row);
    if (!quiet) std::fprintf(stderr, "bpql sweep: delay %d done\n", delay);
  }

  std::string text = fmt::format(
      "bpql sweep: {} (n = {}, m = {}, gamma = {}), swept: {} delay d{}, {} steps x {} seeds, alpha {}{}, exploration {}\n"
      "exact discounted return from the first step (alpha = 0) of the final policy, mean +- std over seeds; bpql-pi-*: exact BPQL policy iteration "
      "(alpha {})\n",
      PrintableText(mdp.name), mdp.num_states, mdp.num_actions, mdp.discount, delay_kind,
      learn.action_delay > 0 ? fmt::format(" (+ action delay {})", learn.action_delay) : std::string(), learn.steps, seeds,
      learn.alpha,
      learn.auto_alpha ? " (auto)" : "", learn.exploration, pi_alpha);
  text += fmt::format("{:>5}", "d");
  for (const auto& name : names) text += fmt::format(" {:>19}", name);
  text += "\n";
  std::ostringstream csv;
  csv << "delay,total_delay,algorithm,mean,std,min,max,runs\n";
  for (int delay = 0; delay <= max_delay; ++delay) {
    text += fmt::format("{:>5}", delay);
    for (std::size_t c = 0; c < names.size(); ++c) {
      const Summary& s = table[static_cast<std::size_t>(delay)][c];
      text += s.runs > 1 ? fmt::format(" {:>10.4f} ± {:<6.4f}", s.mean, s.std) : fmt::format(" {:>10.4f}        ", s.mean);
      csv << fmt::format("{},{},{},{:.17g},{:.17g},{:.17g},{:.17g},{}\n", delay, delay + learn.action_delay, names[c],
                         s.mean, s.std, s.min, s.max, s.runs);
    }
    text += "\n";
  }
  StagedOutputs outputs;  // the CSV and the picture appear together or not at all
  if (!csv_path.empty())
    BPQL_RETURN_IF_ERROR(outputs.Stage(csv_path, csv.str()));
  if (!plot_path.empty()) {
    // The script is constants and numbers only; the title (with the MDP's name) and the
    // curve names travel as ARG2 and ARG3 (gnuplot.hpp).
    std::string terminal;
    BPQL_RETURN_IF_ERROR(GnuplotTerminalFor(plot_path, "--plot", &terminal));
    std::ostringstream gp;
    gp.precision(17);
    gp << "set terminal " << terminal << "\nset output OUTPUT\nset title ARG2\n"
       << "set xlabel '" << delay_kind << " delay d'\nset ylabel 'discounted return'\nset key outside right\nset grid\n"
       << "set xtics 1\nset xrange [-0.3:" << max_delay + 0.3 << "]\n"
       << GnuplotSplitLabels(names.size());
    gp << "plot ";
    for (std::size_t c = 0; c < names.size(); ++c) {
      if (c > 0) gp << ", \\\n     ";
      if (c < 4) {
        gp << "'-' using 1:2 with linespoints dt " << (c == 0 ? 1 : 2) << " lw 2 title LABEL[" << c + 1 << "]";
      } else {
        gp << "'-' using 1:2:3 with yerrorlines lw 2 title LABEL[" << c + 1 << "]";
      }
    }
    gp << "\n";
    for (std::size_t c = 0; c < names.size(); ++c) {
      for (int delay = 0; delay <= max_delay; ++delay) {
        const Summary& s = table[static_cast<std::size_t>(delay)][c];
        gp << delay << " " << s.mean << " " << s.std << "\n";
      }
      gp << "e\n";
    }
    const std::string title = fmt::format("{}: exact return of the learned policy against the delay ({} steps, {} seeds)",
                                          mdp.name, learn.steps, seeds);
    std::string picture;
    BPQL_RETURN_IF_ERROR(RunGnuplot(gp.str(), {PrintableText(title), JoinGnuplotLabels(names)}, plot_path, &picture));
    BPQL_RETURN_IF_ERROR(outputs.Stage(plot_path, picture));
  }
  BPQL_RETURN_IF_ERROR(outputs.Commit());
  if (!quiet) std::fputs(text.c_str(), stdout);
  return Status::Ok();
}

}  // namespace

int RunSweep(const std::vector<std::string>& args) { return ReportFailure("sweep", Sweep(args)); }

}  // namespace bpql::cli
