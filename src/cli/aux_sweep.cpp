#include "aux_sweep.hpp"

#include <fmt/format.h>

#include <array>
#include <charconv>
#include <cmath>
#include <cstdio>
#include <sstream>
#include <vector>

#include "bpql/delay/simulator.hpp"
#include "bpql/operators/aux_delay.hpp"
#include "bpql/solvers/aux_policy_iteration.hpp"
#include "bpql/solvers/policy_iteration.hpp"
#include "bpql/support/file_io.hpp"

namespace bpql::cli {

namespace {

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
  if (!args.csv_path.empty()) BPQL_RETURN_IF_ERROR(CheckWritableOutput(args.csv_path, "--csv"));
  AugmentedSpace space;
  BPQL_RETURN_IF_ERROR(AugmentedSpace::Create(n, m, d, &space));
  // The largest request first: n = 0 has the widest rollout, n = d the largest systems.
  int widest = 1;
  for (int b : branchings) widest = std::max(widest, b);
  for (int aux = 0; aux <= d; ++aux)
    BPQL_RETURN_IF_ERROR(EstimateAuxDelayMemory(space, aux, widest, 0).Check(0));

  const BetaCritic critics[] = {BetaCritic::kProjected, BetaCritic::kSampled};
  // gap[b][n][critic] summed over seeds, and the optimum's mean.
  std::vector<std::vector<std::array<double, 2>>> gap(branchings.size(), std::vector<std::array<double, 2>>(d + 1, {0, 0}));
  std::vector<std::vector<std::array<double, 2>>> soft_gap = gap;
  std::vector<double> optimum(branchings.size(), 0.0);
  std::ostringstream csv;
  csv << "branching,seed,aux_delay,critic,return,optimal_return,soft_return,soft_optimal_return,iterations,converged\n";
  for (std::size_t bi = 0; bi < branchings.size(); ++bi) {
    for (int seed = 0; seed < args.seeds; ++seed) {
      FiniteMdp mdp;
      BPQL_RETURN_IF_ERROR(MakeGarnet(n, m, branchings[bi], static_cast<std::uint64_t>(seed), args.discount, &mdp));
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
          csv << fmt::format("{},{},{},{},{:.17g},{:.17g},{:.17g},{:.17g},{},{}\n", branchings[bi], seed, aux,
                             BetaCriticName(critics[c]), result.plain_return, best, result.soft_return, soft_best,
                             result.iterations, result.converged ? 1 : 0);
        }
    }
    if (!args.quiet) std::fprintf(stderr, "bpql sweep --aux-table: branching %d done\n", branchings[bi]);
  }
  std::string text = fmt::format(
      "bpql sweep --aux-table: Garnet({}, {}, b), delay d = {}, gamma = {}, seeds 0..{}; exact policy iteration from each "
      "auxiliary delay n at alpha = {}\n"
      "means over seeds, returns from the law of s-bar_0 (the d filler steps left out); P = projected n-critic, "
      "S = sampled n-critic; the optimal column is the plain optimum\n",
      n, m, d, args.discount, args.seeds - 1, args.alpha);
  const auto table = [&](const std::vector<std::vector<std::array<double, 2>>>& values, const char* title) {
    text += title;
    text += fmt::format("{:>4} {:>10}", "b", "optimal");
    for (int aux = 0; aux <= d; ++aux)
      text += fmt::format(" {:>9} {:>9}", fmt::format("P n={}", aux), fmt::format("S n={}", aux));
    text += "\n";
    for (std::size_t bi = 0; bi < branchings.size(); ++bi) {
      text += fmt::format("{:>4} {:>10.4f}", branchings[bi], optimum[bi]);
      for (int aux = 0; aux <= d; ++aux)
        text += fmt::format(" {:>9.4f} {:>9.4f}", values[bi][static_cast<std::size_t>(aux)][0],
                            values[bi][static_cast<std::size_t>(aux)][1]);
      text += "\n";
    }
  };
  table(gap, "plain return (alpha = 0): optimal augmented return - return of the improved policy\n");
  table(soft_gap, fmt::format("soft return at alpha = {}: soft optimum - soft return of the improved policy (0 at n = D)\n",
                              args.alpha)
                      .c_str());
  StagedOutputs outputs;
  if (!args.csv_path.empty()) BPQL_RETURN_IF_ERROR(outputs.Stage(args.csv_path, csv.str()));
  BPQL_RETURN_IF_ERROR(outputs.Commit());
  if (!args.quiet) std::fputs(text.c_str(), stdout);
  return Status::Ok();
}

}  // namespace bpql::cli
