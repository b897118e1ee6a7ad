// Options shared by the subcommands that take a tabular problem: which MDP, which delay,
// which augmented policy.
#pragma once

#include <boost/program_options.hpp>
#include <functional>
#include <span>
#include <string>
#include <vector>

#include "bpql/delay/augmented.hpp"
#include "bpql/mdp/mdp.hpp"
#include "bpql/support/option_table.hpp"
#include "bpql/verify/verify_request.hpp"

namespace bpql::cli {

struct ProblemArgs {
  std::string mdp_file, garnet;
  /// --toy: the command's default toy (shown in its help) is used when no source is given.
  std::string toy = "two-state";
  bool toy_given = false;
  /// --madupite-prob / --madupite-cost / --madupite-mode: an MDP in madupite's two PETSc
  /// binary files (bpql/io/petsc_binary.hpp), its discount from --discount.
  std::string madupite_prob, madupite_cost, madupite_mode;
  std::uint64_t seed = 0;
  double discount = 0.9;
  bool discount_given = false;
  int delay = 0;
  std::string policy = "uniform";
  /// --concentration: Dirichlet concentration of a Garnet's successor weights (not given:
  /// MakeGarnet's uniform cut points).
  double concentration = 0.0;
  bool concentration_given = false;
  /// Checked against the Garnet generator's estimate before it runs (0: available memory).
  std::uint64_t memory_limit_bytes = 0;
  /// Called with a Garnet's (n, m, b) before it is generated, so that the command can refuse
  /// a request that will not fit before spending time and memory on its MDP.
  std::function<Status(int n, int m, int b)> check_request;
};

/// Which of the problem's options a command takes: the MDP's source (--mdp, --madupite-prob,
/// --madupite-cost, --madupite-mode, --garnet, --concentration, --seed, --toy, --discount;
/// verify, whose delay and policy are its own table's), the source with --delay and --policy
/// (sweep), or the source and --policy without --seed and --delay (learn, whose run table,
/// LearnRunRows, has those for both doors).
enum class ProblemRowSet { kSource, kSourceDelayPolicy, kSourceAndPolicy };

/// The rows of `set`, as rows of the options table over ProblemArgs, in the help's order.
/// Their defaults are `args`' values when registered (the command's toy, delay and policy).
std::vector<OptionRow<ProblemArgs>> ProblemOptionRows(ProblemRowSet set);

/// Registers ProblemOptionRows(set) in `desc`, the help showing `args`' values as the defaults.
void AddProblemOptions(boost::program_options::options_description& desc, const ProblemArgs& args, ProblemRowSet set);

/// Reads the options of AddProblemOptions back into `args` (ApplyOptionRows, then the rows'
/// ranges).
[[nodiscard]] Status ApplyProblemOptions(const boost::program_options::variables_map& vm, ProblemRowSet set,
                                         ProblemArgs* args);

/// Whether an MDP source is given: --mdp, --garnet, --toy or either madupite file (the commands
/// fall back to their default toy otherwise).
bool HasProblemSource(const ProblemArgs& args);

/// Builds the MDP from at most one of --mdp / --madupite-prob with --madupite-cost / --garnet /
/// --toy (the caller sets the default toy when none is given). The madupite files need both
/// files and --madupite-mode (maxreward or mincost, madupite's mandatory -mode), take the
/// discount from --discount (default 0.9; madupite's -discount_factor) and are checked against
/// `memory_limit_bytes` before allocating (ReadMadupiteMdp); --madupite-mode without the files
/// is refused. --garnet is "N,M,B": three decimal integers, N, M, B >= 1 and
/// B <= N, nothing else (no sign, space or extra separator). InvalidArgument naming the
/// option for two sources, --discount with --mdp, a discount outside (0, 1) with --garnet or
/// --toy, --concentration without --garnet or not positive and finite, or a malformed spec; ResourceExhausted when the Garnet's estimate exceeds
/// `memory_limit_bytes`; then `check_request`'s failure; the reader's or generator's
/// otherwise. Nothing is generated before every check has passed.
Status LoadProblemMdp(const ProblemArgs& args, FiniteMdp* mdp);

/// Builds π̄ from --policy: FILE | uniform | softmax:SEED:TEMP | lifted:FILE | lifted-softmax:SEED:TEMP
/// (SEED an unsigned integer, TEMP a number > 0; the lifted forms are a delay-0 policy
/// lifted through the belief of `space`). InvalidArgument naming --policy for a malformed
/// spec; the policy reader's failure, naming the file, otherwise.
Status LoadProblemPolicy(const ProblemArgs& args, const FiniteMdp& mdp, const AugmentedSpace& space,
                         RowMatrix* policy);
/// For the policies generated row by row (uniform, softmax:SEED:T), what the petsc engine
/// generates to build, on each rank, its rows of the policy LoadProblemPolicy would build,
/// bit for bit: *generated = true. For the others (lifted ones, files: built whole)
/// *generated = false and nothing is done.
Status ProblemGeneratedPolicy(const ProblemArgs& args, GeneratedPolicy* policy, bool* generated);

}  // namespace bpql::cli
