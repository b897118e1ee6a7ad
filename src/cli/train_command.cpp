// bpql train: runs one training protocol (bpql_core's deep::Train) from command-line options.
#include <cstdio>
#include <filesystem>
#include <set>
#include <sstream>
#include <type_traits>
#include <variant>

#include <boost/program_options.hpp>
#include <fmt/format.h>

#include "bpql/deep/nn/parallel.hpp"
#include "bpql/deep/training/run_files.hpp"
#include "bpql/deep/training/train_options.hpp"
#include "bpql/deep/training/trainer.hpp"
#include "bpql/support/file_io.hpp"
#include "commands.hpp"
#include "interruption.hpp"
#include "option_rows.hpp"
#include "parse_options.hpp"
#include "problem_options.hpp"
#include "python_handoff.hpp"
#include "train_command_seeds.hpp"

namespace bpql::cli {

namespace po = boost::program_options;

namespace {

// The row named `option` given, under its name or an alias.
bool GivenSetting(const po::variables_map& vm, const char* option) {
  if (Given(vm, option)) return true;
  for (const deep::TrainAlias& a : deep::TrainAliases())
    for (const char* target : a.options)
      if (target != nullptr && std::string(target) == option && Given(vm, a.name)) return true;
  return false;
}

// After parsing: the switches, and the options given as text, into `config`, with the
// command line's messages; then the aliases (refused together with what they stand for).
Status ApplyOptionTexts(const po::variables_map& vm, deep::TrainConfig* config) {
  for (const deep::TrainAlias& a : deep::TrainAliases())
    for (const char* target : a.options)
      if (target != nullptr && Given(vm, a.name) && Given(vm, target))
        return Status::InvalidArgument(
            fmt::format("--{} and --{} set the same setting: give one of them", a.name, target));
  BPQL_RETURN_IF_ERROR(ApplyOptionRows(deep::TrainOptions(), vm, config));
  for (const deep::TrainAlias& a : deep::TrainAliases())
    if (Given(vm, a.name)) BPQL_RETURN_IF_ERROR(deep::ParseAliasText(a, vm[a.name].as<std::string>(), config));
  return Status::Ok();
}

// A config.json value as the user wrote it: a float setting (lr, gamma, ...) as the float it
// is (0.001, not the 0.0010000000474974513 its double holds).
std::string Show(const nlohmann::json& v) {
  if (v.is_number_float()) {
    const double d = v.get<double>();
    const float f = static_cast<float>(d);
    return static_cast<double>(f) == d ? fmt::format("{}", f) : fmt::format("{}", d);
  }
  return PrintableText(v.dump());
}


}  // namespace

// Refuses the settings given with --resume that differ from the run's config.json.
Status CheckResumeSettings(const po::variables_map& vm, const deep::TrainConfig& given, const std::string& dir,
                           const std::string& config_path, const deep::TrainConfig& stored) {
  const nlohmann::json mine = deep::TrainConfigToJson(given), theirs = deep::TrainConfigToJson(stored);
  for (const deep::TrainOption& o : deep::TrainOptions()) {
    if (o.key == nullptr || !o.fixed_on_resume || !GivenSetting(vm, o.name) || mine.at(o.key) == theirs.at(o.key)) continue;
    return Status::InvalidArgument(fmt::format("--{} {} differs from the run's {} ({}); a resumed run keeps its settings "
                                               "(only --steps, --threads, --quiet, --memory-limit, --resume-every, --tensorboard may be given)",
                                               o.name, Show(mine.at(o.key)), Show(theirs.at(o.key)), config_path));
  }
  if (Given(vm, "out")) {
    std::error_code e1, e2;
    const auto out = std::filesystem::weakly_canonical(given.run_dir, e1), run = std::filesystem::weakly_canonical(dir, e2);
    if (e1 || e2 || out != run)
      return Status::InvalidArgument(fmt::format("--out {} is not the run folder {} (a resumed run writes to its own)",
                                                 PrintableText(given.run_dir), PrintableText(dir)));
  }
  return Status::Ok();
}

namespace {

// The whole command: prints its help or its report; the outcome goes to the one exit path.
Status TrainCommand(const std::vector<std::string>& args) {
  deep::TrainConfig c;
  po::options_description desc(
      "bpql train: learn a policy in a delayed environment and write a run folder\n"
      "(config.json, run_info.json, eval.csv with step,mean,std,min,max, losses.csv, episodes.csv,\n"
      "checkpoint/, resume/, run_summary.json)\n"
      "defaults: the paper's Table 3 and the official code's protocol\n\n"
      "usage: bpql train --env NAME --out DIR [OPTIONS]\n"
      "       bpql train --seeds 0,1,2 --out DIR [--jobs N] [OPTIONS]\n"
      "       bpql train --resume DIR [--steps N] [--threads N]\n\noptions");
  AddHelpOption(&desc);
  AddOptionRows(deep::TrainOptions(), c, &desc);
  AddAliasOptions(deep::TrainAliases(), &desc);
  AddSeedsOptions(&desc);
  po::variables_map vm;
  BPQL_RETURN_IF_ERROR(ParseArguments("train", desc, args, &vm));
  if (vm.count("help")) {
    std::ostringstream text;
    text << desc << "\nExit status: 0 success, 2 bad input or a request refused up front (a run folder that holds a "
                    "run,\na memory estimate that does not fit), 1 a failure while running, 3 a non-finite loss or "
                    "return.\n";
    std::printf("%s", text.str().c_str());
    return Status::Ok();
  }
  // Every setting is read and checked before anything else happens, with --resume too (there
  // they are compared with the run's own).
  Status s = ApplyOptionTexts(vm, &c);
  if (!s.ok()) return s;
  c.command_line = {"bpql", "train"};
  c.command_line.insert(c.command_line.end(), args.begin(), args.end());
  const int threads = c.agent.threads;
  // A Ctrl-C or kill says how to go on: the folder being written, the experiment's or the run's.
  SayHowToResumeOnInterrupt(vm.count("resume") ? vm["resume"].as<std::string>() : c.run_dir);
  if (UsesSeeds(vm)) return TrainSeedsCommand(vm, &c);
  if (vm.count("resume")) {
    const std::string dir = vm["resume"].as<std::string>();
    if (const std::string task = GymnasiumTaskOfRun(dir); !task.empty()) {
      // Python resumes it (bpql.resume), with the settings of its config.json.
      const std::set<std::string> allowed = {"steps", "threads", "quiet", "memory-limit"};  // bpql.resume's own
      for (const deep::TrainOption& o : deep::TrainOptions())
        if (!allowed.count(o.name) && GivenSetting(vm, o.name))
          return Status::InvalidArgument(fmt::format(
              "--{}: {} is a run on the Gymnasium task '{}', which Python resumes with its own settings (only --steps, "
              "--threads, --quiet, --memory-limit may be given)",
              o.name, PrintableText(dir), PrintableText(task)));
      return HandRunToPython(dir, task,
                             {"resume", dir, std::to_string(GivenSetting(vm, "steps") ? c.steps : 0),
                              std::to_string(threads), c.progress ? "1" : "0", std::to_string(c.memory_limit_bytes)});
    }
    const std::string config_path = (std::filesystem::path(dir) / "config.json").string();
    deep::TrainConfig stored;
    // Settings given with --resume are compared with the run's. A folder whose config.json
    // cannot be read yet (a run that holds the lock, a half-made folder) is left to
    // ResumeTraining, which takes the lock first and reports what it finds.
    const bool readable = deep::ReadTrainConfigFile(config_path, &stored).ok();
    s = readable ? CheckResumeSettings(vm, c, dir, config_path, stored) : Status::Ok();
    if (s.ok() && readable && Given(vm, "memory-limit")) {
      stored.memory_limit_bytes = c.memory_limit_bytes;
      s = deep::ValidateTrainConfig(stored);
    }
    deep::TrainResult result;
    deep::ResumeOptions options;
    options.steps = GivenSetting(vm, "steps") ? c.steps : 0;
    options.progress = c.progress;
    options.tensorboard = c.tensorboard;
    options.resume_every_seconds = c.resume_every_seconds;
    options.threads = threads;
    options.memory_limit_bytes = c.memory_limit_bytes;
    options.command_line = c.command_line;
    if (s.ok()) s = deep::ResumeTraining(dir, options, &result);
    if (!s.ok()) return Status(s.code(), "--resume: " + s.message());
    const deep::EvalPoint& last = result.evals.back();
    std::printf("resumed %s: final eval %.1f +- %.1f at step %ld; %.1f s (%.0f steps/s, %ld updates in total)\n",
                PrintableText(dir).c_str(), last.mean, last.std, last.step, result.seconds, result.steps_per_second,
                result.updates);
    return Status::Ok();
  }
  if (c.run_dir.empty()) return Status::InvalidArgument("--out is required (the run folder to write)");
  BPQL_RETURN_IF_ERROR(deep::ValidateTrainConfig(c));
  deep::TrainResult result;
  BPQL_RETURN_IF_ERROR(deep::Train(c, &result));
  const deep::EvalPoint& last = result.evals.back();
  std::printf("%s %s d=%d: final eval %.1f +- %.1f over %d episodes; %ld steps in %.1f s (%.0f steps/s, %ld updates, "
              "%d thread%s%s)\n",
              deep::AlgorithmName(c.agent.algorithm).c_str(), c.env.c_str(), deep::ObservationDelay(c) + c.action_delay,
              last.mean, last.std, c.eval_episodes, c.steps, result.seconds, result.steps_per_second, result.updates,
              threads, threads == 1 ? "" : "s", vm["threads"].as<std::string>() == "auto" ? ", auto" : "");
  if (result.out_of_order_arrivals >= 0)
    std::printf("random delays %s: the agent waited for D = %d; %ld packets arrived out of order\n",
                PrintableText(c.obs_delay_dist).c_str(), deep::ObservationDelay(c), result.out_of_order_arrivals);
  return Status::Ok();
}

}  // namespace

int RunTrain(const std::vector<std::string>& args) { return ReportFailure("train", TrainCommand(args)); }

}  // namespace bpql::cli
