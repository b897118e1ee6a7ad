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
#include "option_rows.hpp"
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

// The options of `bpql sweep`, as parsed.
struct SweepArgs {
  ProblemArgs problem;
  LearnArgs learn;
  std::string algos_text = "bpql,augmented,normal,model-based", csv_path, plot_path;
  int max_delay = 4, seeds = 3;
  double pi_alpha = 0.05;
  std::string delay_kind = "observation";
  bool quiet = false;
  AuxTableArgs aux_table;
};

// --delay-kind: observation or action.
Status CheckDelayKind(std::string* text) {
  if (*text == "observation" || *text == "action") return Status::Ok();
  return Status::InvalidArgument(fmt::format("'{}' is not observation or action", PrintableText(*text)));
}

// The command's own options, after the problem's and the learners'.
const OptionRow<SweepArgs> kSweepRows[] = {
    {.name = "max-delay", .field = OptionMember<&SweepArgs::max_delay>(), .help = "largest swept delay D (the sweep is 0..D)",
     .low = 0, .high = 12},
    {.name = "delay-kind", .form = OptionForm::kText, .field = OptionMember<&SweepArgs::delay_kind>(),
     .help = "which delay is swept: observation (plus a fixed --action-delay) or action (no observation delay)",
     .canonical = CheckDelayKind},
    {.name = "seeds", .field = OptionMember<&SweepArgs::seeds>(), .help = "runs per (algorithm, delay), seeded 0..K-1", .low = 1},
    {.name = "algos", .form = OptionForm::kText, .field = OptionMember<&SweepArgs::algos_text>(), .help = "comma-separated learners"},
    {.name = "pi-alpha", .form = OptionForm::kReal, .field = OptionMember<&SweepArgs::pi_alpha>(),
     .help = "temperature of the exact BPQL policy iteration columns", .low = 0, .low_open = true},
    {.name = "csv", .form = OptionForm::kText, .field = OptionMember<&SweepArgs::csv_path>(), .help = "write the results as CSV",
     .show_default = false, .value_name = "OUT"},
    {.name = "plot", .form = OptionForm::kText, .field = OptionMember<&SweepArgs::plot_path>(),
     .help = "plot return against delay with gnuplot (.png, .svg or .pdf)", .show_default = false, .value_name = "FILE"},
    {.name = "aux-table", .form = OptionForm::kText,
     .field = OptionMember<&SweepArgs::aux_table, &AuxTableArgs::sizes>(),
     .help = "instead of the learners: the auxiliary-delay table (docs/aux-delay.md) on Garnet(N, M, b) at delay D, the "
             "gap to the optimum of exact policy iteration from each auxiliary delay n = 0..D, over --branchings and "
             "--seeds",
     .show_default = false, .value_name = "N,M,D"},
    {.name = "branchings", .form = OptionForm::kText,
     .field = OptionMember<&SweepArgs::aux_table, &AuxTableArgs::branchings>(),
     .help = "--aux-table: the Garnet branchings swept (the stochasticity knob)", .value_name = "B,..."},
    {.name = "concentrations", .form = OptionForm::kText,
     .field = OptionMember<&SweepArgs::aux_table, &AuxTableArgs::concentrations>(),
     .help = "--aux-table: also sweep the Dirichlet concentration of the Garnet's successor weights (small: nearly "
             "deterministic, large: even over the b successors; default: uniform cut points)",
     .show_default = false, .value_name = "C,..."},
    {.name = "quiet", .form = OptionForm::kSwitch, .field = OptionMember<&SweepArgs::quiet>(), .help = "no table on stdout"},
};
constexpr std::span<const OptionRow<SweepArgs>> SweepRows() { return kSweepRows; }

// The command's options, their defaults and help.
void AddSweepOptions(po::options_description& desc, SweepArgs& a) {
  a.problem.toy = "ring";
  a.problem.delay = 0;
  a.problem.policy = "";
  a.learn.exploration = 0.1;
  a.aux_table.branchings = "1,2,3,4";
  AddProblemOptions(desc, a.problem, ProblemRowSet::kSourceDelayPolicy);
  AddLearnOptions(desc, a.learn);
  AddOptionRows(SweepRows(), a, &desc);
  AddHelpOption(&desc);
}

