// bpql train: runs one training protocol (bpql_core's deep::Train) from command-line options.
#include <cstdio>
#include <filesystem>
#include <sstream>

#include <boost/program_options.hpp>
#include <fmt/format.h>

#include "bpql/deep/nn/parallel.hpp"
#include "bpql/deep/training/run_files.hpp"
#include "bpql/deep/training/trainer.hpp"
#include "bpql/support/file_io.hpp"
#include "bpql/support/parallel.hpp"
#include "commands.hpp"
#include "parse_options.hpp"
#include "problem_options.hpp"

namespace bpql::cli {

namespace po = boost::program_options;

namespace {

bool ParseHidden(const std::string& text, std::vector<int>* sizes) {
  sizes->clear();
  std::stringstream in(text);
  std::string item;
  while (std::getline(in, item, ',')) {
    try {
      std::size_t used = 0;
      const int v = std::stoi(item, &used);
      if (used != item.size() || v <= 0) return false;
      sizes->push_back(v);
    } catch (...) {
      return false;
    }
  }
  return !sizes->empty();
}

// The options that are settings of a run, with their config.json keys: with --resume each
// one given on the command line must equal the run's own value (the run's config.json is
// what a resume follows; a different value would be ignored silently otherwise).
struct SettingKey {
  const char* option;
  const char* json_key;
};
constexpr SettingKey kRunSettings[] = {
    {"env", "env"},
    {"model", "model"},
    {"algo", "algo"},
    {"obs-delay", "obs_delay"},
    {"action-delay", "action_delay"},
    {"seed", "seed"},
    {"warmup", "warmup_steps"},
    {"update-after", "update_after"},
    {"update-every", "update_every"},
    {"eval-every", "eval_every"},
    {"eval-episodes", "eval_episodes"},
    {"log-every", "log_every"},
    {"actuator-noise", "actuator_noise"},
    {"start-actions", "start_actions"},
    {"hidden", "hidden"},
    {"model-hidden", "model_hidden"},
    {"batch", "batch_size"},
    {"lr", "lr"},
    {"gamma", "gamma"},
    {"polyak", "polyak"},
    {"replay", "replay_capacity"},
    {"alpha", "initial_alpha"},
};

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

bool Given(const po::variables_map& vm, const char* option) { return vm.count(option) > 0 && !vm[option].defaulted(); }

// Refuses the settings given with --resume that differ from the run's config.json.
Status CheckResumeSettings(const po::variables_map& vm, const deep::TrainConfig& given, const std::string& dir,
                           const std::string& config_path, const deep::TrainConfig& stored) {
  const nlohmann::json mine = deep::TrainConfigToJson(given), theirs = deep::TrainConfigToJson(stored);
  for (const SettingKey& k : kRunSettings) {
    if (!Given(vm, k.option) || mine.at(k.json_key) == theirs.at(k.json_key)) continue;
    return Status::InvalidArgument(fmt::format("--{} {} differs from the run's {} ({}); a resumed run keeps its settings "
                                               "(only --steps, --threads, --quiet, --memory-limit may be given)",
                                               k.option, Show(mine.at(k.json_key)), Show(theirs.at(k.json_key)),
                                               config_path));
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

}  // namespace

int RunTrain(const std::vector<std::string>& args) {
  deep::TrainConfig c;
  std::string algo = "bpql", hidden = "256,256", model_hidden = "256,256", start_actions = "noop", memory_limit;
  po::options_description desc(
      "bpql train: learn a policy in a delayed environment and write a run folder\n"
      "(config.json, eval.csv with step,mean,std,min,max, losses.csv, checkpoint/, resume/)\n"
      "defaults: the paper's Table 3 and the official code's protocol\n\noptions");
  // clang-format off
  desc.add_options()
      ("help,h", "print this help")
      ("env", po::value(&c.env)->default_value(c.env), "task: pendulum, mountaincar (continuous), cartpole (discrete: discrete SAC agents); MuJoCo: InvertedPendulum, HalfCheetah, Hopper, Walker2d, Swimmer, Reacher")
      ("model", po::value(&c.model_file), "MuJoCo tasks: load this MJCF file instead of the built-in model (e.g. Gymnasium's asset)")
      ("algo", po::value(&algo)->default_value(algo), "agent: bpql, augmented-sac, normal-sac, delayed-sac, sac (sac needs zero delay)")
      ("obs-delay", po::value(&c.obs_delay)->default_value(c.obs_delay), "observation (and reward, done) delay in steps")
      ("action-delay", po::value(&c.action_delay)->default_value(c.action_delay), "action delay in steps; the agent's delay is the sum of both")
      ("steps", po::value(&c.steps)->default_value(c.steps), "agent steps to train for")
      ("seed", po::value(&c.seed)->default_value(c.seed), "seed of everything random (same seed, same curve)")
      ("warmup", po::value(&c.warmup_steps)->default_value(c.warmup_steps), "first steps with uniformly random actions")
      ("update-after", po::value(&c.update_after)->default_value(c.update_after), "no gradient steps before this step")
      ("update-every", po::value(&c.update_every)->default_value(c.update_every), "every k steps do k gradient steps")
      ("eval-every", po::value(&c.eval_every)->default_value(c.eval_every), "evaluate every this many steps (0: at the end only)")
      ("eval-episodes", po::value(&c.eval_episodes)->default_value(c.eval_episodes), "episodes per evaluation (mean action)")
      ("log-every", po::value(&c.log_every)->default_value(c.log_every), "a losses.csv row every this many steps")
      ("actuator-noise", po::value(&c.actuator_noise)->default_value(c.actuator_noise), "std of Gaussian noise added to actions")
      ("start-actions", po::value(&start_actions)->default_value(start_actions), "the first d actions of an episode: noop or random (Algorithm 1 allows both)")
      ("hidden", po::value(&hidden)->default_value(hidden), "hidden layer sizes of actor and critics, comma separated")
      ("model-hidden", po::value(&model_hidden)->default_value(model_hidden), "hidden layer sizes of delayed-sac's forward model")
      ("batch", po::value(&c.agent.batch_size)->default_value(c.agent.batch_size), "minibatch size")
      ("lr", po::value(&c.agent.lr)->default_value(c.agent.lr, "0.0003"), "Adam learning rate of actor, critics, temperature")
      ("gamma", po::value(&c.agent.gamma)->default_value(c.agent.gamma, "0.99"), "discount factor")
      ("polyak", po::value(&c.agent.polyak)->default_value(c.agent.polyak, "0.995"), "target smoothing coefficient (target <- p target + (1-p) online)")
      ("replay", po::value(&c.agent.replay_capacity)->default_value(c.agent.replay_capacity), "replay memory capacity")
      ("alpha", po::value(&c.agent.initial_alpha)->default_value(c.agent.initial_alpha), "initial temperature (tuned towards entropy -|A|)")
      ("out", po::value(&c.run_dir), "run folder to write (required unless --resume)")
      ("overwrite", po::bool_switch(&c.overwrite), "--out may name a folder holding a run: its run files are removed first")
      ("resume", po::value<std::string>(), "continue the run in this folder exactly, up to --steps in total (its other options come from its config.json)")
      ("threads", po::value<std::string>()->default_value("1"),
       "threads inside each update: 1, 2 (the twin critics and the products side by side) or auto (2 where "
       "this process may use two CPUs); 1 by default, so that a seed gives the same bits on any machine")
      ("memory-limit", po::value(&memory_limit)->value_name("SIZE"), "refuse runs whose memory estimate is above SIZE (e.g. 8G); default: the machine's available memory")
      ("quiet", "no progress line");
  // clang-format on
  po::variables_map vm;
  if (!ParseCommandLine("train", desc, args, &vm)) return kExitBadInput;
  if (vm.count("help")) {
    std::ostringstream text;
    text << desc;
    std::printf("%s", text.str().c_str());
    return kExitOk;
  }
  const std::string threads_text = vm["threads"].as<std::string>();
  const int threads = threads_text == "auto" ? std::min(2, AutoParallelThreads())
                      : threads_text == "1"  ? 1
                      : threads_text == "2"  ? 2
                                             : 0;
  if (threads == 0) {
    std::fprintf(stderr, "bpql train: --threads must be 1, 2 or auto, not '%s'\n", PrintableText(threads_text).c_str());
    return kExitBadInput;
  }
  // Every setting is read and checked before anything else happens, with --resume too (there
  // they are compared with the run's own).
  if (!memory_limit.empty())
    if (Status st = ParseByteSize(memory_limit, "--memory-limit", &c.memory_limit_bytes); !st.ok())
      return ReportFailure("train", st);
  if (start_actions != "noop" && start_actions != "random") {
    std::fprintf(stderr, "bpql train: --start-actions must be noop or random, not '%s'\n", PrintableText(start_actions).c_str());
    return kExitBadInput;
  }
  c.random_start_actions = start_actions == "random";
  Status s = deep::ParseAlgorithm(algo, &c.agent.algorithm);
  if (!s.ok()) {
    std::fprintf(stderr, "bpql train: --algo: %s\n", PrintableText(s.message()).c_str());
    return kExitBadInput;
  }
  if (!ParseHidden(hidden, &c.agent.hidden)) {
    std::fprintf(stderr, "bpql train: --hidden '%s' is not a list of positive sizes\n", PrintableText(hidden).c_str());
    return kExitBadInput;
  }
  if (!ParseHidden(model_hidden, &c.agent.model_hidden)) {
    std::fprintf(stderr, "bpql train: --model-hidden '%s' is not a list of positive sizes\n", PrintableText(model_hidden).c_str());
    return kExitBadInput;
  }
  c.agent.threads = threads;
  if (vm.count("resume")) {
    const std::string dir = vm["resume"].as<std::string>();
    const std::string config_path = (std::filesystem::path(dir) / "config.json").string();
    deep::TrainConfig stored;
    // Settings given with --resume are compared with the run's. A folder whose config.json
    // cannot be read yet (a run that holds the lock, a half-made folder) is left to
    // ResumeTraining, which takes the lock first and reports what it finds.
    const bool readable = deep::ReadTrainConfigFile(config_path, &stored).ok();
    s = readable ? CheckResumeSettings(vm, c, dir, config_path, stored) : Status::Ok();
    if (s.ok() && readable && !memory_limit.empty()) {
      stored.memory_limit_bytes = c.memory_limit_bytes;
      s = deep::ValidateTrainConfig(stored);
    }
    deep::TrainResult result;
    const long steps = vm["steps"].defaulted() ? 0 : c.steps;
    if (s.ok()) s = deep::ResumeTraining(dir, steps, !vm.count("quiet"), &result, threads);
    if (!s.ok()) return ReportFailure("train", Status(s.code(), "--resume: " + s.message()));
    const deep::EvalPoint& last = result.evals.back();
    std::printf("resumed %s: final eval %.1f +- %.1f at step %ld; %.1f s (%.0f steps/s, %ld updates in total)\n",
                PrintableText(dir).c_str(), last.mean, last.std, last.step, result.seconds, result.steps_per_second,
                result.updates);
    return kExitOk;
  }
  if (c.run_dir.empty()) {
    std::fprintf(stderr, "bpql train: --out is required (the run folder to write)\n");
    return kExitBadInput;
  }
  c.progress = !vm.count("quiet");
  s = deep::ValidateTrainConfig(c);
  if (!s.ok()) return ReportFailure("train", s);
  deep::TrainResult result;
  s = deep::Train(c, &result);
  if (!s.ok()) return ReportFailure("train", s);
  const deep::EvalPoint& last = result.evals.back();
  std::printf("%s %s d=%d: final eval %.1f +- %.1f over %d episodes; %ld steps in %.1f s (%.0f steps/s, %ld updates, "
              "%d thread%s%s)\n",
              algo.c_str(), c.env.c_str(), c.obs_delay + c.action_delay, last.mean, last.std, c.eval_episodes, c.steps,
              result.seconds, result.steps_per_second, result.updates, threads, threads == 1 ? "" : "s",
              threads_text == "auto" ? ", auto" : "");
  return kExitOk;
}

}  // namespace bpql::cli
