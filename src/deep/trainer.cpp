#include "bpql/deep/trainer.hpp"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <type_traits>
#include <filesystem>
#include <fstream>

#include <fmt/format.h>
#include <nlohmann/json.hpp>

#include "bpql/deep/delay.hpp"
#include "bpql/deep/parallel.hpp"
#include "bpql/deep/policy.hpp"
#include "bpql/deep/run_files.hpp"
#include "bpql/deep/train_memory.hpp"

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

static_assert(std::is_trivially_copyable_v<Rng>, "Rng state is saved by its bytes");

std::string RngToHex(const Rng& rng) {
  unsigned char bytes[sizeof(Rng)];
  std::memcpy(bytes, &rng, sizeof(Rng));
  std::string hex;
  for (unsigned char b : bytes) hex += fmt::format("{:02x}", b);
  return hex;
}

bool RngFromHex(const std::string& hex, Rng* rng) {
  if (hex.size() != 2 * sizeof(Rng)) return false;
  unsigned char bytes[sizeof(Rng)];
  for (std::size_t i = 0; i < sizeof(Rng); ++i) bytes[i] = static_cast<unsigned char>(std::stoi(hex.substr(2 * i, 2), nullptr, 16));
  std::memcpy(static_cast<void*>(rng), bytes, sizeof(Rng));
  return true;
}

// Keeps the lines of a CSV whose first field (a step) is <= `last_step`, plus the header.
Status TruncateCsv(const std::filesystem::path& path, long last_step) {
  std::ifstream in(path);
  if (!in) return Status::IoError(path.string() + ": cannot open");
  std::string line, kept;
  bool header = true;
  while (std::getline(in, line)) {
    bool keep = header;
    if (!header && !line.empty()) {
      try {
        keep = std::stol(line.substr(0, line.find(','))) <= last_step;
      } catch (const std::exception&) {
        return Status::InvalidArgument(path.string() + ": line '" + line + "' does not start with a step");
      }
    }
    if (keep) kept += line + "\n";
    header = false;
  }
  in.close();
  std::ofstream out(path, std::ios::trunc);
  out << kept;
  return out ? Status::Ok() : Status::IoError(path.string() + ": cannot write");
}