// Every option read, in the tables' order, and checked against its range.
Status ApplySweepOptions(const po::variables_map& vm, SweepArgs& a) {
  BPQL_RETURN_IF_ERROR(ApplyProblemOptions(vm, ProblemRowSet::kSourceDelayPolicy, &a.problem));
  BPQL_RETURN_IF_ERROR(ApplyLearnOptions(vm, &a.learn));
  BPQL_RETURN_IF_ERROR(ApplyOptionRows(SweepRows(), vm, &a));
  return CheckOptionRanges(SweepRows(), a);
}

// The checks before any work (the learners named, the outputs writable), in the order of the
// command line's messages.
Status CheckSweepArgs(const po::variables_map& vm, SweepArgs& a, std::vector<LearnerKind>* kinds_out) {
  if (vm.count("delay") && !vm["delay"].defaulted()) return Status::InvalidArgument("--delay: not used by sweep (see --max-delay)");
  for (const char* aux_only : {"concentrations", "branchings"})
    if (vm.count(aux_only) && !vm[aux_only].defaulted())
      return Status::InvalidArgument(fmt::format("--{}: only used with --aux-table", aux_only));
  if (!a.problem.policy.empty()) return Status::InvalidArgument("--policy: not used by sweep");
  if (a.delay_kind == "action" && a.learn.action_delay != 0)
    return Status::InvalidArgument("--action-delay: not with --delay-kind action (the swept delay is the action delay)");
  std::vector<LearnerKind>& kinds = *kinds_out;
  kinds.clear();
  for (const std::string& name : SplitList(a.algos_text)) {
    LearnerKind k;
    if (Status st = ParseLearnerKind(name, &k); !st.ok())
      return Status::InvalidArgument(fmt::format("--algos: {}", st.message()));
    kinds.push_back(k);
  }
  if (kinds.empty()) return Status::InvalidArgument("--algos: empty list");
  // Outputs are checked before hours of learning, not after.
  std::vector<NamedOutput> named;
  if (!a.csv_path.empty()) named.push_back({"--csv", a.csv_path});
  if (!a.plot_path.empty()) {
    std::string terminal;
    BPQL_RETURN_IF_ERROR(GnuplotTerminalFor(a.plot_path, "--plot", &terminal));
    named.push_back({"--plot", a.plot_path});
  }
  return CheckWritableOutputs(named);
}

