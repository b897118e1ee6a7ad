// bpql report: experiment folders (bpql train --seeds) compared as Agarwal et al. (2021)
// propose: per agent, the interquartile mean, median, mean and optimality gap of the
// normalised scores over all tasks and seeds, with stratified bootstrap 95 % intervals, and the
// probability of improvement between every two agents (aggregate_metrics.hpp).
#include <cstdio>
#include <filesystem>
#include <algorithm>
#include <cmath>
#include <limits>
#include <map>
#include <set>
#include <sstream>

#include <boost/program_options.hpp>
#include <fmt/format.h>
#include <nlohmann/json.hpp>

#include "bpql/deep/agents/agent.hpp"
#include "bpql/deep/training/aggregate_metrics.hpp"
#include "bpql/deep/training/multi_seed.hpp"
#include "bpql/deep/training/seed_statistics.hpp"
#include "bpql/support/file_io.hpp"
#include "commands.hpp"
#include "gnuplot.hpp"
#include "option_rows.hpp"
#include "parse_options.hpp"

namespace bpql::cli {

namespace po = boost::program_options;

namespace {

struct ReportArgs {
  int score = 0;  // 0: the final evaluation, 1: the mean of the last three
  std::string reference, json, plot;
  int reps = 2000;
  long seed = 0;
};

const OptionWord kScoreWords[] = {{"final", 0}, {"last3", 1}};

const OptionRow<ReportArgs> kReportRows[] = {
    {.name = "score", .form = OptionForm::kWord, .field = OptionMember<&ReportArgs::score>(),
     .help = "each seed's score: final (its last evaluation) or last3 (the mean of its last three)", .words = kScoreWords},
    {.name = "reference", .form = OptionForm::kText, .field = OptionMember<&ReportArgs::reference>(),
     .help = "JSON file {\"TASK\": {\"random\": R, \"reference\": S}, ...}: scores normalised as (x - R) / (S - R); "
             "needed when the folders hold more than one task",
     .show_default = false, .value_name = "FILE"},
    {.name = "reps", .field = OptionMember<&ReportArgs::reps>(), .help = "stratified bootstrap resamples", .low = 1,
     .high = 1000000},
    {.name = "seed", .field = OptionMember<&ReportArgs::seed>(), .help = "seed of the bootstrap's draws", .low = 0},
    {.name = "plot", .form = OptionForm::kText, .field = OptionMember<&ReportArgs::plot>(),
     .help = "also draw the IQM with its interval per agent and the performance profiles to FILE (.png, .svg or "
             ".pdf; gnuplot)",
     .show_default = false, .value_name = "FILE"},
    {.name = "json", .form = OptionForm::kText, .field = OptionMember<&ReportArgs::json>(),
     .help = "also write the report as JSON (bpql-report/1) to FILE, atomically", .show_default = false,
     .value_name = "FILE"},
};

// (random, reference) per task, from --reference.
Status ReadReferences(const std::string& path, std::map<std::string, std::pair<double, double>>* references) {
  std::string text;
  BPQL_RETURN_IF_ERROR(ReadRegularFile(path, &text));
  const nlohmann::json doc = nlohmann::json::parse(text, nullptr, false);
  const std::string where = PrintableText(path);
  if (doc.is_discarded() || !doc.is_object())
    return Status::InvalidArgument(where + ": not a JSON object of tasks");
  for (const auto& [task, entry] : doc.items()) {
    if (!entry.is_object() || !entry.contains("random") || !entry.contains("reference") ||
        !entry.at("random").is_number() || !entry.at("reference").is_number())
      return Status::InvalidArgument(fmt::format("{}: task '{}' needs numbers \"random\" and \"reference\"", where,
                                                 PrintableText(task)));
    const double r = entry.at("random").get<double>(), s = entry.at("reference").get<double>();
    if (!std::isfinite(r) || !std::isfinite(s) || r == s)
      return Status::InvalidArgument(fmt::format("{}: task '{}': random and reference must be finite and differ", where,
                                                 PrintableText(task)));
    (*references)[task] = {r, s};
  }
  return Status::Ok();
}

std::string Interval(const deep::IntervalEstimate& e) { return fmt::format("{:.3f} [{:.3f}, {:.3f}]", e.point, e.low, e.high); }

// The report's picture: left, each agent's IQM with its 95 % interval; right, the performance
// profiles. The script is constants only; the agents' names are labels (ARG3), the numbers a
// data file.
Status DrawReport(const nlohmann::json& doc, const std::string& terminal, const std::string& out) {
  std::vector<std::string> labels;
  std::ostringstream data, script;
  data.precision(17);
  int k = 0;
  for (const auto& [agent, a] : doc.at("agents").items()) {
    labels.push_back(agent);
    data << k << " " << a.at("iqm").at("point").get<double>() << " " << a.at("iqm").at("ci95")[0].get<double>() << " "
         << a.at("iqm").at("ci95")[1].get<double>() << "\n";
    ++k;
  }
  data << "\n\n";
  const nlohmann::json& profile = doc.at("performance_profile");
  for (const std::string& agent : labels) {
    for (std::size_t i = 0; i < profile.at("tau").size(); ++i)
      data << profile.at("tau")[i].get<double>() << " " << profile.at(agent)[i].get<double>() << "\n";
    data << "\n\n";
  }
  script << "set terminal " << terminal << "\nset output OUTPUT\n" << GnuplotSplitLabels(labels.size())
         << "set multiplot layout 1,2\nset title 'IQM with 95% stratified bootstrap interval'\nset grid\n"
         << "set ytics (";
  for (std::size_t i = 0; i < labels.size(); ++i) script << (i ? ", " : "") << "LABEL[" << i + 1 << "] " << i;
  script << ")\nset yrange [-1:" << labels.size() << "]\nset xlabel ARG2\nset xtics rotate by -30\n"
         << "plot DATA index 0 using 2:1:3:4 with xerrorbars pt 7 notitle\n"
         << "set title 'performance profiles'\nset ytics auto\nset yrange [0:1.05]\nset xlabel ARG2\nset xtics norotate\n"
         << "set ylabel 'fraction of runs with score > tau'\nset key below\nplot ";
  for (std::size_t i = 0; i < labels.size(); ++i)
    script << (i ? ", " : "") << "DATA index " << i + 1 << " using 1:2 with steps lw 2 title LABEL[" << i + 1 << "]";
  script << "\nunset multiplot\n";
  const std::string axis = doc.at("normalised").get<bool>() ? "normalised score" : "return";
  std::string picture;
  BPQL_RETURN_IF_ERROR(RunGnuplot(script.str(), {axis, JoinGnuplotLabels(labels)}, out, &picture, data.str()));
  return WriteFileAtomically(out, picture);
}

Status ReportCommand(const std::vector<std::string>& args) {
  ReportArgs a;
  po::options_description desc(
      "bpql report: compare agents over tasks and seeds from experiment folders (bpql train --seeds), as\n"
      "Agarwal et al. (NeurIPS 2021) propose: per agent the interquartile mean, median, mean and\n"
      "optimality gap of the normalised scores with stratified bootstrap 95% intervals, and the\n"
      "probability of improvement of each agent over each other. An agent is an algorithm and its delay;\n"
      "a task is the environment.\n\nusage: bpql report EXPERIMENT... [--reference FILE] [--score final|last3] [--plot FILE]\n\noptions");
  AddHelpOption(&desc);
  AddOptionRows(std::span<const OptionRow<ReportArgs>>(kReportRows), a, &desc);
  po::positional_options_description positional;
  AddPositionalArguments("experiments", "experiment folders", -1, &desc, &positional);
  po::variables_map vm;
  BPQL_RETURN_IF_ERROR(ParseArguments("report", desc, args, &vm, &positional));
  if (vm.count("help")) {
    std::ostringstream text;
    text << desc << "\nExit status: 0 success, 2 bad input (a folder that is not a finished experiment, a task "
                    "without its reference).\n";
    std::printf("%s", text.str().c_str());
    return Status::Ok();
  }
  BPQL_RETURN_IF_ERROR(ApplyOptionRows(std::span<const OptionRow<ReportArgs>>(kReportRows), vm, &a));
  BPQL_RETURN_IF_ERROR(CheckOptionRanges(std::span<const OptionRow<ReportArgs>>(kReportRows), a));
  if (!vm.count("experiments")) return Status::InvalidArgument("name at least one experiment folder");
  if (!a.json.empty()) BPQL_RETURN_IF_ERROR(CheckWritableOutput(a.json, "--json"));
  std::string terminal;
  if (!a.plot.empty()) {
    BPQL_RETURN_IF_ERROR(GnuplotTerminalFor(a.plot, "--plot", &terminal));
    BPQL_RETURN_IF_ERROR(CheckWritableOutput(a.plot, "--plot"));
  }
  // scores[agent][task] = the seeds' scores.
  std::map<std::string, std::map<std::string, std::vector<double>>> scores;
  std::map<std::string, std::vector<std::string>> folders;
  for (const std::string& dir : vm["experiments"].as<std::vector<std::string>>()) {
    if (!deep::IsExperimentFolder(dir))
      return Status::InvalidArgument(fmt::format("{}: not an experiment folder (no seeds.json: bpql train --seeds writes one)",
                                                 PrintableText(dir)));
    deep::TrainConfig config;
    std::vector<std::uint64_t> seeds;
    BPQL_RETURN_IF_ERROR(deep::ReadExperiment(dir, &config, &seeds));
    deep::ExperimentSummary summary;
    BPQL_RETURN_IF_ERROR(deep::SummarizeExperiment(dir, seeds, &summary));
    const std::string agent = fmt::format("{} d={}", deep::AlgorithmName(config.agent.algorithm),
                                          deep::ObservationDelay(config) + config.action_delay);
    std::vector<double>& runs = scores[agent][config.env];
    for (const deep::SeedSummary& s : summary.seeds) runs.push_back(a.score == 0 ? s.final_eval : s.last3_mean);
    folders[agent].push_back(dir);
  }
  std::set<std::string> tasks;
  for (const auto& [agent, by_task] : scores)
    for (const auto& [task, runs] : by_task) tasks.insert(task);
  for (const auto& [agent, by_task] : scores)
    for (const std::string& task : tasks)
      if (!by_task.count(task))
        return Status::InvalidArgument(fmt::format("agent '{}' has no experiment on task '{}' (every agent needs every task)",
                                                   agent, PrintableText(task)));
  std::map<std::string, std::pair<double, double>> references;
  if (!a.reference.empty()) BPQL_RETURN_IF_ERROR(ReadReferences(a.reference, &references));
  if (a.reference.empty() && tasks.size() > 1)
    return Status::InvalidArgument(fmt::format("the folders hold {} tasks, whose returns have no common scale: give "
                                               "--reference FILE with each task's random and reference score",
                                               tasks.size()));
  for (const std::string& task : tasks)
    if (!a.reference.empty() && !references.count(task))
      return Status::InvalidArgument(fmt::format("{}: no reference for task '{}'", PrintableText(a.reference),
                                                 PrintableText(task)));
  std::map<std::string, deep::ScoreMatrix> matrices;
  for (const auto& [agent, by_task] : scores)
    for (const std::string& task : tasks) {
      std::vector<double> runs = by_task.at(task);
      if (!a.reference.empty())
        for (double& v : runs) v = (v - references[task].first) / (references[task].second - references[task].first);
      matrices[agent].push_back(runs);
    }
  nlohmann::json doc = {{"format", "bpql-report/1"}, {"score", a.score == 0 ? "final" : "last3"},
                        {"normalised", !a.reference.empty()}, {"reps", a.reps}, {"seed", a.seed},
                        {"tasks", std::vector<std::string>(tasks.begin(), tasks.end())}};
  std::printf("%-22s %-28s %-28s %-28s %-28s\n", "agent", "IQM [95% CI]", "median", "mean", "optimality gap");
  for (const auto& [agent, matrix] : matrices) {
    deep::AggregateIntervals e;
    BPQL_RETURN_IF_ERROR(deep::BootstrapAggregateIntervals(matrix, a.reps, static_cast<std::uint64_t>(a.seed), &e));
    std::printf("%-22s %-28s %-28s %-28s %-28s\n", PrintableText(agent).c_str(), Interval(e.iqm).c_str(),
                Interval(e.median).c_str(), Interval(e.mean).c_str(), Interval(e.optimality_gap).c_str());
    auto j = [](const deep::IntervalEstimate& x) { return nlohmann::json{{"point", x.point}, {"ci95", {x.low, x.high}}}; };
    doc["agents"][agent] = {{"folders", folders[agent]}, {"scores", matrix}, {"iqm", j(e.iqm)}, {"median", j(e.median)},
                            {"mean", j(e.mean)}, {"optimality_gap", j(e.optimality_gap)}};
  }
  // The performance profiles on 21 thresholds from the lowest score to the highest.
  double lowest = std::numeric_limits<double>::infinity(), highest = -lowest;
  for (const auto& [agent, matrix] : matrices)
    for (const auto& task : matrix)
      for (double v : task) lowest = std::min(lowest, v), highest = std::max(highest, v);
  std::vector<double> taus;
  for (int i = 0; i <= 20; ++i) taus.push_back(lowest + (highest - lowest) * i / 20.0);
  doc["performance_profile"]["tau"] = taus;
  for (const auto& [agent, matrix] : matrices) doc["performance_profile"][agent] = deep::PerformanceProfile(matrix, taus);
  for (const auto& [x, mx] : matrices)
    for (const auto& [y, my] : matrices) {
      if (x == y) continue;
      const double p = deep::ProbabilityOfImprovement(mx, my);
      std::printf("P(%s > %s) = %.3f\n", PrintableText(x).c_str(), PrintableText(y).c_str(), p);
      doc["probability_of_improvement"].push_back({{"x", x}, {"y", y}, {"p", p}});
    }
  if (!a.plot.empty()) BPQL_RETURN_IF_ERROR(DrawReport(doc, terminal, a.plot));
  if (!a.json.empty()) BPQL_RETURN_IF_ERROR(WriteFileAtomically(a.json, doc.dump(1) + "\n"));
  return Status::Ok();
}

}  // namespace

int RunReport(const std::vector<std::string>& args) { return ReportFailure("report", ReportCommand(args)); }

}  // namespace bpql::cli
