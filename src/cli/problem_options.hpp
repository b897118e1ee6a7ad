// Options shared by the subcommands that take a tabular problem: which MDP, which delay,
// which augmented policy.
#pragma once

#include <boost/program_options.hpp>
#include <functional>
#include <string>

#include "bpql/delay/augmented.hpp"
#include "bpql/mdp/mdp.hpp"

namespace bpql::cli {

struct ProblemArgs {
  std::string mdp_file, garnet, toy;
  std::uint64_t seed = 0;
  double discount = 0.9;
  bool discount_given = false;
  int delay = 0;
  std::string policy = "uniform";
  /// Checked against the Garnet generator's estimate before it runs (0: available memory).
  std::uint64_t memory_limit_bytes = 0;
  /// Called with a Garnet's (n, m, b) before it is generated, so that the command can refuse
  /// a request that will not fit before spending time and memory on its MDP.
  std::function<Status(int n, int m, int b)> check_request;
};

/// Adds --mdp, --garnet, --seed, --toy, --discount, --delay, --policy.
void AddProblemOptions(boost::program_options::options_description& desc, ProblemArgs& args,
                       const std::string& default_toy, int default_delay, const std::string& default_policy);

/// Builds the MDP from exactly one of --mdp / --garnet / --toy (the default toy if none).
Status LoadProblemMdp(const ProblemArgs& args, FiniteMdp* mdp);

/// Builds π̄ from --policy: FILE | uniform | softmax:SEED:TEMP | lifted:FILE | lifted-softmax:SEED:TEMP.
Status LoadProblemPolicy(const ProblemArgs& args, const FiniteMdp& mdp, const AugmentedSpace& space,
                         RowMatrix* policy);

/// Parses sizes like "8G", "512M", "1000000" (bytes).
Status ParseByteSize(const std::string& text, const std::string& option, std::uint64_t* bytes);

}  // namespace bpql::cli