// The row of delay `delay`: the optimum, the uniform policy, exact BPQL policy iteration with
// both critics, then each learner's returns over the seeds, all from the CDMDP's first step.
Status SweepRow(const SweepArgs& a, const FiniteMdp& mdp, const LearnerOptions& base, const SimulatorOptions& sim,
                const std::vector<LearnerKind>& kinds, int delay, std::vector<Summary>* row_out) {
  std::vector<Summary>& row = *row_out;
  row.clear();
  const int d = delay + a.learn.action_delay;
  AugmentedSpace space;
  BPQL_RETURN_IF_ERROR(AugmentedSpace::Create(mdp.num_states, mdp.num_actions, d, &space));
  const Eigen::VectorXd law = InitialAugmentedLaw(mdp, space, sim.filler_action);
  // Returns from the CDMDP's first step (the filler steps included), comparable across d.
  const double filler = FillerReturn(mdp, d, sim.filler_action), scale = std::pow(mdp.discount, d);
  auto from_start = [&](double j) { return filler + scale * j; };
  OptimalAugmented optimal;
  BPQL_RETURN_IF_ERROR(OptimalAugmentedPolicy(mdp, space, 0.0, {}, &optimal));
  row.push_back(Summarise({from_start(law.dot(optimal.values))}));
  double uniform = 0.0;
  BPQL_RETURN_IF_ERROR(ExactReturn(mdp, space, UniformPolicy(space), 0.0, law, &uniform));
  row.push_back(Summarise({from_start(uniform)}));
  for (BetaCritic critic : {BetaCritic::kSampled, BetaCritic::kProjected}) {
    double value = 0.0;
    BPQL_RETURN_IF_ERROR(BpqlPolicyIterationReturn(mdp, space, critic, a.pi_alpha, law, &value, nullptr));
    row.push_back(Summarise({from_start(value)}));
  }
  for (LearnerKind kind : kinds) {
    std::vector<double> returns;
    for (int seed = 0; seed < a.seeds; ++seed) {
      LearnerOptions lo = base;
      lo.kind = kind;
      lo.seed = static_cast<std::uint64_t>(seed);
      TrainingOptions to;
      to.steps = a.learn.steps;
      to.simulator = sim;
      to.simulator.observation_delay = a.delay_kind == "action" ? 0 : delay;
      to.simulator.action_delay = a.delay_kind == "action" ? delay : a.learn.action_delay;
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
  return Status::Ok();
}

// The table on stdout and the CSV, from the rows.
void SweepTable(const SweepArgs& a, const FiniteMdp& mdp, const std::vector<std::string>& names,
                const std::vector<std::vector<Summary>>& table, std::string* text_out, std::string* csv_out) {
  std::string& text = *text_out;
  text = fmt::format(
      "bpql sweep: {} (n = {}, m = {}, gamma = {}), swept: {} delay d{}, {} steps x {} seeds, alpha {}{}, exploration {}\n"
      "exact discounted return from the first step (alpha = 0) of the final policy, mean +- std over seeds; bpql-pi-*: exact BPQL policy iteration "
      "(alpha {})\n",
      PrintableText(mdp.name), mdp.num_states, mdp.num_actions, mdp.discount, a.delay_kind,
      a.learn.action_delay > 0 ? fmt::format(" (+ action delay {})", a.learn.action_delay) : std::string(), a.learn.steps, a.seeds,
      a.learn.alpha,
      a.learn.auto_alpha ? " (auto)" : "", a.learn.exploration, a.pi_alpha);
  text += fmt::format("{:>5}", "d");
  for (const auto& name : names) text += fmt::format(" {:>19}", name);
  text += "\n";
  std::ostringstream csv;
  csv << "delay,total_delay,algorithm,mean,std,min,max,runs\n";
  for (int delay = 0; delay <= a.max_delay; ++delay) {
    text += fmt::format("{:>5}", delay);
    for (std::size_t c = 0; c < names.size(); ++c) {
      const Summary& s = table[static_cast<std::size_t>(delay)][c];
      text += s.runs > 1 ? fmt::format(" {:>10.4f} ± {:<6.4f}", s.mean, s.std) : fmt::format(" {:>10.4f}        ", s.mean);
      csv << fmt::format("{},{},{},{:.17g},{:.17g},{:.17g},{:.17g},{}\n", delay, delay + a.learn.action_delay, names[c],
                         s.mean, s.std, s.min, s.max, s.runs);
    }
    text += "\n";
  }
  *csv_out = csv.str();
}

// The gnuplot script of --plot: constants and numbers only; the title (with the MDP's name)
// and the curve names travel as ARG2 and ARG3 (gnuplot.hpp).
std::string SweepPlotScript(const SweepArgs& a, const std::string& terminal, const std::vector<std::string>& names,
                            const std::vector<std::vector<Summary>>& table) {
  std::ostringstream gp;
  gp.precision(17);
  gp << "set terminal " << terminal << "\nset output OUTPUT\nset title ARG2\n"
     << "set xlabel '" << a.delay_kind << " delay d'\nset ylabel 'discounted return'\nset key outside right\nset grid\n"
     << "set xtics 1\nset xrange [-0.3:" << a.max_delay + 0.3 << "]\n"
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
    for (int delay = 0; delay <= a.max_delay; ++delay) {
      const Summary& s = table[static_cast<std::size_t>(delay)][c];
      gp << delay << " " << s.mean << " " << s.std << "\n";
    }
    gp << "e\n";
  }
  return gp.str();
}

// The whole command: prints its help or its report; the outcome goes to the one exit path.
Status Sweep(const std::vector<std::string>& argv) {
  SweepArgs a;
  po::options_description desc(
      "bpql sweep: over delays 0..D (observation or action) and several seeds, every learner's final exact return\n"
      "(mean +- std over seeds) beside the optimal augmented return and exact BPQL policy iteration.\n\n"
      "usage: bpql sweep [OPTIONS]\n\noptions");
  AddSweepOptions(desc, a);
  po::variables_map vm;
  BPQL_RETURN_IF_ERROR(ParseArguments("sweep", desc, argv, &vm));
  if (!vm.count("help")) BPQL_RETURN_IF_ERROR(ApplySweepOptions(vm, a));
  if (!vm.count("help") && vm.count("aux-table")) {
    for (const char* unused : {"mdp", "madupite-prob", "madupite-cost", "madupite-mode", "garnet", "concentration", "toy",
                               "max-delay", "algos", "delay-kind"})
      if (vm.count(unused) && !vm[unused].defaulted())
        return Status::InvalidArgument(fmt::format("--{}: not used with --aux-table", unused));
    a.aux_table.seeds = a.seeds;
    a.aux_table.discount = a.problem.discount;
    a.aux_table.alpha = a.pi_alpha;
    a.aux_table.csv_path = a.csv_path;
    a.aux_table.plot_path = a.plot_path;
    a.aux_table.quiet = a.quiet;
    return AuxDelayTable(a.aux_table);
  }
  if (vm.count("help")) {
    std::cout << desc
              << "\nReturns are exact: the discounted return from the CDMDP's first step (the d filler steps, then\n"
                 "the alpha = 0 value of the final augmented policy from the law of the first augmented state). --seed seeds the Garnet generator; run k uses seed k. --delay and --policy are\n"
                 "not used. Exit status: 0 success, 2 bad input, 1 a failure while running.\n";
    return Status::Ok();
  }
  std::vector<LearnerKind> kinds;
  BPQL_RETURN_IF_ERROR(CheckSweepArgs(vm, a, &kinds));
  FiniteMdp mdp;
  BPQL_RETURN_IF_ERROR(LoadProblemMdp(a.problem, &mdp));
  LearnerOptions base;
  SimulatorOptions sim;
  BPQL_RETURN_IF_ERROR(BuildLearnOptions(a.learn, 0, mdp.num_actions, &base, &sim));
  // Refuse the largest augmented space up front rather than after hours of smaller ones.
  {
    AugmentedSpace largest;
    BPQL_RETURN_IF_ERROR(AugmentedSpace::Create(mdp.num_states, mdp.num_actions, a.max_delay + a.learn.action_delay, &largest));
    BPQL_RETURN_IF_ERROR(EstimateVerifyMemory(mdp, largest).Check(0));
  }

  // columns: optimal, uniform, bpql-pi-sampled, bpql-pi-projected, then the learners.
  std::vector<std::string> names = {"optimal", "uniform", "bpql-pi-sampled", "bpql-pi-projected"};
  for (LearnerKind k : kinds) names.push_back(LearnerKindName(k));
  std::vector<std::vector<Summary>> table(static_cast<std::size_t>(a.max_delay) + 1);  // [delay][column]
  for (int delay = 0; delay <= a.max_delay; ++delay) {
    BPQL_RETURN_IF_ERROR(SweepRow(a, mdp, base, sim, kinds, delay, &table[static_cast<std::size_t>(delay)]));
    if (!a.quiet) std::fprintf(stderr, "bpql sweep: delay %d done\n", delay);
  }
  std::string text, csv;
  SweepTable(a, mdp, names, table, &text, &csv);
  StagedOutputs outputs;  // the CSV and the picture appear together or not at all
  if (!a.csv_path.empty()) BPQL_RETURN_IF_ERROR(outputs.Stage(a.csv_path, csv));
  if (!a.plot_path.empty()) {
    std::string terminal;
    BPQL_RETURN_IF_ERROR(GnuplotTerminalFor(a.plot_path, "--plot", &terminal));
    const std::string title = fmt::format("{}: exact return of the learned policy against the delay ({} steps, {} seeds)",
                                          mdp.name, a.learn.steps, a.seeds);
    std::string picture;
    const std::string script = SweepPlotScript(a, terminal, names, table);
    BPQL_RETURN_IF_ERROR(RunGnuplot(script, {PrintableText(title), JoinGnuplotLabels(names)}, a.plot_path, &picture));
    BPQL_RETURN_IF_ERROR(outputs.Stage(a.plot_path, picture));
  }
  BPQL_RETURN_IF_ERROR(outputs.Commit());
  if (!a.quiet) std::fputs(text.c_str(), stdout);
  return Status::Ok();
}

}  // namespace

int RunSweep(const std::vector<std::string>& args) { return ReportFailure("sweep", Sweep(args)); }

}  // namespace bpql::cli
