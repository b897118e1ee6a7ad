#include "bpql/deep/training/trainer.hpp"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <utility>

#include <fmt/format.h>
#include <nlohmann/json.hpp>

#include "bpql/deep/agents/delay.hpp"
#include "bpql/deep/agents/registry.hpp"
#include "bpql/deep/nn/parallel.hpp"
#include "bpql/deep/agents/policy.hpp"
#include "bpql/deep/training/run_files.hpp"
#include "bpql/deep/io/run_folder.hpp"
#include "bpql/deep/training/train_memory.hpp"
#include "bpql/support/file_io.hpp"

namespace bpql::deep {

namespace {

constexpr std::uint64_t kEvalSeedOffset = 0x00e7a1000000ULL;

// Between the agent's action vectors (unit box, or one-hot for discrete tasks) and the
// environment's actions.
class ActionCodec {
 public:
  explicit ActionCodec(const Environment& env)
      : discrete_(env.discrete()),
        width_(env.discrete() ? env.num_actions() : env.action_dim()),
        scaling_(ActionScaling::FromBounds(env.action_low(), env.action_high())),
        noop_(env.NoOpAction()) {}
  int width() const { return width_; }
  bool discrete() const { return discrete_; }
  float log_scale_sum() const { return static_cast<float>(scaling_.LogScaleSum()); }
  void ToEnv(const float* agent, double* env) const {
    if (!discrete_) {
      scaling_.ToEnv(agent, env);
      return;
    }
    int best = 0;
    for (int i = 1; i < width_; ++i)
      if (agent[i] > agent[best]) best = i;
    env[0] = best;
  }
  void NoOp(float* agent) const {
    if (!discrete_) {
      scaling_.ToUnit(noop_.data(), agent);
      return;
    }
    for (int i = 0; i < width_; ++i) agent[i] = i == static_cast<int>(noop_[0]) ? 1.0f : 0.0f;
  }
  void Random(Rng& rng, float* agent) const {
    if (!discrete_) {
      for (int i = 0; i < width_; ++i) agent[i] = static_cast<float>(rng.Uniform(-1.0, 1.0));
      return;
    }
    const int pick = static_cast<int>(rng.UniformInt(static_cast<std::uint64_t>(width_)));
    for (int i = 0; i < width_; ++i) agent[i] = i == pick ? 1.0f : 0.0f;
  }

 private:
  bool discrete_;
  int width_;
  ActionScaling scaling_;
  std::vector<double> noop_;
};

std::uint64_t EpisodeSeed(std::uint64_t seed, long episode) {
  return seed * 1000003ULL + static_cast<std::uint64_t>(episode);
}

// Starts episodes of a delayed task with the first d actions either no-ops or uniformly
// random (drawn from the episode's seed, so starts stay reproducible and need no saved state).
class EpisodeStarter {
 public:
  EpisodeStarter(const ActionCodec& codec, int delay, int env_action_dim, bool random)
      : codec_(codec),
        delay_(delay),
        env_dim_(env_action_dim),
        random_(random),
        agent_(static_cast<std::size_t>(std::max(1, delay * codec.width()))),
        env_(static_cast<std::size_t>(std::max(1, delay * env_action_dim))) {}
  void Start(std::uint64_t seed, DelayedEnvironment& delayed, TemporaryBuffer& buffer, const float* noop) {
    if (!random_ || delay_ == 0) {
      buffer.Reset(delayed.Reset(seed), noop);
      return;
    }
    Rng rng(seed ^ 0x57a47ULL);
    for (int k = 0; k < delay_; ++k) {
      float* a = agent_.data() + k * codec_.width();
      codec_.Random(rng, a);
      codec_.ToEnv(a, env_.data() + k * env_dim_);
    }
    buffer.ResetWithStartActions(delayed.Reset(seed, env_.data()), agent_.data());
  }

