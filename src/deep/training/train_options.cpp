#include "bpql/deep/training/train_options.hpp"

#include <algorithm>
#include <cctype>
#include <cerrno>
#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <sstream>
#include <type_traits>

#include <fmt/format.h>
#include <fmt/ranges.h>

#include "bpql/deep/agents/random_delay.hpp"
#include "bpql/deep/agents/registry.hpp"
#include "bpql/deep/envs/environment_names.hpp"
#include "bpql/deep/training/train_memory.hpp"
#include "bpql/support/file_io.hpp"
#include "bpql/support/parallel.hpp"

namespace bpql::deep {

int ObservationDelay(const TrainConfig& config) {
  DelayDistribution dist;
  if (config.obs_delay_dist.empty() || !ParseDelayDistribution(config.obs_delay_dist, &dist).ok()) return config.obs_delay;
  return dist.max_delay();
}

namespace {

// The accessors of the table's rows: OptionMember<&TrainConfig::steps>() and the nested
// OptionMember<&TrainConfig::agent, &AgentConfig::lr>().

constexpr OptionWord kStartActionWords[] = {{"noop", 0}, {"random", 1}};
constexpr OptionWord kOnOffWords[] = {{"off", 0}, {"on", 1}};
constexpr OptionWord kThreadWords[] = {{"1", 1}, {"2", 2}, {"auto", kAutoThreadsWord}};

using F = OptionForm;

// --algo: an agent's name (registry.hpp's ParseAlgorithm and AlgorithmName).
const OptionCodec kAlgorithmCodec = {
    .name = [](int value) { return AlgorithmName(static_cast<Algorithm>(value)); },
    .parse = [](const std::string& text, int* value) {
      Algorithm a{};
      const Status s = ParseAlgorithm(text, &a);
      *value = static_cast<int>(a);
      return s;
    }};
const OptionEnumField<TrainConfig> kAlgorithmField = {
    .get = [](const TrainConfig& c) { return static_cast<int>(c.agent.algorithm); },
    .set = [](TrainConfig& c, int value) { c.agent.algorithm = static_cast<Algorithm>(value); }};


// --env's canonical spelling (environment_names.hpp).
Status CanonicalEnv(std::string* text) { return CanonicalEnvironmentName(text); }

// --model as an absolute path, so that --resume finds it from any folder. A config.json's
// path is kept as written (a resume point recorded it so).
Status AbsolutePath(std::string* text) {
  if (text->empty()) return Status::Ok();
  std::error_code ec;
  const std::filesystem::path absolute = std::filesystem::absolute(*text, ec);
  if (ec) return Status::InvalidArgument(fmt::format("cannot resolve '{}' ({})", *text, ec.message()));
  *text = absolute.lexically_normal().string();
  return Status::Ok();
}

// --obs-delay-dist: a distribution that parses (random_delay.hpp), kept as given; empty: none.
Status CheckDelayDist(std::string* text) {
  if (text->empty()) return Status::Ok();
  DelayDistribution dist;
  return ParseDelayDistribution(*text, &dist);
}

// The rows, in the order of `bpql train --help`. Defaults: TrainConfig's initial values.
const TrainOption kOptions[] = {
    {.name = "env", .key = "env", .form = F::kText, .field = OptionMember<&TrainConfig::env>(),
     .help = "task: pendulum, mountaincar (continuous), cartpole (discrete: discrete SAC agents); MuJoCo: "
             "InvertedPendulum, HalfCheetah, Hopper, Walker2d, Swimmer, Reacher; any case, or the Gymnasium id "
             "(Pendulum-v1, MountainCarContinuous-v0, CartPole-v1, Hopper-v4, ...)",
     .canonical = CanonicalEnv},
    {.name = "model", .key = "model", .form = F::kText, .field = OptionMember<&TrainConfig::model_file>(),
     .help = "MuJoCo tasks: load this MJCF file instead of the built-in model (e.g. Gymnasium's asset)",
     .show_default = false, .optional_in_json = true, .canonical = AbsolutePath, .canonical_in_json = false},
    {.name = "algo", .key = "algo", .form = F::kEnum, .field = kAlgorithmField,
     .help = "agent: bpql, augmented-sac, normal-sac, delayed-sac, sac (sac needs zero delay), ad-sac (see "
             "--aux-delay), vdpo (docs/vdpo.md)",
     .codec = &kAlgorithmCodec},
    {.name = "obs-delay", .key = "obs_delay", .field = OptionMember<&TrainConfig::obs_delay>(),
     .help = "observation (and reward, done) delay in steps", .low = 0},
    {.name = "action-delay", .key = "action_delay", .field = OptionMember<&TrainConfig::action_delay>(),
     .help = "action delay in steps; the agent's delay is the sum of both", .low = 0},
    {.name = "obs-delay-dist", .key = "obs_delay_dist", .form = F::kText, .field = OptionMember<&TrainConfig::obs_delay_dist>(),
     .help = "random observation delay per step instead of a constant one: uniform:LOW:HIGH or probs:p0,p1,...,pD "
             "(P(delay = k) = pk); feedback arrives out of order, the agent waits for the oldest possible packet and "
             "works with the constant delay D (--obs-delay, if given, must be D; docs/random-delays.md)",
     .show_default = false, .value_name = "DIST", .optional_in_json = true, .canonical = CheckDelayDist,
     .canonical_in_json = false},  // config.json's value: ValidateTrainConfig's check, naming the option
    {.name = "aux-delay", .key = "aux_delay", .field = OptionMember<&TrainConfig::agent, &AgentConfig::aux_delay>(),
     .help = "ad-sac: the auxiliary delay n of its critic's state, 0 <= n <= the total delay (0: bpql's critic, "
             "the total delay: augmented-sac's)",
     .low = 0, .optional_in_json = true},
    {.name = "steps", .key = "steps", .field = OptionMember<&TrainConfig::steps>(), .help = "agent steps to train for", .low = 1,
     .fixed_on_resume = false},
    {.name = "seed", .key = "seed", .field = OptionMember<&TrainConfig::seed>(),
     .help = "seed of everything random (same seed, same curve)"},
    {.name = "warmup", .key = "warmup_steps", .field = OptionMember<&TrainConfig::warmup_steps>(),
     .help = "first steps with uniformly random actions", .low = 0},
    {.name = "update-after", .key = "update_after", .field = OptionMember<&TrainConfig::update_after>(),
     .help = "no gradient steps before this step", .low = 0},
    {.name = "update-every", .key = "update_every", .field = OptionMember<&TrainConfig::update_every>(),
     .help = "every k steps do k gradient steps", .low = 1},
    {.name = "eval-every", .key = "eval_every", .field = OptionMember<&TrainConfig::eval_every>(),
     .help = "evaluate every this many steps (0: at the end only)", .low = 0},
    {.name = "eval-episodes", .key = "eval_episodes", .field = OptionMember<&TrainConfig::eval_episodes>(),
     .help = "episodes per evaluation (mean action)", .low = 1},
    {.name = "log-every", .key = "log_every", .field = OptionMember<&TrainConfig::log_every>(),
     .help = "a losses.csv row every this many steps", .low = 1},
    {.name = "actuator-noise", .key = "actuator_noise", .form = F::kReal, .field = OptionMember<&TrainConfig::actuator_noise>(),
     .help = "std of Gaussian noise added to actions", .low = 0},
    {.name = "start-actions", .key = "start_actions", .form = F::kWord, .field = OptionMember<&TrainConfig::random_start_actions>(),
     .help = "the first d actions of an episode: noop or random (Algorithm 1 allows both)", .words = kStartActionWords,
     .optional_in_json = true},
    {.name = "hidden", .key = "hidden", .form = F::kSizes, .field = OptionMember<&TrainConfig::agent, &AgentConfig::hidden>(),
     .help = "hidden layer sizes of actor and critics, comma separated", .min_layers = 1},
    {.name = "model-hidden", .key = "model_hidden", .form = F::kSizes, .field = OptionMember<&TrainConfig::agent, &AgentConfig::model_hidden>(),
     .help = "hidden layer sizes of delayed-sac's forward model"},
    {.name = "batch", .key = "batch_size", .field = OptionMember<&TrainConfig::agent, &AgentConfig::batch_size>(), .help = "minibatch size",
     .low = 1},
    {.name = "lr", .key = "lr", .form = F::kReal, .field = OptionMember<&TrainConfig::agent, &AgentConfig::lr>(),
     .help = "Adam learning rate of actor, critics, temperature (unless --actor-lr, --critic-lr, --alpha-lr)",
     .low = 0, .low_open = true},
    {.name = "actor-lr", .key = "actor_lr", .form = F::kReal, .field = OptionMember<&TrainConfig::agent, &AgentConfig::actor_lr>(),
     .help = "Adam learning rate of the actor (lr: --lr's value)", .low = 0, .low_open = true, .optional_in_json = true,
     .nan_word = "lr", .nan_follows = "lr"},
    {.name = "critic-lr", .key = "critic_lr", .form = F::kReal, .field = OptionMember<&TrainConfig::agent, &AgentConfig::critic_lr>(),
     .help = "Adam learning rate of the twin critics (lr: --lr's value)", .low = 0, .low_open = true,
     .optional_in_json = true, .nan_word = "lr", .nan_follows = "lr"},
    {.name = "alpha-lr", .key = "alpha_lr", .form = F::kReal, .field = OptionMember<&TrainConfig::agent, &AgentConfig::alpha_lr>(),
     .help = "Adam learning rate of the temperature (lr: --lr's value)", .low = 0, .low_open = true,
     .optional_in_json = true, .nan_word = "lr", .nan_follows = "lr"},
    {.name = "gamma", .key = "gamma", .form = F::kReal, .field = OptionMember<&TrainConfig::agent, &AgentConfig::gamma>(),
     .help = "discount factor", .low = 0, .high = 1},
    {.name = "polyak", .key = "polyak", .form = F::kReal, .field = OptionMember<&TrainConfig::agent, &AgentConfig::polyak>(),
     .help = "target smoothing coefficient (target <- p target + (1-p) online; 1 - tau, see --tau); values below "
             "0.5 are refused as a likely tau",
     .low = 0, .high = 1},
    {.name = "replay", .key = "replay_capacity", .field = OptionMember<&TrainConfig::agent, &AgentConfig::replay_capacity>(),
     .help = "replay memory capacity", .low = 1},
    {.name = "alpha", .key = "initial_alpha", .form = F::kReal, .field = OptionMember<&TrainConfig::agent, &AgentConfig::initial_alpha>(),
     .help = "initial temperature (tuned towards --target-entropy)", .low = 0, .low_open = true},
    {.name = "target-entropy", .key = "target_entropy", .form = F::kReal, .field = OptionMember<&TrainConfig::agent, &AgentConfig::target_entropy>(),
     .help = "entropy the temperature is tuned towards (auto: -|A| for continuous actions, 0.5 log K for K discrete "
             "ones)",
     .optional_in_json = true, .nan_word = "auto"},
    {.name = "out", .form = F::kText, .field = OptionMember<&TrainConfig::run_dir>(),
     .help = "run folder to write (required unless --resume)", .show_default = false},
    {.name = "overwrite", .form = F::kSwitch, .field = OptionMember<&TrainConfig::overwrite>(),
     .help = "--out may name a folder holding a run: its run files are removed first"},
    {.name = "threads", .form = F::kWord, .field = OptionMember<&TrainConfig::agent, &AgentConfig::threads>(),
     .help = "threads inside each update: 1, 2 (the twin critics and the products side by side) or auto (2 where "
             "this process may use two CPUs); 1 by default, so that a seed gives the same bits on any machine",
     .low = 1, .high = 2, .words = kThreadWords},
    {.name = "memory-limit", .form = F::kByteSize, .field = OptionMember<&TrainConfig::memory_limit_bytes>(),
     .help = "refuse runs whose memory estimate is above SIZE (e.g. 8G); default: the machine's available memory",
     .show_default = false, .value_name = "SIZE"},
    {.name = "quiet", .form = F::kSwitch, .field = OptionMember<&TrainConfig::progress>(), .help = "no progress line",
     .switch_value = false},
    {.name = "resume-every", .form = F::kReal, .field = OptionMember<&TrainConfig::resume_every_seconds>(),
     .help = "seconds: a resume point also at the first episode end after this much time since the last one (besides "
             "the one after each evaluation), so that a kill loses at most about this much work; 0: after evaluations "
             "only",
     .low = 0},
    {.name = "checkpoint-every", .key = "checkpoint_every", .field = OptionMember<&TrainConfig::checkpoint_every>(),
     .help = "also keep the checkpoint of each evaluation at a multiple of N steps, as checkpoints/step-<S>/ "
             "(bpql eval --checkpoint S); 0: none (checkpoint/ keeps the latest)",
     .low = 0, .optional_in_json = true},
    {.name = "keep", .key = "keep", .field = OptionMember<&TrainConfig::keep>(),
     .help = "the latest K of the --checkpoint-every checkpoints are kept (0: all)", .low = 0, .optional_in_json = true},
    {.name = "keep-best", .key = "keep_best", .form = F::kWord, .field = OptionMember<&TrainConfig::keep_best>(),
     .help = "on: checkpoints/best/ holds the checkpoint of the best evaluation so far (bpql eval --checkpoint best)",
     .words = kOnOffWords, .optional_in_json = true},
    {.name = "tensorboard", .form = F::kWord, .field = OptionMember<&TrainConfig::tensorboard>(),
     .help = "on: the run also writes TensorBoard's event file events.out.tfevents.bpql beside its CSVs (tensorboard "
             "--logdir runs/); off: none (a resume with on starts one at the resume point)",
     .words = kOnOffWords},
};

// The names of Stable-Baselines3 and CleanRL where they differ from the rows'.
const OptionAlias kAliases[] = {
    {.name = "total-timesteps", .options = {"steps", nullptr}, .help = "the same as --steps (Stable-Baselines3's name)"},
    {.name = "batch-size", .options = {"batch", nullptr}, .help = "the same as --batch"},
    {.name = "buffer-size", .options = {"replay", nullptr}, .help = "the same as --replay (replay memory capacity)"},
    {.name = "learning-starts", .options = {"warmup", "update-after"},
     .help = "--warmup and --update-after both (as in Stable-Baselines3 and CleanRL: random actions and no "
             "gradient steps before this step)"},
    {.name = "tau", .options = {"polyak", nullptr}, .complement = true,
     .help = "target smoothing as Stable-Baselines3 and CleanRL write it: --polyak 1 - tau (--tau 0.005 is --polyak "
             "0.995)"},
};

}  // namespace

std::span<const TrainOption> TrainOptions() { return kOptions; }

std::span<const TrainAlias> TrainAliases() { return kAliases; }

const TrainOption* FindTrainOption(const std::string& name) {
  for (const TrainOption& o : kOptions)
    if (name == o.name) return &o;
  return nullptr;
}

void WriteOptionJson(const TrainOption& o, const TrainConfig& c, nlohmann::json* doc) {
  bpql::WriteOptionJson(TrainOptions(), o, c, doc);
}

Status ParseAliasText(const TrainAlias& alias, const std::string& text, TrainConfig* c) {
  return bpql::ParseAliasText(TrainOptions(), alias, text, c);
}

namespace {

// The checks that involve several settings or the task, after every row's own.
Status CheckAcrossOptions(const TrainConfig& c) {
  // Checkpoints are saved at evaluations: one every N steps needs an evaluation at each.
  if (c.checkpoint_every > 0 && (c.eval_every == 0 || c.checkpoint_every % c.eval_every != 0))
    return Status::InvalidArgument(fmt::format(
        "--checkpoint-every {}: checkpoints are saved at evaluations, so it must be a multiple of --eval-every ({})",
        c.checkpoint_every, c.eval_every));
  // A polyak below 0.5 keeps less of the target than it replaces: a tau given as --polyak
  // (--polyak 0.005 for SB3's tau 0.005) would otherwise train with a target that barely lags.
  if (c.agent.polyak < 0.5f)
    return Status::InvalidArgument(fmt::format(
        "--polyak: {} is below 0.5, which looks like a tau: polyak is the share of the target kept per update "
        "(target <- p target + (1-p) online) and is 1 - tau; --tau {} gives --polyak {}",
        c.agent.polyak, c.agent.polyak, option_detail::RecordedReal(1.0f - c.agent.polyak)));
  if (c.agent.batch_size > c.agent.replay_capacity)
    return Status::InvalidArgument(fmt::format("--batch {} is larger than --replay {} (the minibatch is drawn from the replay memory)",
                                               c.agent.batch_size, c.agent.replay_capacity));
  if (!c.obs_delay_dist.empty()) {
    DelayDistribution dist;
    if (Status s = ParseDelayDistribution(c.obs_delay_dist, &dist); !s.ok())
      return Status::InvalidArgument("--obs-delay-dist: " + s.message());
    if (c.obs_delay != 0 && c.obs_delay != dist.max_delay())
      return Status::InvalidArgument(fmt::format(
          "--obs-delay {} and --obs-delay-dist {} disagree: with random delays the agent works with the constant "
          "delay D = {} (leave --obs-delay out, or give --obs-delay {})",
          c.obs_delay, PrintableText(c.obs_delay_dist), dist.max_delay(), dist.max_delay()));
  }
  // The algorithm's own rules (sac's zero delay, ad-sac's auxiliary delay), as it states them.
  const long total_delay = ObservationDelay(c) + static_cast<long>(c.action_delay);
  AgentConfig agent = c.agent;
  agent.delay = static_cast<int>(std::min<long>(total_delay, std::numeric_limits<int>::max()));
  BPQL_RETURN_IF_ERROR(CheckAlgorithmConfig(agent));
  std::unique_ptr<Environment> env;
  Status s = MakeRunEnvironment(c, c.actuator_noise, 0, &env);
  if (!s.ok()) return Status(s.code() == StatusCode::kResourceExhausted ? s.code() : StatusCode::kInvalidArgument,
                             (c.model_file.empty() ? "--env: " : "--model: ") + s.message());
  // Then the sizes, from the task's dimensions, before anything is allocated from them.
  TrainShape shape;
  shape.obs_dim = env->observation_dim();
  shape.discrete = env->discrete();
  shape.act_width = env->discrete() ? env->num_actions() : env->action_dim();
  shape.env_action_dim = env->action_dim();
  TrainMemory memory;
  BPQL_RETURN_IF_ERROR(EstimateTrainMemory(c, shape, &memory));
  if (memory.overflow)
    return Status::ResourceExhausted("the run would need more than 2^64 bytes of memory (" + memory.ToEstimate().breakdown +
                                     "); --replay, --batch, --hidden or the delays are far too large");
  const Status fits = memory.ToEstimate().Check(c.memory_limit_bytes);
  if (!fits.ok())
    return Status::ResourceExhausted("--memory-limit: the " + fits.message() +
                                     " (--memory-limit SIZE sets the limit; --replay, --batch, --hidden shrink the run)");
  return Status::Ok();
}

}  // namespace

Status ValidateTrainConfig(const TrainConfig& c) {
  // The run's records are JSON, which holds UTF-8 only: a name that is not would stop the run
  // after its folder was made (config.json's "model", run_info.json's command line).
  for (const auto& [what, text] : {std::pair{"--out", &c.run_dir}, std::pair{"--model", &c.model_file}})
    if (!IsValidUtf8(*text))
      return Status::InvalidArgument(fmt::format("{} {}: the name is not valid UTF-8 (a run's records are JSON); "
                                                 "rename it", what, PrintableText(*text)));
  BPQL_RETURN_IF_ERROR(CheckOptionRanges(TrainOptions(), c));
  return CheckAcrossOptions(c);
}

}  // namespace bpql::deep