// The training loop, started fresh or from a resume point.
Status RunTraining(const TrainConfig& config, bool resume, TrainResult* result) {
  BPQL_RETURN_IF_ERROR(ValidateTrainConfig(config));
  ConfigureAllocator();
  SetMlpThreads(MlpThreads());  // keeps our setting and turns Eigen's OpenMP products off
  *result = TrainResult();
  std::unique_ptr<Environment> env;
  BPQL_RETURN_IF_ERROR(MakeEnvironment(config.env, config.model_file, config.actuator_noise, config.seed ^ 0x4015e, &env));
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

  std::ofstream eval_csv, loss_csv;
  const std::filesystem::path dir(config.run_dir);
  if (resume) {
    const std::filesystem::path point = dir / "resume";
    std::ifstream state_file(point / "state.json");
    if (!state_file) return Status::InvalidArgument(config.run_dir + ": no resume point (resume/state.json)");
    nlohmann::json st;
    try {
      state_file >> st;
      first_step = st.at("step").get<long>() + 1;
      episode = st.at("episode");
      result->updates = st.at("updates");
      if (!RngFromHex(st.at("act_rng"), &act_rng) || !RngFromHex(st.at("update_rng"), &update_rng))
        return Status::InvalidArgument(config.run_dir + "/resume/state.json: bad generator state");
      const auto sums = st.at("sum").get<std::vector<float>>();
      sum = {sums.at(0), sums.at(1), sums.at(2), sums.at(3), sums.at(4)};
      stat_count = st.at("stat_count");
      episodes_in_log = st.at("episodes_in_log");
      returns_in_log = st.at("returns_in_log");
      last_eval = st.at("last_eval").is_null() ? std::nan("") : st.at("last_eval").get<double>();
      for (const auto& e : st.at("evals"))
        result->evals.push_back({e.at(0).get<long>(), e.at(1), e.at(2), e.at(3), e.at(4)});
    } catch (const std::exception& e) {
      return Status::InvalidArgument(config.run_dir + "/resume/state.json: " + e.what());
    }
    if (first_step - 1 > config.steps)
      return Status::InvalidArgument(fmt::format("--steps {} is before the resume point at step {}", config.steps,
                                                 first_step - 1));
    BPQL_RETURN_IF_ERROR(agent->Load((point / "agent").string()));
    BPQL_RETURN_IF_ERROR(agent->LoadReplay((point / "replay.bin").string()));
    BPQL_RETURN_IF_ERROR(TruncateCsv(dir / "eval.csv", first_step - 1));
    BPQL_RETURN_IF_ERROR(TruncateCsv(dir / "losses.csv", first_step - 1));
    std::ofstream cfg(dir / "config.json");
    cfg << TrainConfigToJson(config).dump(2) << "\n";
    eval_csv.open(dir / "eval.csv", std::ios::app);
    loss_csv.open(dir / "losses.csv", std::ios::app);
    if (!cfg || !eval_csv || !loss_csv) return Status::IoError(config.run_dir + ": cannot write run files");
  } else if (!config.run_dir.empty()) {
    std::error_code ec;
    std::filesystem::create_directories(dir / "checkpoint", ec);
    std::filesystem::remove_all(dir / "resume", ec);
    std::filesystem::create_directories(dir / "resume", ec);
    if (ec) return Status::IoError(config.run_dir + ": cannot create run folder: " + ec.message());
    std::ofstream cfg(dir / "config.json");
    cfg << TrainConfigToJson(config).dump(2) << "\n";
    eval_csv.open(dir / "eval.csv");
    loss_csv.open(dir / "losses.csv");
    if (!cfg || !eval_csv || !loss_csv) return Status::IoError(config.run_dir + ": cannot write run files");
    eval_csv << "step,mean,std,min,max\n";
    loss_csv << "step,critic_loss,actor_loss,alpha,entropy,model_loss,episodes,train_return\n";
  }

  TemporaryBuffer buffer(obs_dim, a_dim, d);
  std::vector<float> noop(static_cast<std::size_t>(a_dim)), action(noop.size());
  std::vector<float> observed(static_cast<std::size_t>(obs_dim)), next_observed(observed.size());
  std::vector<double> env_action(static_cast<std::size_t>(env->action_dim()));
  codec.NoOp(noop.data());
  EpisodeStarter starter(codec, d, env->action_dim(), config.random_start_actions);
  starter.Start(EpisodeSeed(config.seed, episode), delayed, buffer, noop.data());

  const auto start = std::chrono::steady_clock::now();
  auto last_progress = start;
  bool resume_point_due = false;

  auto evaluate = [&](long step) -> Status {
    EvalPoint p;
    Rng eval_rng(0);
    BPQL_RETURN_IF_ERROR(RunEvaluation(
        config, step, [&](const TemporaryBuffer& b, float* a) { agent->Act(b, true, eval_rng, a); }, &p));
    result->evals.push_back(p);
    last_eval = p.mean;
    if (eval_csv.is_open()) {
      eval_csv << fmt::format("{},{:.6g},{:.6g},{:.6g},{:.6g}\n", p.step, p.mean, p.std, p.min, p.max);
      eval_csv.flush();
      BPQL_RETURN_IF_ERROR(agent->Save((dir / "checkpoint").string()));
      resume_point_due = true;
    }
    return Status::Ok();
  };

  // Everything the loop needs to continue from an episode boundary, written atomically.
  auto write_resume_point = [&](long step) -> Status {
    const std::filesystem::path tmp = dir / "resume.tmp", point = dir / "resume";
    std::error_code ec;
    std::filesystem::remove_all(tmp, ec);
    std::filesystem::create_directories(tmp / "agent", ec);
    if (ec) return Status::IoError((tmp).string() + ": " + ec.message());
    BPQL_RETURN_IF_ERROR(agent->Save((tmp / "agent").string()));
    BPQL_RETURN_IF_ERROR(agent->SaveReplay((tmp / "replay.bin").string()));
    nlohmann::json st;
    st["step"] = step;
    st["episode"] = episode;
    st["updates"] = result->updates;
    st["act_rng"] = RngToHex(act_rng);
    st["update_rng"] = RngToHex(update_rng);
    st["sum"] = {sum.critic_loss, sum.actor_loss, sum.alpha, sum.entropy, sum.model_loss};
    st["stat_count"] = stat_count;
    st["episodes_in_log"] = episodes_in_log;
    st["returns_in_log"] = returns_in_log;
    st["last_eval"] = std::isnan(last_eval) ? nlohmann::json(nullptr) : nlohmann::json(last_eval);
    nlohmann::json evals = nlohmann::json::array();
    for (const auto& e : result->evals) evals.push_back({e.step, e.mean, e.std, e.min, e.max});
    st["evals"] = evals;
    std::ofstream out(tmp / "state.json");
    out << st.dump() << "\n";
    out.close();
    if (!out) return Status::IoError((tmp / "state.json").string() + ": write failed");
    std::filesystem::remove_all(point, ec);
    std::filesystem::rename(tmp, point, ec);
    if (ec) return Status::IoError(point.string() + ": " + ec.message());
    return Status::Ok();
  };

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
      starter.Start(EpisodeSeed(config.seed, episode), delayed, buffer, noop.data());
    }

    if (step >= config.update_after && step % config.update_every == 0 && agent->replay_size() > 0) {
      for (int k = 0; k < config.update_every; ++k) {
        const UpdateStats u = agent->Update(update_rng);
        sum.critic_loss += u.critic_loss;
        sum.actor_loss += u.actor_loss;
        sum.alpha += u.alpha;
        sum.entropy += u.entropy;
        sum.model_loss += u.model_loss;
        ++stat_count;
        ++result->updates;
      }
    }
    if (step % config.log_every == 0 && loss_csv.is_open()) {
      const float n = stat_count > 0 ? static_cast<float>(stat_count) : 1.0f;
      loss_csv << fmt::format("{},{:.6g},{:.6g},{:.6g},{:.6g},{:.6g},{},{:.6g}\n", step, sum.critic_loss / n,
                              sum.actor_loss / n, sum.alpha / n, sum.entropy / n, sum.model_loss / n,
                              episodes_in_log,
                              episodes_in_log > 0 ? returns_in_log / static_cast<double>(episodes_in_log)
                                                  : std::nan(""));
      loss_csv.flush();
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

Status Train(const TrainConfig& config, TrainResult* result) { return RunTraining(config, false, result); }

Status ResumeTraining(const std::string& run_dir, long steps, bool progress, TrainResult* result) {
  TrainConfig config;
  BPQL_RETURN_IF_ERROR(ReadTrainConfigFile((std::filesystem::path(run_dir) / "config.json").string(), &config));
  if (steps > 0) config.steps = steps;
  config.run_dir = run_dir;
  config.progress = progress;
  return RunTraining(config, true, result);
}

}  // namespace bpql::deep
