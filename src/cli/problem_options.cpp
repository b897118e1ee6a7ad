#include "problem_options.hpp"

#include <fmt/format.h>

#include <charconv>
#include <cmath>

#include "bpql/io/mdp_io.hpp"
#include "bpql/io/petsc_binary.hpp"
#include "bpql/delay/policy.hpp"
#include "option_rows.hpp"

namespace po = boost::program_options;

namespace bpql::cli {

namespace {

// Every part, empty ones included ("3,2,1," is four parts, the last empty), so that a stray
// separator makes a spec malformed instead of being dropped.
std::vector<std::string> Split(const std::string& text, char sep) {
  std::vector<std::string> parts;
  std::size_t start = 0;
  for (std::size_t end; (end = text.find(sep, start)) != std::string::npos; start = end + 1)
    parts.push_back(text.substr(start, end - start));
  parts.push_back(text.substr(start));
  return parts;
}

template <typename T>
bool ParseNumber(const std::string& text, T* value) {
  const char* end = text.data() + text.size();
  auto [ptr, ec] = std::from_chars(text.data(), end, *value);
  return ec == std::errc() && ptr == end && !text.empty();
}

Status ParseSoftmaxSpec(const std::string& spec, const std::string& prefix, std::uint64_t* seed, double* temperature) {
  const auto parts = Split(spec.substr(prefix.size()), ':');
  if (parts.size() != 2 || !ParseNumber(parts[0], seed) || !ParseNumber(parts[1], temperature) || !(*temperature > 0.0))
    return Status::InvalidArgument(
        fmt::format("--policy: '{}' must be {}SEED:TEMP with an integer seed and a temperature > 0", spec, prefix));
  // Named here, not as the NaN probabilities a temperature of 1e-310 would give.
  if (Status t = CheckSoftmaxTemperature(*temperature); !t.ok())
    return Status::InvalidArgument(fmt::format("--policy: '{}': {}", spec, t.message()));
  return Status::Ok();
}

}  // namespace

namespace {

using F = OptionForm;

// The source first, then --delay and --policy (ProblemOptionRows picks a command's).
const OptionRow<ProblemArgs> kProblemRows[] = {
    {.name = "mdp", .form = F::kText, .field = OptionMember<&ProblemArgs::mdp_file>(), .help = "MDP file in the bpql-mdp/1 format",
     .show_default = false, .value_name = "FILE"},
    {.name = "madupite-prob", .form = F::kText, .field = OptionMember<&ProblemArgs::madupite_prob>(),
     .help = "MDP in madupite's layout: the transition tensor, a PETSc binary (n*m) x n matrix, row s*m+a the law "
             "after action a in state s (with --madupite-cost and --madupite-mode; the discount from --discount; "
             "docs/madupite.md)",
     .show_default = false, .value_name = "P.bin"},
    {.name = "madupite-cost", .form = F::kText, .field = OptionMember<&ProblemArgs::madupite_cost>(),
     .help = "MDP in madupite's layout: the stage costs, a PETSc binary n x m matrix", .show_default = false,
     .value_name = "G.bin"},
    {.name = "madupite-mode", .form = F::kText, .field = OptionMember<&ProblemArgs::madupite_mode>(),
     .help = "how to read --madupite-cost, as madupite's -mode: maxreward (rewards as they are) or mincost (costs: "
             "reward = -cost)",
     .show_default = false, .value_name = "MODE"},
    {.name = "garnet", .form = F::kText, .field = OptionMember<&ProblemArgs::garnet>(),
     .help = "random Garnet MDP: N states, M actions, B successors per (s, a)", .show_default = false,
     .value_name = "N,M,B"},
    {.name = "concentration", .form = F::kReal, .field = OptionMember<&ProblemArgs::concentration>(),
     .help = "--garnet: draw each (s, a)'s B successor weights from the symmetric Dirichlet law of concentration C > 0 "
             "(small: nearly deterministic; default: uniform cut points)",
     .show_default = false, .value_name = "C", .given = OptionMember<&ProblemArgs::concentration_given>()},
    {.name = "seed", .field = OptionMember<&ProblemArgs::seed>(), .help = "seed of the Garnet generator"},
    {.name = "toy", .form = F::kText, .field = OptionMember<&ProblemArgs::toy>(),
     .help = "built-in toy MDP: two-state, ring or gridworld (the default is used when no other MDP is given)",
     .value_name = "NAME", .given = OptionMember<&ProblemArgs::toy_given>()},
    {.name = "discount", .form = F::kReal, .field = OptionMember<&ProblemArgs::discount>(),
     .help = "discount in (0, 1) for --garnet and --toy (default 0.9); files carry their own", .show_default = false,
     .value_name = "GAMMA", .given = OptionMember<&ProblemArgs::discount_given>()},
    {.name = "delay", .field = OptionMember<&ProblemArgs::delay>(), .help = "observation delay d >= 0", .low = 0},
    {.name = "policy", .form = F::kText, .field = OptionMember<&ProblemArgs::policy>(),
     .help = "augmented policy: FILE (bpql-policy/1), uniform, softmax:SEED:TEMP (random logits / TEMP per "
             "augmented state), lifted:FILE (a delay-0 policy file lifted through the belief), or "
             "lifted-softmax:SEED:TEMP (a random policy on original states, lifted)",
     .value_name = "SPEC"},
};

}  // namespace

std::vector<OptionRow<ProblemArgs>> ProblemOptionRows(ProblemRowSet set) {
  std::vector<OptionRow<ProblemArgs>> rows;
  for (const OptionRow<ProblemArgs>& o : kProblemRows) {
    const std::string_view name = o.name;
    const bool delay_or_policy = name == "delay" || name == "policy";
    if (set == ProblemRowSet::kSource && delay_or_policy) continue;
    if (set == ProblemRowSet::kSourceAndPolicy && (name == "delay" || name == "seed")) continue;
    rows.push_back(o);
  }
  return rows;
}

void AddProblemOptions(po::options_description& desc, const ProblemArgs& args, ProblemRowSet set) {
  const auto rows = ProblemOptionRows(set);
  AddOptionRows(std::span<const OptionRow<ProblemArgs>>(rows), args, &desc);
}

Status ApplyProblemOptions(const po::variables_map& vm, ProblemRowSet set, ProblemArgs* args) {
  const auto rows = ProblemOptionRows(set);
  const std::span<const OptionRow<ProblemArgs>> view(rows);
  BPQL_RETURN_IF_ERROR(ApplyOptionRows(view, vm, args));
  return CheckOptionRanges(view, *args);
}

bool HasProblemSource(const ProblemArgs& args) {
  return !args.mdp_file.empty() || !args.garnet.empty() || args.toy_given || !args.madupite_prob.empty() ||
         !args.madupite_cost.empty();
}

Status LoadProblemMdp(const ProblemArgs& args, FiniteMdp* mdp) {
  const bool madupite = !args.madupite_prob.empty() || !args.madupite_cost.empty();
  const int sources = !args.mdp_file.empty() + !args.garnet.empty() + args.toy_given + madupite;
  if (sources > 1)
    return Status::InvalidArgument(
        "give at most one of --mdp, --garnet and --toy, or the madupite files (--madupite-prob, --madupite-cost)");
  if (!madupite && !args.madupite_mode.empty())
    return Status::InvalidArgument("--madupite-mode: only used with --madupite-prob and --madupite-cost");
  if (args.concentration_given && args.garnet.empty())
    return Status::InvalidArgument("--concentration: only used with --garnet");
  if (!args.mdp_file.empty()) {
    if (args.discount_given) return Status::InvalidArgument("--discount: not allowed with --mdp (the file sets it)");
    return ReadMdpFile(args.mdp_file, mdp);
  }
  if (!(args.discount > 0.0 && args.discount < 1.0))
    return Status::InvalidArgument(fmt::format("--discount: {} is not in (0, 1)", args.discount));
  if (madupite) {
    if (args.madupite_prob.empty()) return Status::InvalidArgument("--madupite-prob: needed with --madupite-cost");
    if (args.madupite_cost.empty()) return Status::InvalidArgument("--madupite-cost: needed with --madupite-prob");
    if (args.madupite_mode.empty())
      return Status::InvalidArgument("--madupite-mode: needed with the madupite files (maxreward or mincost)");
    MadupiteMode mode;
    BPQL_RETURN_IF_ERROR(ParseMadupiteMode(args.madupite_mode, "--madupite-mode", &mode));
    return ReadMadupiteMdp(args.madupite_prob, args.madupite_cost, mode, args.discount, args.memory_limit_bytes, mdp);
  }
  if (!args.garnet.empty()) {
    const auto parts = Split(args.garnet, ',');
    int n = 0, m = 0, b = 0;
    if (parts.size() != 3 || !ParseNumber(parts[0], &n) || !ParseNumber(parts[1], &m) || !ParseNumber(parts[2], &b) ||
        n <= 0 || m <= 0 || b <= 0)
      return Status::InvalidArgument(fmt::format("--garnet: '{}' must be N,M,B with positive integers", args.garnet));
    if (b > n)
      return Status::InvalidArgument(fmt::format("--garnet: branching {} is more than the {} states", b, n));
    BPQL_RETURN_IF_ERROR(EstimateGarnetMemory(n, m, b).Check(args.memory_limit_bytes));
    if (args.check_request) BPQL_RETURN_IF_ERROR(args.check_request(n, m, b));
    if (args.concentration_given) {
      if (!(args.concentration > 0.0 && std::isfinite(args.concentration)))
        return Status::InvalidArgument(fmt::format("--concentration: {} is not a positive finite number", args.concentration));
      return MakeGarnet(n, m, b, args.seed, args.discount, args.concentration, mdp);
    }
    return MakeGarnet(n, m, b, args.seed, args.discount, mdp);
  }
  return MakeToyMdp(args.toy, args.discount, mdp);
}

Status LoadProblemPolicy(const ProblemArgs& args, const FiniteMdp& mdp, const AugmentedSpace& space,
                         RowMatrix* policy) {
  const std::string& spec = args.policy;
  std::uint64_t seed;
  double temperature;
  if (spec == "uniform") {
    *policy = UniformPolicy(space);
    return Status::Ok();
  }
  if (spec.rfind("softmax:", 0) == 0) {
    BPQL_RETURN_IF_ERROR(ParseSoftmaxSpec(spec, "softmax:", &seed, &temperature));
    *policy = SoftmaxPolicy(space, seed, temperature);
    return Status::Ok();
  }
  if (spec.rfind("lifted-softmax:", 0) == 0 || spec.rfind("lifted:", 0) == 0) {
    AugmentedSpace plain;
    BPQL_RETURN_IF_ERROR(AugmentedSpace::Create(space.num_states(), space.num_actions(), 0, &plain));
    RowMatrix state_policy;
    if (spec.rfind("lifted-softmax:", 0) == 0) {
      BPQL_RETURN_IF_ERROR(ParseSoftmaxSpec(spec, "lifted-softmax:", &seed, &temperature));
      state_policy = SoftmaxPolicy(plain, seed, temperature);
    } else {
      const std::string file = spec.substr(7);
      if (Status read = ReadPolicyFile(file, plain, &state_policy); !read.ok()) {
        // A policy of the augmented states given to lifted: is the likely mistake: say so,
        // rather than that its delay "does not match --delay 0" under --delay d.
        RowMatrix augmented;
        if (space.delay() != 0 && ReadPolicyFile(file, space, &augmented).ok())
          return Status::InvalidArgument(fmt::format(
              "--policy lifted:{0}: is a policy of the augmented states (delay {1}); lifted: takes one of the original "
              "states (a delay-0 policy file) and lifts it through the belief. Give --policy {0} to use it as it is",
              PrintableText(file), space.delay()));
        return read;
      }
    }
    *policy = LiftPolicy(BeliefMatrix(mdp, space), state_policy);
    return Status::Ok();
  }
  return ReadPolicyFile(spec, space, policy);
}

Status ProblemGeneratedPolicy(const ProblemArgs& args, GeneratedPolicy* policy, bool* generated) {
  const std::string& spec = args.policy;
  *generated = false;
  if (spec == "uniform") {
    *policy = GeneratedPolicy{};
    *generated = true;
  } else if (spec.rfind("softmax:", 0) == 0) {
    GeneratedPolicy softmax;
    softmax.softmax = true;
    BPQL_RETURN_IF_ERROR(ParseSoftmaxSpec(spec, "softmax:", &softmax.seed, &softmax.temperature));
    *policy = softmax;
    *generated = true;
  }
  return Status::Ok();
}

}  // namespace bpql::cli
