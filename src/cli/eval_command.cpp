// bpql eval: the agent of a run folder's checkpoint, evaluated with the run's own protocol
// (deep::TrainedAgent), reported and written as RUN_DIR/eval-<step>.json.
#include <cstdio>
#include <sstream>

#include <boost/program_options.hpp>
#include <fmt/format.h>

#include "bpql/deep/training/trained_agent.hpp"
#include "bpql/support/file_io.hpp"
#include "python_handoff.hpp"
#include "commands.hpp"
#include "option_rows.hpp"
#include "parse_options.hpp"

namespace bpql::cli {

namespace po = boost::program_options;

namespace {

// The command's options.
struct EvalArgs {
  int episodes = 0;  // not given: the run's --eval-episodes
  bool episodes_given = false;
  std::string checkpoint = "latest";
  int threads = 1;
  bool quiet = false;
};

const OptionWord kThreadWords[] = {{"1", 1}, {"2", 2}};

const OptionRow<EvalArgs> kEvalRows[] = {
    {.name = "episodes", .field = OptionMember<&EvalArgs::episodes>(),
     .help = "evaluation episodes (default: the run's --eval-episodes; with it the result is the checkpoint's eval.csv row)",
     .show_default = false, .value_name = "N", .given = OptionMember<&EvalArgs::episodes_given>()},
    {.name = "checkpoint", .form = OptionForm::kText, .field = OptionMember<&EvalArgs::checkpoint>(),
     .help = "the checkpoint to evaluate: latest (checkpoint/), best (checkpoints/best/: the best evaluation's), or "
             "the step of an evaluation whose checkpoint the run kept (bpql train --checkpoint-every)",
     .value_name = "STEP|best|latest"},
    {.name = "threads", .form = OptionForm::kWord, .field = OptionMember<&EvalArgs::threads>(),
     .help = "threads of the agent's products (1 or 2)", .words = kThreadWords},
    {.name = "quiet", .form = OptionForm::kSwitch, .field = OptionMember<&EvalArgs::quiet>(),
     .help = "no report on stdout"},
};

// The whole command: prints its help or its report; the outcome goes to the one exit path.
Status EvalCommand(const std::vector<std::string>& args) {
  EvalArgs e;
  po::options_description desc(
      "bpql eval: evaluate an agent saved in a run folder (by default its checkpoint/, written at the run's\n"
      "last evaluation; --checkpoint best or STEP for the kept ones) with the run's protocol: same task,\n"
      "delays, start actions and evaluation seeds, the policy's mean action. Writes\n"
      "RUN_DIR/eval-<step>.json (bpql-eval/1) atomically.\n\n"
      "usage: bpql eval RUN_DIR [--episodes N] [--checkpoint STEP|best|latest] [--threads N] [--quiet]\n\noptions");
  AddHelpOption(&desc);
  AddOptionRows(std::span<const OptionRow<EvalArgs>>(kEvalRows), e, &desc);
  po::positional_options_description positional;
  AddPositionalArguments("run", "run folder", 1, &desc, &positional);
  po::variables_map vm;
  BPQL_RETURN_IF_ERROR(ParseArguments("eval", desc, args, &vm, &positional));
  if (vm.count("help")) {
    std::ostringstream text;
    text << desc << "\nExit status: 0 success, 2 bad input (a missing or damaged run folder), 1 a failure while "
                    "running, 3 a non-finite return.\n";
    std::printf("%s", text.str().c_str());
    return Status::Ok();
  }
  BPQL_RETURN_IF_ERROR(ApplyOptionRows(std::span<const OptionRow<EvalArgs>>(kEvalRows), vm, &e));
  BPQL_RETURN_IF_ERROR(CheckOptionRanges(std::span<const OptionRow<EvalArgs>>(kEvalRows), e));
  if (!vm.count("run")) return Status::InvalidArgument("name the run folder to evaluate (bpql eval RUN_DIR)");
  const std::string run_dir = vm["run"].as<std::vector<std::string>>().front();
  if (e.episodes_given && e.episodes < 1) return Status::InvalidArgument(fmt::format("--episodes: {} is not >= 1", e.episodes));
  deep::CheckpointChoice choice;
  BPQL_RETURN_IF_ERROR(deep::ParseCheckpointChoice(e.checkpoint, &choice));
  if (const std::string task = GymnasiumTaskOfRun(run_dir); !task.empty())
    return HandRunToPython(run_dir, task,
                           {"eval", run_dir, std::to_string(e.episodes_given ? e.episodes : 0), e.checkpoint,
                            std::to_string(e.threads), e.quiet ? "1" : "0"});
  std::unique_ptr<deep::TrainedAgent> agent;
  BPQL_RETURN_IF_ERROR(deep::TrainedAgent::Load(run_dir, e.threads, deep::EnvironmentFactory(), choice, &agent));
  deep::CheckpointEvaluation result;
  BPQL_RETURN_IF_ERROR(deep::EvaluateCheckpointToFile(*agent, e.episodes_given ? e.episodes : 0, &result));
  if (!e.quiet) std::printf("%s\n", deep::CheckpointEvaluationReport(*agent, result).c_str());
  return Status::Ok();
}

}  // namespace

int RunEval(const std::vector<std::string>& args) { return ReportFailure("eval", EvalCommand(args)); }

}  // namespace bpql::cli
