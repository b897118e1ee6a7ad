// bpql plot: learning curves of several run folders on one picture, drawn by gnuplot
// (gnuplot.hpp: no user text ever reaches it as code). A single run: its evaluation mean; an
// experiment over seeds (multi_seed.hpp): the mean over seeds; runs averaged by
// bench/average_runs.py: their mean. Every kind shaded with the same statistic (--band: the
// 95 % confidence interval of the mean, or +- the std), which the legend names.
#include <algorithm>
#include <cstdio>
#include <filesystem>
#include <sstream>

#include <boost/program_options.hpp>

#include "bpql/support/file_io.hpp"
#include "commands.hpp"
#include "option_rows.hpp"
#include "gnuplot.hpp"
#include "plot_curves.hpp"
#include "parse_options.hpp"

namespace bpql::cli {

namespace po = boost::program_options;

namespace {

// The command's options.
struct PlotArgs {
  std::string out = "curves.png", title = "evaluation return";
  int band = kBandCi95;
};

const OptionWord kBandWords[] = {{"ci95", kBandCi95}, {"std", kBandStd}};

const OptionRow<PlotArgs> kPlotRows[] = {
    {.name = "out", .form = OptionForm::kText, .field = OptionMember<&PlotArgs::out>(),
     .help = "picture to write: .png, .svg or .pdf (from the extension)"},
    {.name = "title", .form = OptionForm::kText, .field = OptionMember<&PlotArgs::title>(), .help = "plot title"},
    {.name = "band", .form = OptionForm::kWord, .field = OptionMember<&PlotArgs::band>(),
     .help = "the band around each curve, the same statistic for every kind of folder: ci95, the 95% confidence "
             "interval of the mean (Student's t over a run's evaluation episodes, an experiment's seeds or the "
             "averaged runs), or std, +- their standard deviation",
     .words = kBandWords},
};

// The whole command: prints its help or its report; the outcome goes to the one exit path.
Status PlotCommand(const std::vector<std::string>& args) {
  PlotArgs p;
  po::options_description desc(
      "bpql plot: draw the learning curves of run folders written by bpql train on one picture\n"
      "(needs gnuplot): a run's evaluation mean against steps, an experiment's (bpql train --seeds) mean\n"
      "over seeds, a folder of bench/average_runs.py's mean over its runs; each shaded with the same\n"
      "band (--band: the 95% confidence interval of the mean by default, or +- the std), which the\n"
      "legend names\n\nusage: bpql plot [--out FILE] [--band ci95|std] DIR...\n\noptions");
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
    const std::string error = ReadCurve(dirs[i], static_cast<Band>(p.band), &curves[i]);
    if (!error.empty()) return Status::InvalidArgument(error);
  }
  long max_step = 1;
  for (const Curve& c : curves)
    for (const CurveRow& r : c.rows) max_step = std::max(max_step, r.step);
  std::string terminal;
  BPQL_RETURN_IF_ERROR(GnuplotTerminalFor(out, "--out", &terminal));
  BPQL_RETURN_IF_ERROR(CheckWritableOutput(out, "--out"));
  // The script is constants only: the title and the labels are ARG2 and ARG3, the curves DATA.
  std::ostringstream script;
  script.precision(17);
  script << "set terminal " << terminal << "\nset output OUTPUT\n"
         << "set title ARG2\nset xlabel 'agent steps'\nset ylabel 'return'\n"
         // The legend below the plot (full width: long labels never squeeze the curves), steps
         // in engineering notation (20k, 1.5M), distinct at every run length (StepTics).
         << "set key below\nset grid\nset style fill transparent solid 0.15 noborder\n" << StepTics(max_step)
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
