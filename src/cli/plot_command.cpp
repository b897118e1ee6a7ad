// bpql plot: learning curves (evaluation mean, shaded +- std) of several run folders on one
// picture, drawn by gnuplot (gnuplot.hpp: no user text ever reaches it as code).
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <sstream>

#include <boost/program_options.hpp>

#include "bpql/deep/training/run_files.hpp"
#include "bpql/support/file_io.hpp"
#include "commands.hpp"
#include "gnuplot.hpp"
#include "parse_options.hpp"

namespace bpql::cli {

namespace po = boost::program_options;

namespace {

struct Curve {
  std::string label;
  std::vector<deep::EvalPoint> rows;
};

// Reads DIR/eval.csv; returns an empty message on success.
std::string ReadCurve(const std::string& dir, Curve* curve) {
  const std::string path = (std::filesystem::path(dir) / "eval.csv").string();
  if (Status st = deep::ReadEvalCsv(path, &curve->rows); !st.ok()) return st.message();
  curve->label = std::filesystem::path(dir).filename().string();
  if (curve->label.empty()) curve->label = std::filesystem::path(dir).parent_path().filename().string();
  return "";
}


// The whole command: prints its help or its report; the outcome goes to the one exit path.
Status PlotCommand(const std::vector<std::string>& args) {
  std::string out = "curves.png", title = "evaluation return";
  std::vector<std::string> dirs;
  po::options_description desc(
      "bpql plot: draw the learning curves (evaluation mean +- std against steps) of run folders\n"
      "written by bpql train on one PNG (needs gnuplot)\n\nusage: bpql plot [--out FILE] DIR...\n\noptions");
  desc.add_options()("help,h", "print this help")("out", po::value(&out)->default_value(out), "picture to write: .png, .svg or .pdf (from the extension)")(
      "title", po::value(&title)->default_value(title), "plot title")("runs", po::value(&dirs), "run folders");
  po::positional_options_description positional;
  positional.add("runs", -1);
  po::variables_map vm;
  BPQL_RETURN_IF_ERROR(ParseArguments("plot", desc, args, &vm, &positional));
  if (vm.count("help")) {
    std::ostringstream text;
    text << desc;
    std::printf("%s", text.str().c_str());
    return Status::Ok();
  }
  if (dirs.empty()) return Status::InvalidArgument("name at least one run folder");
  std::vector<Curve> curves(dirs.size());
  for (std::size_t i = 0; i < dirs.size(); ++i) {
    const std::string error = ReadCurve(dirs[i], &curves[i]);
    if (!error.empty()) return Status::InvalidArgument(error);
  }
  std::string terminal;
  BPQL_RETURN_IF_ERROR(GnuplotTerminalFor(out, "--out", &terminal));
  BPQL_RETURN_IF_ERROR(CheckWritableOutput(out, "--out"));
  // The script is constants and numbers only: the title and the labels are ARG2 and ARG3.
  std::ostringstream script;
  script.precision(17);
  script << "set terminal " << terminal << "\nset output OUTPUT\n"
         << "set title ARG2\nset xlabel 'agent steps'\nset ylabel 'return'\n"
         << "set key outside right\nset grid\nset style fill transparent solid 0.15 noborder\n"
         << GnuplotSplitLabels(curves.size());
  script << "plot ";
  std::vector<std::string> labels;
  for (std::size_t i = 0; i < curves.size(); ++i) {
    if (i > 0) script << ", ";
    script << "'-' using 1:($2-$3):($2+$3) with filledcurves lc " << i + 1 << " notitle, "
           << "'-' using 1:2 with linespoints lc " << i + 1 << " pt 7 ps 0.5 title LABEL[" << i + 1 << "]";
    labels.push_back(curves[i].label);
  }
  script << "\n";
  for (const Curve& c : curves)
    for (int copy = 0; copy < 2; ++copy) {
      for (const auto& r : c.rows) script << r.step << " " << r.mean << " " << r.std << "\n";
      script << "e\n";
    }
  std::string picture;
  BPQL_RETURN_IF_ERROR(RunGnuplot(script.str(), {PrintableText(title), JoinGnuplotLabels(labels)}, out, &picture));
  BPQL_RETURN_IF_ERROR(WriteFileAtomically(out, picture));
  std::printf("wrote %s (%zu runs)\n", PrintableText(out).c_str(), curves.size());
  return Status::Ok();
}

}  // namespace

int RunPlot(const std::vector<std::string>& args) { return ReportFailure("plot", PlotCommand(args)); }

}  // namespace bpql::cli
