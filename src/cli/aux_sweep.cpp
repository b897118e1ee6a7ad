#include "aux_sweep.hpp"

#include <fmt/format.h>

#include <array>
#include <charconv>
#include <cmath>
#include <cstdio>
#include <sstream>
#include <string>
#include <vector>

#include "bpql/delay/simulator.hpp"
#include "bpql/operators/aux_delay.hpp"
#include "bpql/solvers/aux_policy_iteration.hpp"
#include "bpql/solvers/policy_iteration.hpp"
#include "bpql/support/file_io.hpp"
#include "gnuplot.hpp"

namespace bpql::cli {

namespace {

// A distinct colour per table row however many rows there are (gnuplot's numbered line types
// repeat after eight): hues a golden-ratio step apart, as "#rrggbb".
std::string RowColour(std::size_t row) {
  const double hue = std::fmod(0.07 + 0.618033988749895 * static_cast<double>(row), 1.0) * 6.0;
  const double value = 0.85, chroma = value * 0.75, x = chroma * (1 - std::abs(std::fmod(hue, 2.0) - 1));
  double rgb[3] = {0, 0, 0};
  const int sector = static_cast<int>(hue) % 6;
  const int big[6] = {0, 1, 1, 2, 2, 0}, small[6] = {1, 0, 2, 1, 0, 2};
  rgb[big[sector]] = chroma;
  rgb[small[sector]] = x;
  const double lift = value - chroma;
  const auto byte = [&](double c) { return static_cast<int>(std::lround((c + lift) * 255)); };
  return fmt::format("#{:02x}{:02x}{:02x}", byte(rgb[0]), byte(rgb[1]), byte(rgb[2]));
}

// Comma-separated decimal integers, nothing else; false on any other text.
bool ParseIntegers(const std::string& text, std::vector<int>* out) {
  out->clear();
  std::size_t start = 0;
  while (true) {
    const std::size_t end = std::min(text.find(',', start), text.size());
    int v = 0;
    const char* first = text.data() + start;
    const char* last = text.data() + end;
    const auto [ptr, ec] = std::from_chars(first, last, v);
    if (first == last || ec != std::errc() || ptr != last) return false;
    out->push_back(v);
    if (end == text.size()) return true;
    start = end + 1;
  }
}

// Comma-separated finite positive decimals (std::from_chars, so no locale); false otherwise.
bool ParsePositiveReals(const std::string& text, std::vector<double>* out) {
  out->clear();
  std::size_t start = 0;
  while (true) {
    const std::size_t end = std::min(text.find(',', start), text.size());
    double v = 0;
    const char* first = text.data() + start;
    const char* last = text.data() + end;
    const auto [ptr, ec] = std::from_chars(first, last, v);
    if (first == last || ec != std::errc() || ptr != last || !(v > 0.0) || !std::isfinite(v)) return false;
    out->push_back(v);
    if (end == text.size()) return true;
    start = end + 1;
  }
}

// One row of the table: a Garnet branching and, with --concentrations, a Dirichlet
// concentration (0: the uniform cut points of MakeGarnet).
struct AuxTableRow {
  int branching = 1;
  double concentration = 0.0;
};

// gap[row][n][critic]: a table's numbers, the projected critic first.
using AuxGaps = std::vector<std::vector<std::array<double, 2>>>;

// The tables on stdout: the plain and the soft gap to the optimum per row and auxiliary delay.
std::string AuxTableText(const AuxTableArgs& args, int n, int m, int d, bool dirichlet,
                         const std::vector<AuxTableRow>& rows, const AuxGaps& gap, const AuxGaps& soft_gap,
                         const std::vector<double>& optimum) {
  std::string text = fmt::format(
      "bpql sweep --aux-table: Garnet({}, {}, b), delay d = {}, gamma = {}, seeds 0..{}; exact policy iteration from each "
      "auxiliary delay n at alpha = {}\n"
      "means over seeds, returns from the law of s-bar_0 (the d filler steps left out); P = projected n-critic, "
      "S = sampled n-critic; the optimal column is the plain optimum\n",
      n, m, d, args.discount, args.seeds - 1, args.alpha);
  const auto table = [&](const AuxGaps& values, const char* title) {
    text += title;
    text += dirichlet ? fmt::format("{:>4} {:>8} {:>10}", "b", "c", "optimal") : fmt::format("{:>4} {:>10}", "b", "optimal");
    for (int aux = 0; aux <= d; ++aux)
      text += fmt::format(" {:>9} {:>9}", fmt::format("P n={}", aux), fmt::format("S n={}", aux));
    text += "\n";
    for (std::size_t bi = 0; bi < rows.size(); ++bi) {
      text += dirichlet ? fmt::format("{:>4} {:>8g} {:>10.4f}", rows[bi].branching, rows[bi].concentration, optimum[bi])
                        : fmt::format("{:>4} {:>10.4f}", rows[bi].branching, optimum[bi]);
      // A gap that rounds to zero prints as 0.0000, not -0.0000 (round-off of an exact 0).
      const auto shown = [](double v) { return std::abs(v) < 5e-5 ? 0.0 : v; };
      for (int aux = 0; aux <= d; ++aux)
        text += fmt::format(" {:>9.4f} {:>9.4f}", shown(values[bi][static_cast<std::size_t>(aux)][0]),
                            shown(values[bi][static_cast<std::size_t>(aux)][1]));
      text += "\n";
    }
  };
  table(gap, "plain return (alpha = 0): optimal augmented return - return of the improved policy\n");
  table(soft_gap, fmt::format("soft return at alpha = {}: soft optimum - soft return of the improved policy "
                              "(0 at n = D when every augmented state is recurrent)\n",
                              args.alpha)
                      .c_str());
  return text;
}

// The soft-return gap against n, one colour per row, the projected critic solid and the
// sampled one dashed: the script is constants and numbers only; the labels (`*labels_out`)
// travel as ARG3.
std::string AuxTablePlotScript(const std::string& terminal, int d, bool dirichlet, const std::vector<AuxTableRow>& rows,
                               const AuxGaps& soft_gap, std::vector<std::string>* labels_out) {
  std::vector<std::string>& labels = *labels_out;
  labels.clear();
  for (const AuxTableRow& row : rows)
    for (const char* critic : {"P", "S"})
      labels.push_back(dirichlet ? fmt::format("{} b={} c={:g}", critic, row.branching, row.concentration)
                                 : fmt::format("{} b={}", critic, row.branching));
  std::ostringstream gp;
  gp.precision(17);
  gp << "set terminal " << terminal << "\nset output OUTPUT\nset title ARG2\n"
     << "set xlabel 'auxiliary delay n'\nset ylabel 'soft optimum - soft return'\nset key outside right\nset grid\n"
     << "set xtics 1\nset xrange [-0.2:" << d + 0.2 << "]\n"
     << GnuplotSplitLabels(labels.size()) << "plot ";
  for (std::size_t k = 0; k < labels.size(); ++k) {
    if (k > 0) gp << ", \\\n     ";
    gp << "'-' using 1:2 with linespoints lc rgb '" << RowColour(k / 2) << "' pt " << k / 2 % 13 + 1 << " dt "
       << (k % 2 == 0 ? 1 : 2) << " lw 2 title LABEL[" << k + 1 << "]";
  }
  gp << "\n";
  for (std::size_t bi = 0; bi < rows.size(); ++bi)
    for (int c = 0; c < 2; ++c) {
      for (int aux = 0; aux <= d; ++aux) gp << aux << " " << soft_gap[bi][static_cast<std::size_t>(aux)][c] << "\n";
      gp << "e\n";
    }
  return gp.str();
}

}  // namespace

Status AuxDelayTable(const AuxTableArgs& args) {
  std::vector<int> sizes, branchings;
  if (!ParseIntegers(args.sizes, &sizes) || sizes.size() != 3 || sizes[0] < 1 || sizes[1] < 1 || sizes[2] < 0 ||
      sizes[2] > 8)
    return Status::InvalidArgument(fmt::format(
        "--aux-table: '{}' is not N,M,D (integers, N >= 1, M >= 1, 0 <= D <= 8)", args.sizes));
  const int n = sizes[0], m = sizes[1], d = sizes[2];
  if (!ParseIntegers(args.branchings, &branchings))
    return Status::InvalidArgument(fmt::format("--branchings: '{}' is not a comma-separated list of integers", args.branchings));
  for (int b : branchings)
    if (b < 1 || b > n) return Status::InvalidArgument(fmt::format("--branchings: {} is not in 1..{} (N)", b, n));
  if (args.seeds <= 0) return Status::InvalidArgument(fmt::format("--seeds: {} must be positive", args.seeds));
  if (!(args.alpha > 0.0) || !std::isfinite(args.alpha)) return Status::InvalidArgument("--pi-alpha: must be positive");
  if (!(args.discount > 0.0 && args.discount < 1.0))
    return Status::InvalidArgument(fmt::format("--discount: {} is not in (0, 1)", args.discount));
  std::vector<double> concentrations;
  if (!args.concentrations.empty() && !ParsePositiveReals(args.concentrations, &concentrations))
    return Status::InvalidArgument(fmt::format(
        "--concentrations: '{}' is not a comma-separated list of positive finite numbers", args.concentrations));
  const bool dirichlet = !concentrations.empty();
  if (!dirichlet) concentrations.push_back(0.0);
  std::vector<AuxTableRow> rows;
  for (int b : branchings)
    for (double c : concentrations) rows.push_back({b, c});
  std::vector<NamedOutput> named;
  if (!args.csv_path.empty()) named.push_back({"--csv", args.csv_path});
  std::string terminal;
  if (!args.plot_path.empty()) {
    BPQL_RETURN_IF_ERROR(GnuplotTerminalFor(args.plot_path, "--plot", &terminal));
    named.push_back({"--plot", args.plot_path});
  }
  BPQL_RETURN_IF_ERROR(CheckWritableOutputs(named));
  AugmentedSpace space;
  BPQL_RETURN_IF_ERROR(AugmentedSpace::Create(n, m, d, &space));
  // The largest request first: n = 0 has the widest rollout, n = d the largest systems.
  int widest = 1;
  for (int b : branchings) widest = std::max(widest, b);
  for (int aux = 0; aux <= d; ++aux)
    BPQL_RETURN_IF_ERROR(EstimateAuxDelayMemory(space, aux, widest, 0).Check(0));

  const BetaCritic critics[] = {BetaCritic::kProjected, BetaCritic::kSampled};
  // gap[b][n][critic] summed over seeds, and the optimum's mean.
  AuxGaps gap(rows.size(), std::vector<std::array<double, 2>>(d + 1, {0, 0}));
  AuxGaps soft_gap = gap;
  std::vector<double> optimum(rows.size(), 0.0);
  std::ostringstream csv;
  // The concentration column is there only when the table has one (the original layout stays).
  csv << "branching,seed,aux_delay,critic,return,optimal_return,soft_return,soft_optimal_return,iterations,converged"
      << (dirichlet ? ",concentration\n" : "\n");
  for (std::size_t bi = 0; bi < rows.size(); ++bi) {
    const int branching = rows[bi].branching;
    const double concentration = rows[bi].concentration;
    for (int seed = 0; seed < args.seeds; ++seed) {
      FiniteMdp mdp;
      BPQL_RETURN_IF_ERROR(dirichlet ? MakeGarnet(n, m, branching, static_cast<std::uint64_t>(seed), args.discount,
                                                  concentration, &mdp)
                                     : MakeGarnet(n, m, branching, static_cast<std::uint64_t>(seed), args.discount, &mdp));
      const Eigen::VectorXd law = InitialAugmentedLaw(mdp, space, -1);
      OptimalAugmented optimal;
      BPQL_RETURN_IF_ERROR(OptimalAugmentedPolicy(mdp, space, 0.0, {}, &optimal));
      const double best = law.dot(optimal.values);
      OptimalAugmented soft_optimal;
      BPQL_RETURN_IF_ERROR(OptimalAugmentedPolicy(mdp, space, args.alpha, {}, &soft_optimal));
      const double soft_best = law.dot(soft_optimal.values);
      optimum[bi] += best / args.seeds;
      for (int aux = 0; aux <= d; ++aux)
        for (int c = 0; c < 2; ++c) {
          AuxPolicyIterationOptions options;
          options.aux_delay = aux;
          options.critic = critics[c];
          options.alpha = args.alpha;
          options.initial_law = law;
          AuxPolicyIterationResult result;
          BPQL_RETURN_IF_ERROR(AuxPolicyIteration(mdp, space, options, &result));
          gap[bi][static_cast<std::size_t>(aux)][static_cast<std::size_t>(c)] += (best - result.plain_return) / args.seeds;
          soft_gap[bi][static_cast<std::size_t>(aux)][static_cast<std::size_t>(c)] +=
              (soft_best - result.soft_return) / args.seeds;
          csv << fmt::format("{},{},{},{},{:.17g},{:.17g},{:.17g},{:.17g},{},{}", branching, seed, aux,
                             BetaCriticName(critics[c]), result.plain_return, best, result.soft_return, soft_best,
                             result.iterations, result.converged ? 1 : 0)
              << (dirichlet ? fmt::format(",{}\n", concentration) : std::string("\n"));
        }
    }
    if (!args.quiet) {
      if (dirichlet)
        std::fprintf(stderr, "bpql sweep --aux-table: branching %d, concentration %g done\n", branching, concentration);
      else
        std::fprintf(stderr, "bpql sweep --aux-table: branching %d done\n", branching);
    }
  }
  const std::string text = AuxTableText(args, n, m, d, dirichlet, rows, gap, soft_gap, optimum);
  StagedOutputs outputs;  // the CSV and the picture appear together or not at all
  if (!args.csv_path.empty()) BPQL_RETURN_IF_ERROR(outputs.Stage(args.csv_path, csv.str()));
  if (!args.plot_path.empty()) {
    std::vector<std::string> labels;
    const std::string script = AuxTablePlotScript(terminal, d, dirichlet, rows, soft_gap, &labels);
    const std::string title = fmt::format("Garnet({}, {}, b), d = {}, alpha = {}: policy iteration from each n ({} seed{})",
                                          n, m, d, args.alpha, args.seeds, args.seeds == 1 ? "" : "s");
    std::string picture;
    BPQL_RETURN_IF_ERROR(RunGnuplot(script, {title, JoinGnuplotLabels(labels)}, args.plot_path, &picture));
    BPQL_RETURN_IF_ERROR(outputs.Stage(args.plot_path, picture));
  }
  BPQL_RETURN_IF_ERROR(outputs.Commit());
  if (!args.quiet) std::fputs(text.c_str(), stdout);
  return Status::Ok();
}

}  // namespace bpql::cli