 private:
  const ActionCodec& codec_;
  int delay_, env_dim_;
  bool random_;
  std::vector<float> agent_;
  std::vector<double> env_;
};

EvalPoint Summarise(long step, const std::vector<double>& returns) {
  EvalPoint p;
  p.step = step;
  double sum = 0.0;
  for (double r : returns) sum += r;
  p.mean = sum / static_cast<double>(returns.size());
  double ss = 0.0;
  for (double r : returns) ss += (r - p.mean) * (r - p.mean);
  p.std = std::sqrt(ss / static_cast<double>(returns.size()));
  p.min = *std::min_element(returns.begin(), returns.end());
  p.max = *std::max_element(returns.begin(), returns.end());
  return p;
}

// Runs eval episodes with `choose(buffer, action)` picking unit actions.
template <typename Chooser>
Status RunEvaluation(const TrainConfig& config, long step, Chooser choose, EvalPoint* point) {
  std::unique_ptr<Environment> env;
  BPQL_RETURN_IF_ERROR(MakeEnvironment(config.env, config.model_file, config.actuator_noise, config.seed + kEvalSeedOffset, &env));
  DelayedEnvironment delayed(env.get(), config.obs_delay, config.action_delay);
  const ActionCodec codec(*env);
  const int d = delayed.delay(), a_dim = codec.width();
  TemporaryBuffer buffer(env->observation_dim(), a_dim, d);
  std::vector<float> noop(static_cast<std::size_t>(a_dim)), action(noop.size());
  std::vector<double> env_action(static_cast<std::size_t>(env->action_dim()));
  codec.NoOp(noop.data());
  EpisodeStarter starter(codec, d, env->action_dim(), config.random_start_actions);
  std::vector<double> returns;
  for (int e = 0; e < config.eval_episodes; ++e) {
    starter.Start(EpisodeSeed(config.seed + kEvalSeedOffset, e), delayed, buffer, noop.data());
    DelayedFeedback f;
    do {
      choose(buffer, action.data());
      codec.ToEnv(action.data(), env_action.data());
      f = delayed.Step(env_action.data());
      if (Status h = f.done() ? env->Health() : Status::Ok(); !h.ok())
        return Status::NonFinite(fmt::format("evaluation at step {}: {}", step, h.message()));
      buffer.Push(action.data(), f.observation, f.reward, f.terminated);
    } while (!f.done());
    returns.push_back(delayed.true_return());
  }
  *point = Summarise(step, returns);
  return Status::Ok();
}

}  // namespace

Status ValidateTrainConfig(const TrainConfig& c) {
  // Scalars first, each against its documented range, NaN and infinities refused by the
  // negated comparisons; the message names the option as the command line spells it.
  // (auto: a float is printed as the float it is, 1.01 and not 1.0099999904632568.)
  auto positive = [](const char* option, auto v) {
    return std::isfinite(v) && v > 0 ? Status::Ok()
                                     : Status::InvalidArgument(fmt::format("{}: {} is not a finite positive number", option, v));
  };
  auto unit = [](const char* option, auto v) {
    return v >= 0 && v <= 1 ? Status::Ok() : Status::InvalidArgument(fmt::format("{}: {} is not in [0, 1]", option, v));
  };
  auto at_least = [](const char* option, long v, long low) {
    return v >= low ? Status::Ok() : Status::InvalidArgument(fmt::format("{}: {} is not {}", option, v,
                                                                         low == 0 ? ">= 0" : "positive"));
  };
  BPQL_RETURN_IF_ERROR(at_least("--obs-delay", c.obs_delay, 0));
  BPQL_RETURN_IF_ERROR(at_least("--action-delay", c.action_delay, 0));
  BPQL_RETURN_IF_ERROR(at_least("--steps", c.steps, 1));
  BPQL_RETURN_IF_ERROR(at_least("--warmup", c.warmup_steps, 0));
  BPQL_RETURN_IF_ERROR(at_least("--update-after", c.update_after, 0));
  BPQL_RETURN_IF_ERROR(at_least("--update-every", c.update_every, 1));
  BPQL_RETURN_IF_ERROR(at_least("--eval-every", c.eval_every, 0));
  BPQL_RETURN_IF_ERROR(at_least("--eval-episodes", c.eval_episodes, 1));
  BPQL_RETURN_IF_ERROR(at_least("--log-every", c.log_every, 1));
  BPQL_RETURN_IF_ERROR(at_least("--batch", c.agent.batch_size, 1));
  BPQL_RETURN_IF_ERROR(at_least("--replay", c.agent.replay_capacity, 1));
  BPQL_RETURN_IF_ERROR(positive("--lr", c.agent.lr));
  BPQL_RETURN_IF_ERROR(positive("--alpha", c.agent.initial_alpha));
  BPQL_RETURN_IF_ERROR(unit("--gamma", c.agent.gamma));
  BPQL_RETURN_IF_ERROR(unit("--polyak", c.agent.polyak));
  if (!(std::isfinite(c.actuator_noise) && c.actuator_noise >= 0))
    return Status::InvalidArgument(fmt::format("--actuator-noise: {} is not a finite number >= 0", c.actuator_noise));
  if (c.agent.hidden.empty()) return Status::InvalidArgument("--hidden: at least one hidden layer is needed");
  for (int h : c.agent.hidden)
    if (h <= 0) return Status::InvalidArgument(fmt::format("--hidden: layer size {} is not positive", h));
  for (int h : c.agent.model_hidden)
    if (h <= 0) return Status::InvalidArgument(fmt::format("--model-hidden: layer size {} is not positive", h));
  if (c.agent.batch_size > c.agent.replay_capacity)
    return Status::InvalidArgument(fmt::format("--batch {} is larger than --replay {} (the minibatch is drawn from the replay memory)",
                                               c.agent.batch_size, c.agent.replay_capacity));
  if (c.agent.algorithm == Algorithm::kSac && c.obs_delay + static_cast<long>(c.action_delay) != 0)
    return Status::InvalidArgument("--algo sac is the undelayed reference: it needs --obs-delay 0 --action-delay 0");
  std::unique_ptr<Environment> env;
  Status s = MakeEnvironment(c.env, c.model_file, c.actuator_noise, 0, &env);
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

Status EvaluateRandomPolicy(const TrainConfig& config, EvalPoint* point) {
  BPQL_RETURN_IF_ERROR(ValidateTrainConfig(config));
  Rng rng(config.seed ^ 0xa11ce);
  std::unique_ptr<Environment> probe;
  BPQL_RETURN_IF_ERROR(MakeEnvironment(config.env, config.model_file, 0.0, 0, &probe));
  const ActionCodec codec(*probe);
  return RunEvaluation(
      config, 0, [&](const TemporaryBuffer&, float* action) { codec.Random(rng, action); }, point);
}

namespace {

constexpr const char* kStateFormat = "bpql-resume/2";
constexpr const char* kEvalHeader = "step,mean,std,min,max";
constexpr const char* kLossHeader = "step,critic_loss,actor_loss,alpha,entropy,model_loss,episodes,train_return";
constexpr int kLossFields = 8;

std::string Hex64(std::uint64_t v) { return fmt::format("{:016x}", v); }

bool ParseHex64(const nlohmann::json& j, std::uint64_t* v) {
  if (!j.is_string()) return false;
  const std::string& s = j.get_ref<const std::string&>();
  if (s.size() != 16) return false;
  std::uint64_t x = 0;
  for (char c : s) {
    const int d = c >= '0' && c <= '9' ? c - '0' : c >= 'a' && c <= 'f' ? c - 'a' + 10 : -1;
    if (d < 0) return false;
    x = (x << 4) | static_cast<std::uint64_t>(d);
  }
  *v = x;
  return true;
}

// A generator's state field by field (its four words, and the spare normal draw as its bit
// pattern), so the same state always gives the same text and is restored exactly.
nlohmann::json RngToJson(const Rng::State& s) {
  nlohmann::json words = nlohmann::json::array();
  for (std::uint64_t w : s.words) words.push_back(Hex64(w));
  std::uint64_t bits = 0;
  std::memcpy(&bits, &s.spare_normal, sizeof bits);
  return {{"words", words}, {"spare_normal", s.has_spare_normal ? nlohmann::json(Hex64(bits)) : nlohmann::json(nullptr)}};
}

bool RngFromJson(const nlohmann::json& j, Rng::State* s) {
  if (!j.is_object() || !j.contains("words") || !j.contains("spare_normal")) return false;
  const nlohmann::json& words = j.at("words");
  if (!words.is_array() || words.size() != 4) return false;
  for (int i = 0; i < 4; ++i)
    if (!ParseHex64(words[static_cast<std::size_t>(i)], &s->words[i])) return false;
  if (s->words[0] == 0 && s->words[1] == 0 && s->words[2] == 0 && s->words[3] == 0) return false;  // xoshiro's dead state
  s->has_spare_normal = !j.at("spare_normal").is_null();
  s->spare_normal = 0.0;
  if (s->has_spare_normal) {
    std::uint64_t bits = 0;
    if (!ParseHex64(j.at("spare_normal"), &bits)) return false;
    std::memcpy(&s->spare_normal, &bits, sizeof bits);
    if (!std::isfinite(s->spare_normal)) return false;
  }
  return true;
}

std::string EvalRow(const EvalPoint& p) {
  return fmt::format("{},{:.6g},{:.6g},{:.6g},{:.6g}\n", p.step, p.mean, p.std, p.min, p.max);
}

// The settings that must not change between a run and its resumption (all but the length).
nlohmann::json FixedSettings(const TrainConfig& config) {
  nlohmann::json j = TrainConfigToJson(config);
  j.erase("steps");
  return j;
}

// A run folder's leftovers from a kill, repaired before anything reads it.
Status RepairRunFolder(const std::string& run_dir, bool progress, std::string* repairs) {
  const std::filesystem::path dir(run_dir);
  std::string actions;
  BPQL_RETURN_IF_ERROR(RepairFolder((dir / "resume").string(), &actions));
  BPQL_RETURN_IF_ERROR(RepairFolder((dir / "checkpoint").string(), &actions));
  if (progress && !actions.empty()) std::fprintf(stderr, "%s", actions.c_str());
  *repairs += actions;
  return Status::Ok();
}

// Reads resume/state.json: its format and checksum, then the state object itself.
Status ReadResumeState(const std::string& path, nlohmann::json* state) {
  std::string text;
  const Status read = ReadRegularFile(path, &text);
  if (!read.ok()) return Status::InvalidArgument(read.message());
  nlohmann::json doc;
  try {
    doc = nlohmann::json::parse(text);
  } catch (const nlohmann::json::exception& e) {
    return Status::InvalidArgument(path + ": malformed JSON (damaged or cut)");
  }
  if (!doc.is_object() || !doc.contains("format") || doc.at("format") != kStateFormat)
    return Status::InvalidArgument(fmt::format("{}: not a {} resume state (written by another version?)", path, kStateFormat));
  std::uint64_t expected = 0;
  if (!doc.contains("checksum") || !ParseHex64(doc.at("checksum"), &expected) || !doc.contains("state") ||
      !doc.at("state").is_object())
    return Status::InvalidArgument(path + ": no checksum or no state");
  const std::string body = doc.at("state").dump();
  Checksum sum;
  sum.Update(body.data(), body.size());
  if (sum.Final() != expected) return Status::InvalidArgument(path + ": checksum mismatch (the file is damaged)");
  *state = doc.at("state");
  return Status::Ok();
}

// The training loop, started fresh or from a resume point (`held`: the run folder's lock, already
// held, when resuming).
Status RunTraining(const TrainConfig& config, RunFolderLock* held, TrainResult* result) {
  const bool resume = held != nullptr;
  BPQL_RETURN_IF_ERROR(ValidateTrainConfig(config));
  ConfigureAllocator();
  *result = TrainResult();
  std::unique_ptr<Environment> env;
  BPQL_RETURN_IF_ERROR(MakeEnvironment(config.env, config.model_file, config.actuator_noise, config.seed ^ 0x4015e, &env));
  // The noise generator of the training task: part of a resume point.
  auto* noisy = dynamic_cast<ActuatorNoise*>(env.get());
  DelayedEnvironment delayed(env.get(), config.obs_delay, config.action_delay);
  const ActionCodec codec(*env);
  const int obs_dim = env->observation_dim(), a_dim = codec.width(), d = delayed.delay();

  AgentConfig ac = config.agent;
  ac.obs_dim = obs_dim;
  ac.act_dim = a_dim;
  ac.delay = d;
  ac.discrete = codec.discrete();
  ac.log_scale_sum = codec.log_scale_sum();
  Rng init_rng(config.seed), act_rng(config.seed ^ 0xac7), update_rng(config.seed ^ 0x0bda7e);
  std::unique_ptr<Agent> agent;
  BPQL_RETURN_IF_ERROR(MakeAgent(ac, init_rng, &agent));

  UpdateStats sum;
  long stat_count = 0, episodes_in_log = 0, episode = 0, first_step = 1;
  double returns_in_log = 0.0;
  double last_eval = std::nan("");

  const bool files = !config.run_dir.empty();
  const std::filesystem::path dir(config.run_dir);
  const std::string eval_path = (dir / "eval.csv").string(), loss_path = (dir / "losses.csv").string();
  RunFolderLock lock;
  CsvAppender eval_csv, loss_csv;
  bool restart = false;  // resuming a run that has no resume point yet
  if (resume) {
    BPQL_RETURN_IF_ERROR(RepairRunFolder(config.run_dir, config.progress, &result->repairs));
    const std::filesystem::path point = dir / "resume";
    std::error_code ec;
    restart = !std::filesystem::exists(point, ec);
  }
  if (restart) {
    // config.json is there but no resume point yet: the run was killed while starting. It
    // starts again from step 0 (what it did so far is determined by config.json alone).
    const std::string note = config.run_dir + ": no resume point yet (stopped while starting): the run starts again from step 0\n";
    if (config.progress) std::fprintf(stderr, "%s", note.c_str());
    result->repairs += note;
    BPQL_RETURN_IF_ERROR(WriteFileAtomically(eval_path, std::string(kEvalHeader) + "\n"));
    BPQL_RETURN_IF_ERROR(WriteFileAtomically(loss_path, std::string(kLossHeader) + "\n"));
    BPQL_RETURN_IF_ERROR(WriteFileAtomically((dir / "config.json").string(), TrainConfigToJson(config).dump(2) + "\n"));
  } else if (resume) {
    const std::filesystem::path point = dir / "resume";
    const std::string state_path = (point / "state.json").string();
    nlohmann::json st;
    BPQL_RETURN_IF_ERROR(ReadResumeState(state_path, &st));
    try {
      if (st.at("settings") != FixedSettings(config))
        return Status::InvalidArgument(fmt::format("{}: config.json does not match the settings of its resume point {}",
                                                   config.run_dir, state_path));
      first_step = st.at("step").get<long>() + 1;
      episode = st.at("episode");
      result->updates = st.at("updates");
      Rng::State act_state, update_state, noise_state;
      if (!RngFromJson(st.at("act_rng"), &act_state) || !RngFromJson(st.at("update_rng"), &update_state))
        return Status::InvalidArgument(state_path + ": bad generator state");
      act_rng.set_state(act_state);
      update_rng.set_state(update_state);
      if (noisy != nullptr) {
        if (!RngFromJson(st.at("noise_rng"), &noise_state))
          return Status::InvalidArgument(state_path + ": bad actuator-noise generator state");
        noisy->noise_rng().set_state(noise_state);
      }
      const auto sums = st.at("sum").get<std::vector<float>>();
      sum = {sums.at(0), sums.at(1), sums.at(2), sums.at(3), sums.at(4)};
      stat_count = st.at("stat_count");
      episodes_in_log = st.at("episodes_in_log");
      returns_in_log = st.at("returns_in_log");
      last_eval = st.at("last_eval").is_null() ? std::nan("") : st.at("last_eval").get<double>();
      for (const auto& e : st.at("evals"))
        result->evals.push_back({e.at(0).get<long>(), e.at(1), e.at(2), e.at(3), e.at(4)});
    } catch (const std::exception& e) {
      return Status::InvalidArgument(state_path + ": " + e.what());
    }
    if (first_step < 1 || episode < 0 || stat_count < 0 || episodes_in_log < 0 || result->updates < 0)
      return Status::InvalidArgument(state_path + ": a count is negative");
    if (first_step - 1 > config.steps)
      return Status::InvalidArgument(fmt::format("--steps {} is before the resume point at step {}", config.steps,
                                                 first_step - 1));
    BPQL_RETURN_IF_ERROR(agent->Load((point / "agent").string()));
    BPQL_RETURN_IF_ERROR(agent->LoadReplay((point / "replay.bin").string()));
    // The files are brought back to the resume point, each replaced atomically: eval.csv
    // from the evaluations the resume point holds, losses.csv by its whole rows up to it.
    std::string eval_text = std::string(kEvalHeader) + "\n";
    for (const EvalPoint& e : result->evals) eval_text += EvalRow(e);
    std::string loss_text;
    const Status loss_read = ReadRegularFile(loss_path, &loss_text);
    if (!loss_read.ok()) return Status::InvalidArgument(loss_read.message());
    std::string kept;
    long rows = 0;
    BPQL_RETURN_IF_ERROR(KeepCsvRows(loss_path, loss_text, kLossHeader, kLossFields, first_step - 1, &kept, &rows));
    if (rows != (first_step - 1) / config.log_every)
      return Status::InvalidArgument(fmt::format("{}: {} rows up to step {}, {} expected (rows are missing)", loss_path,
                                                 rows, first_step - 1, (first_step - 1) / config.log_every));
    BPQL_RETURN_IF_ERROR(WriteFileAtomically(eval_path, eval_text));
    FaultPoint("resume-csv-rewritten");
    BPQL_RETURN_IF_ERROR(WriteFileAtomically(loss_path, kept));
    BPQL_RETURN_IF_ERROR(WriteFileAtomically((dir / "config.json").string(), TrainConfigToJson(config).dump(2) + "\n"));
  } else if (files) {
    std::error_code ec;
    std::filesystem::create_directories(dir, ec);
    if (ec) return Status::InvalidArgument(fmt::format("{}: cannot create the run folder ({})", config.run_dir, ec.message()));
    BPQL_RETURN_IF_ERROR(lock.Acquire(config.run_dir));
    std::string found;
    if (HoldsRunFiles(config.run_dir, &found)) {
      if (!config.overwrite)
        return Status::InvalidArgument(
            fmt::format("{}: already holds a run ({}); --overwrite replaces it, --resume {} continues it",
                        config.run_dir, found, config.run_dir));
      BPQL_RETURN_IF_ERROR(RemoveRunFiles(config.run_dir));
    }
    BPQL_RETURN_IF_ERROR(WriteFileAtomically((dir / "config.json").string(), TrainConfigToJson(config).dump(2) + "\n"));
    FaultPoint("config-written");
    BPQL_RETURN_IF_ERROR(WriteFileAtomically(eval_path, std::string(kEvalHeader) + "\n"));
    BPQL_RETURN_IF_ERROR(WriteFileAtomically(loss_path, std::string(kLossHeader) + "\n"));
  }
  if (files) {
    BPQL_RETURN_IF_ERROR(eval_csv.Open(eval_path));
    BPQL_RETURN_IF_ERROR(loss_csv.Open(loss_path));
  }

  TemporaryBuffer buffer(obs_dim, a_dim, d);
  std::vector<float> noop(static_cast<std::size_t>(a_dim)), action(noop.size());
  std::vector<float> observed(static_cast<std::size_t>(obs_dim)), next_observed(observed.size());
  std::vector<double> env_action(static_cast<std::size_t>(env->action_dim()));
  codec.NoOp(noop.data());
  EpisodeStarter starter(codec, d, env->action_dim(), config.random_start_actions);
  // The noise generator as it was before the current episode's start (whose no-op steps draw
  // from it): a resume point restores it and starts the episode again.
  Rng::State noise_at_episode_start = noisy != nullptr ? noisy->noise_rng().state() : Rng::State();
  starter.Start(EpisodeSeed(config.seed, episode), delayed, buffer, noop.data());

  const auto start = std::chrono::steady_clock::now();
  auto last_progress = start;
  bool resume_point_due = false;
  const std::string checkpoint_tmp = (dir / "checkpoint.tmp").string(), resume_tmp = (dir / "resume.tmp").string();

  // A save refused because the agent diverged names the step.
  auto at_step = [](long step, const Status& s) {
    return s.ok() || s.code() != StatusCode::kNonFinite ? s : Status::NonFinite(fmt::format("step {}: {}", step, s.message()));
  };

  auto evaluate = [&](long step) -> Status {
    EvalPoint p;
    Rng eval_rng(0);
    BPQL_RETURN_IF_ERROR(RunEvaluation(
        config, step, [&](const TemporaryBuffer& b, float* a) { agent->Act(b, true, eval_rng, a); }, &p));
    if (FaultPoison("nan-eval")) p.mean = std::nan("");
    for (const auto& [name, value] : {std::pair<const char*, double>{"mean", p.mean}, {"std", p.std}, {"min", p.min}, {"max", p.max}})
      if (!std::isfinite(value))
        return Status::NonFinite(fmt::format("step {}: the evaluation's {} return is {}; the run stops here, its last "
                                             "checkpoint and resume point are the last good ones", step, name, value));
    result->evals.push_back(p);
    last_eval = p.mean;
    if (files) {
      // The checkpoint is staged first (a diverged agent is refused there), the row appended,
      // then the staged folder swapped in whole.
      BPQL_RETURN_IF_ERROR(StageFolder(checkpoint_tmp));
      BPQL_RETURN_IF_ERROR(at_step(step, agent->Save(checkpoint_tmp)));
      BPQL_RETURN_IF_ERROR(eval_csv.Append(EvalRow(p)));
      BPQL_RETURN_IF_ERROR(CommitFolder(checkpoint_tmp, (dir / "checkpoint").string(), "checkpoint"));
      resume_point_due = true;
    }
    return Status::Ok();
  };

  // Everything the loop needs to continue from an episode boundary, staged in resume.tmp/
  // and swapped in whole.
  auto write_resume_point = [&](long step) -> Status {
    // The rows the resume point counts on reach the disk before it does.
    BPQL_RETURN_IF_ERROR(eval_csv.Sync());
    BPQL_RETURN_IF_ERROR(loss_csv.Sync());
    BPQL_RETURN_IF_ERROR(StageFolder(resume_tmp));  // whatever a failed save left there goes
    BPQL_RETURN_IF_ERROR(StageFolder(resume_tmp + "/agent"));
    BPQL_RETURN_IF_ERROR(at_step(step, agent->Save(resume_tmp + "/agent")));
    BPQL_RETURN_IF_ERROR(agent->SaveReplay(resume_tmp + "/replay.bin"));
    nlohmann::json st;
    st["settings"] = FixedSettings(config);
    st["step"] = step;
    st["episode"] = episode;
    st["updates"] = result->updates;
    st["act_rng"] = RngToJson(act_rng.state());
    st["update_rng"] = RngToJson(update_rng.state());
    st["noise_rng"] = noisy != nullptr ? RngToJson(noise_at_episode_start) : nlohmann::json(nullptr);
    st["sum"] = {sum.critic_loss, sum.actor_loss, sum.alpha, sum.entropy, sum.model_loss};
    st["stat_count"] = stat_count;
    st["episodes_in_log"] = episodes_in_log;
    st["returns_in_log"] = returns_in_log;
    st["last_eval"] = std::isnan(last_eval) ? nlohmann::json(nullptr) : nlohmann::json(last_eval);
    nlohmann::json evals = nlohmann::json::array();
    for (const auto& e : result->evals) evals.push_back({e.step, e.mean, e.std, e.min, e.max});
    st["evals"] = evals;
    const std::string body = st.dump();
    Checksum checksum;
    checksum.Update(body.data(), body.size());
    const nlohmann::json doc = {{"format", kStateFormat}, {"checksum", Hex64(checksum.Final())}, {"state", st}};
    BPQL_RETURN_IF_ERROR(WriteFileAtomically(resume_tmp + "/state.json", doc.dump() + "\n"));
    FaultPoint("file");
    return CommitFolder(resume_tmp, (dir / "resume").string(), "resume");
  };

  // A fresh run's first resume point, at step 0: a run killed before its first evaluation
  // resumes too.
  if (files && (!resume || restart)) BPQL_RETURN_IF_ERROR(write_resume_point(0));

  for (long step = first_step; step <= config.steps; ++step) {
    if (step <= config.warmup_steps) {
      codec.Random(act_rng, action.data());
    } else {
      agent->Act(buffer, false, act_rng, action.data());
    }
    std::copy(buffer.latest_state(), buffer.latest_state() + obs_dim, observed.begin());
    codec.ToEnv(action.data(), env_action.data());
    const DelayedFeedback f = delayed.Step(env_action.data());
    if (Status h = f.done() ? env->Health() : Status::Ok(); !h.ok())  // before the agent learns from it
      return Status::NonFinite(fmt::format("step {}: {}", step, h.message()));
    for (int i = 0; i < obs_dim; ++i) next_observed[i] = static_cast<float>(f.observation[i]);
    const bool formed = buffer.Push(action.data(), f.observation, f.reward, f.terminated);
    AgentStep s;
    s.observed_state = observed.data();
    s.action = action.data();
    s.reward = static_cast<float>(f.reward);
    s.next_observed_state = next_observed.data();
    s.terminated = f.terminated;
    s.tuple = formed ? &buffer.transition() : nullptr;
    agent->Observe(s);
    const bool episode_ended = f.done();
    if (episode_ended) {
      returns_in_log += delayed.true_return();
      ++episodes_in_log;
      ++episode;
      if (noisy != nullptr) noise_at_episode_start = noisy->noise_rng().state();
      starter.Start(EpisodeSeed(config.seed, episode), delayed, buffer, noop.data());
    }

    if (step >= config.update_after && step % config.update_every == 0 && agent->replay_size() > 0) {
      for (int k = 0; k < config.update_every; ++k) {
        UpdateStats u = agent->Update(update_rng);
        if (FaultPoison("nan-loss")) u.critic_loss = std::nanf("");
        // A diverged update stops the run before anything of it is written.
        for (const auto& [name, value] : {std::pair<const char*, float>{"critic loss", u.critic_loss},
                                          {"actor loss", u.actor_loss}, {"temperature", u.alpha},
                                          {"entropy", u.entropy}, {"model loss", u.model_loss}})
          if (!std::isfinite(value))
            return Status::NonFinite(fmt::format("step {}: the {} of update {} is {}; the run stops here, its last "
                                                 "checkpoint and resume point are the last good ones",
                                                 step, name, result->updates + 1, value));
        sum.critic_loss += u.critic_loss;
        sum.actor_loss += u.actor_loss;
        sum.alpha += u.alpha;
        sum.entropy += u.entropy;
        sum.model_loss += u.model_loss;
        ++stat_count;
        ++result->updates;
      }
    }
    if (step % config.log_every == 0 && files) {
      const float n = stat_count > 0 ? static_cast<float>(stat_count) : 1.0f;
      BPQL_RETURN_IF_ERROR(loss_csv.Append(fmt::format(
          "{},{:.6g},{:.6g},{:.6g},{:.6g},{:.6g},{},{:.6g}\n", step, sum.critic_loss / n, sum.actor_loss / n,
          sum.alpha / n, sum.entropy / n, sum.model_loss / n, episodes_in_log,
          episodes_in_log > 0 ? returns_in_log / static_cast<double>(episodes_in_log) : std::nan(""))));
    }
    if (step % config.log_every == 0) {
      sum = UpdateStats();
      stat_count = 0;
      episodes_in_log = 0;
      returns_in_log = 0.0;
    }
    if (config.eval_every > 0 && step % config.eval_every == 0) BPQL_RETURN_IF_ERROR(evaluate(step));
    // A resume point at the first episode boundary after an evaluation (not at the very end:
    // there the final evaluation follows and a resume re-runs from the previous point).
    if (episode_ended && resume_point_due && step < config.steps) {
      BPQL_RETURN_IF_ERROR(write_resume_point(step));
      resume_point_due = false;
    }
    if (config.progress) {
      const auto now = std::chrono::steady_clock::now();
      if (now - last_progress >= std::chrono::seconds(1) || step == config.steps) {
        last_progress = now;
        const double secs = std::chrono::duration<double>(now - start).count();
        std::fprintf(stderr, "\r[%s %s d=%d] step %ld/%ld (%3.0f%%)  %.0f steps/s  last eval %s   ",
                     AlgorithmName(ac.algorithm).c_str(), config.env.c_str(), d, step, config.steps,
                     100.0 * static_cast<double>(step) / static_cast<double>(config.steps),
                     static_cast<double>(step - first_step + 1) / std::max(secs, 1e-9),
                     std::isnan(last_eval) ? "-" : fmt::format("{:.1f}", last_eval).c_str());
        if (step == config.steps) std::fprintf(stderr, "\n");
      }
    }
  }
  if (config.eval_every == 0 || config.steps % config.eval_every != 0) BPQL_RETURN_IF_ERROR(evaluate(config.steps));
  result->seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  result->steps_per_second =
      static_cast<double>(config.steps - first_step + 1) / std::max(result->seconds, 1e-9);
  return Status::Ok();
}

}  // namespace

Status Train(const TrainConfig& config, TrainResult* result) { return RunTraining(config, nullptr, result); }

Status ResumeTraining(const std::string& run_dir, long steps, bool progress, TrainResult* result, int threads) {
  std::error_code ec;
  if (!std::filesystem::is_directory(run_dir, ec)) return Status::InvalidArgument(run_dir + ": not a run folder (no such folder)");
  // Locked before anything is read, so a run still writing the folder is never repaired
  // or read half way.
  RunFolderLock lock;
  BPQL_RETURN_IF_ERROR(lock.Acquire(run_dir));
  TrainConfig config;
  BPQL_RETURN_IF_ERROR(ReadTrainConfigFile((std::filesystem::path(run_dir) / "config.json").string(), &config));
  if (steps > 0) config.steps = steps;
  config.run_dir = run_dir;
  config.progress = progress;
  config.agent.threads = threads;
  return RunTraining(config, &lock, result);
}

}  // namespace bpql::deep
