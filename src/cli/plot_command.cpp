// bpql plot: learning curves of several run folders on one picture, drawn by gnuplot
// (gnuplot.hpp: no user text ever reaches it as code). A single run: its evaluation mean,
// shaded +- the std over its evaluation episodes. An experiment over seeds (multi_seed.hpp):
// the mean over seeds, shaded with the 95 % confidence interval across seeds. Runs averaged by
// bench/average_runs.py: their mean, shaded +- the std across them. The legend says which band
// each curve has.
#include <cstdint>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <sstream>

#include <boost/program_options.hpp>
#include <nlohmann/json.hpp>

#include "bpql/deep/training/multi_seed.hpp"
#include "bpql/deep/training/run_files.hpp"
#include "bpql/support/file_io.hpp"
#include "commands.hpp"
#include "option_rows.hpp"
#include "gnuplot.hpp"
#include "parse_options.hpp"

namespace bpql::cli {

namespace po = boost::program_options;

namespace {

// A curve: at each step the line's value and the band's low and high ends.
struct CurveRow {
  long step;
  double mean, low, high;
};
struct Curve {
  std::string label;
  std::vector<CurveRow> rows;
};

// DIR/averaged.json of bench/average_runs.py ({"format": "bpql-averaged-runs/1", "runs": N}):
// *runs = N, or 0 when the file is absent; an error message (one line naming the file) when
// it is there and malformed.
std::string ReadAveragedRuns(const std::string& dir, int* runs) {
  *runs = 0;
  const std::string path = (std::filesystem::path(dir) / "averaged.json").string();
  std::error_code ec;
  if (!std::filesystem::exists(path, ec)) return "";
  std::string text;
  if (Status st = ReadRegularFile(path, &text); !st.ok()) return st.message();
  const nlohmann::json doc = nlohmann::json::parse(text, nullptr, false);
  const std::string source = PrintableText(path);
  if (doc.is_discarded() || !doc.is_object() || !doc.contains("format") ||
      doc.at("format") != "bpql-averaged-runs/1")
    return source + ": not an averaged-runs file (no \"format\": \"bpql-averaged-runs/1\")";
  if (!doc.contains("runs") || !doc.at("runs").is_number_unsigned() || doc.at("runs").get<std::uint64_t>() < 1 ||
      doc.at("runs").get<std::uint64_t>() > 1000000)
    return source + ": key 'runs' must be the number of averaged runs, an integer from 1";
  *runs = static_cast<int>(doc.at("runs").get<std::uint64_t>());
  return "";
}

// Reads DIR/eval.csv, or for an experiment (DIR/seeds.json) its seeds' curves; returns an
// empty message on success. The label is the folder's name and what its band is.
std::string ReadCurve(const std::string& dir, Curve* curve) {
  std::string name = std::filesystem::path(dir).filename().string();
  if (name.empty()) name = std::filesystem::path(dir).parent_path().filename().string();
  if (deep::IsExperimentFolder(dir)) {
    std::vector<deep::SeedCurvePoint> points;
    int seeds = 0;
    if (Status st = deep::ReadSeedCurve(dir, &points, &seeds); !st.ok()) return st.message();
    for (const auto& p : points) curve->rows.push_back({p.step, p.stat.mean, p.stat.ci_low, p.stat.ci_high});
    curve->label = seeds == 1 ? name + " (1 seed, no interval)"
                              : name + " (mean of " + std::to_string(seeds) + " seeds, 95% CI)";
    if (curve->rows.empty()) return dir + ": the experiment's seeds have no evaluation in common yet";
    return "";
  }
  const std::string path = (std::filesystem::path(dir) / "eval.csv").string();
  std::vector<deep::EvalPoint> rows;
  if (Status st = deep::ReadEvalCsv(path, &rows); !st.ok()) return st.message();
  for (const auto& r : rows) curve->rows.push_back({r.step, r.mean, r.mean - r.std, r.mean + r.std});
  // bench/average_runs.py writes eval.csv in a run's columns, its std across the runs it
  // averaged, and says so in averaged.json.
  int averaged = 0;
  if (const std::string error = ReadAveragedRuns(dir, &averaged); !error.empty()) return error;
  curve->label = averaged > 0 ? name + " (mean of " + std::to_string(averaged) + (averaged == 1 ? " run" : " runs") +
                                    ", \u00b1 std across runs)"
                              : name + " (\u00b1 std over eval episodes)";
  return "";
}


// The command's options.
struct PlotArgs {
  std::string out = "curves.png", title = "evaluation return";
};

const OptionRow<PlotArgs> kPlotRows[] = {
    {.name = "out", .form = OptionForm::kText, .field = OptionMember<&PlotArgs::out>(),
     .help = "picture to write: .png, .svg or .pdf (from the extension)"},
    {.name = "title", .form = OptionForm::kText, .field = OptionMember<&PlotArgs::title>(), .help = "plot title"},
};

// The whole command: prints its help or its report; the outcome goes to the one exit path.
Status PlotCommand(const std::vector<std::string>& args) {
  PlotArgs p;
  po::options_description desc(
      "bpql plot: draw the learning curves of run folders written by bpql train on one picture\n"
      "(needs gnuplot): a run's evaluation mean against steps, shaded +- the std over its evaluation\n"
      "episodes; an experiment's (bpql train --seeds) mean over seeds, shaded with the 95% confidence\n"
      "interval across seeds; a folder of bench/average_runs.py, shaded +- the std across its runs\n\nusage: bpql plot [--out FILE] DIR...\n\noptions");
  AddHelpOption(&desc);
  AddOptionRows(std::span<const OptionRow<PlotArgs>>(kPlotRows), p, &desc);
  po::positional_options_description positional;
  AddPositionalArguments("runs", "run folders", -1, &desc, &positional);
  po::variables_map vm;
  BPQL_RETURN_IF_ERROR(ParseArguments("plot", desc, args, &vm, &positional));
  if (vm.count("help")) {
    std::ostringstream text;
    text << desc << "\nExit status: 0 success, 2 bad input (a missing or damaged eval.csv, an output format other than "
                    "png, svg\nor pdf), 1 a failure while running (gnuplot missing or failing).\n";
    std::printf("%s", text.str().c_str());
    return Status::Ok();
  }
  BPQL_RETURN_IF_ERROR(ApplyOptionRows(std::span<const OptionRow<PlotArgs>>(kPlotRows), vm, &p));
  if (!vm.count("runs")) return Status::InvalidArgument("name at least one run folder");
  const std::vector<std::string> dirs = vm["runs"].as<std::vector<std::string>>();
  const std::string &out = p.out, &title = p.title;
  std::vector<Curve> curves(dirs.size());
  for (std::size_t i = 0; i < dirs.size(); ++i) {
    const std::string error = ReadCurve(dirs[i], &curves[i]);
    if (!error.empty()) return Status::InvalidArgument(error);
  }
  std::string terminal;
  BPQL_RETURN_IF_ERROR(GnuplotTerminalFor(out, "--out", &terminal));
  BPQL_RETURN_IF_ERROR(CheckWritableOutput(out, "--out"));
  // The script is constants only: the title and the labels are ARG2 and ARG3, the curves DATA.
  std::ostringstream script;
  script.precision(17);
  script << "set terminal " << terminal << "\nset output OUTPUT\n"
         << "set title ARG2\nset xlabel 'agent steps'\nset ylabel 'return'\n"
         // The legend below the plot (full width: long labels never squeeze the curves), steps
         // in engineering notation (20k, 1M) so that close ticks stay readable.
         << "set key below\nset format x '%.0s%c'\nset grid\nset style fill transparent solid 0.15 noborder\n"
         << GnuplotSplitLabels(curves.size());
  // The curves are blocks of one data file (gnuplot's `index`), never script text.
  script << "plot ";
  std::vector<std::string> labels;
  std::ostringstream data;
  data.precision(17);
  for (std::size_t i = 0; i < curves.size(); ++i) {
    if (i > 0) script << ", ";
    script << "DATA index " << i << " using 1:3:4 with filledcurves lc " << i + 1 << " notitle, "
           << "DATA index " << i << " using 1:2 with linespoints lc " << i + 1 << " pt 7 ps 0.5 title LABEL[" << i + 1
           << "]";
    labels.push_back(curves[i].label);
    for (const auto& r : curves[i].rows) data << r.step << " " << r.mean << " " << r.low << " " << r.high << "\n";
    data << "\n\n";
  }
  script << "\n";
  std::string picture;
  BPQL_RETURN_IF_ERROR(RunGnuplot(script.str(), {PrintableText(title), JoinGnuplotLabels(labels)}, out, &picture, data.str()));
  BPQL_RETURN_IF_ERROR(WriteFileAtomically(out, picture));
  std::printf("wrote %s (%zu curve%s)\n", PrintableText(out).c_str(), curves.size(), curves.size() == 1 ? "" : "s");
  return Status::Ok();
}

}  // namespace

int RunPlot(const std::vector<std::string>& args) { return ReportFailure("plot", PlotCommand(args)); }

}  // namespace bpql::cli
