#include "bpql/deep/training/trained_agent.hpp"

#include <algorithm>
#include <cmath>
#include <filesystem>

#include <fmt/format.h>
#include <fmt/ranges.h>
#include <nlohmann/json.hpp>

#include "bpql/deep/agents/registry.hpp"
#include "bpql/deep/agents/temporary_buffer.hpp"
#include "bpql/deep/training/run_files.hpp"
#include "bpql/support/file_io.hpp"
#include "training/evaluation.hpp"
#include "training/train_folder.hpp"

namespace bpql::deep {

TrainedAgent::~TrainedAgent() = default;

bool TrainedAgent::discrete() const { return codec_->discrete(); }

std::uint64_t TrainedAgent::evaluation_seed(long episode) const { return EvaluationEpisodeSeed(config_, episode); }

Status TrainedAgent::Load(const std::string& run_dir, int threads, std::unique_ptr<TrainedAgent>* out) {
  return Load(run_dir, threads, EnvironmentFactory(), out);
}

Status ParseCheckpointChoice(const std::string& text, CheckpointChoice* choice) {
  if (text == "latest" || text == "best") {
    *choice = {text == "latest" ? CheckpointChoice::kLatest : CheckpointChoice::kBest, 0};
    return Status::Ok();
  }
  if (text.empty() || text.size() > 18 || text.find_first_not_of("0123456789") != std::string::npos)
    return Status::InvalidArgument(
        fmt::format("--checkpoint must be latest, best or the step of an evaluation, not '{}'", PrintableText(text)));
  *choice = {CheckpointChoice::kStep, std::stol(text)};
  return Status::Ok();
}

Status TrainedAgent::Load(const std::string& run_dir, int threads, const EnvironmentFactory& environment,
                          std::unique_ptr<TrainedAgent>* out) {
  return Load(run_dir, threads, environment, CheckpointChoice(), out);
}

Status TrainedAgent::Load(const std::string& run_dir, int threads, const EnvironmentFactory& environment,
                          const CheckpointChoice& choice, std::unique_ptr<TrainedAgent>* out) {
  if (threads < 1) return Status::InvalidArgument(fmt::format("threads: {} is not >= 1", threads));
  const std::filesystem::path dir(run_dir);
  std::unique_ptr<TrainedAgent> t(new TrainedAgent());
  t->config_.environment = environment;  // before reading: the file's check builds the task
  BPQL_RETURN_IF_ERROR(ReadTrainConfigFile((dir / "config.json").string(), &t->config_));
  std::vector<EvalPoint> evals;
  BPQL_RETURN_IF_ERROR(ReadEvalCsv((dir / "eval.csv").string(), &evals));
  t->checkpoint_step_ = evals.back().step;
  std::filesystem::path checkpoint = dir / "checkpoint";
  if (choice.kind == CheckpointChoice::kBest) {
    std::size_t best = 0;
    for (std::size_t i = 1; i < evals.size(); ++i)
      if (evals[i].mean > evals[best].mean) best = i;
    t->checkpoint_step_ = evals[best].step;
    checkpoint = dir / "checkpoints" / "best";
  } else if (choice.kind == CheckpointChoice::kStep && choice.step != t->checkpoint_step_) {
    std::vector<long> kept = KeptCheckpointSteps(run_dir);
    const bool evaluated = std::any_of(evals.begin(), evals.end(), [&](const EvalPoint& e) { return e.step == choice.step; });
    if (!evaluated || std::find(kept.begin(), kept.end(), choice.step) == kept.end()) {
      kept.erase(std::remove(kept.begin(), kept.end(), t->checkpoint_step_), kept.end());
      return Status::InvalidArgument(fmt::format(
          "--checkpoint {}: {} keeps the checkpoints of steps {}{}{} (the latest; --checkpoint-every keeps others)",
          choice.step, PrintableText(run_dir), fmt::join(kept, ", "), kept.empty() ? "" : " and ", t->checkpoint_step_));
    }
    t->checkpoint_step_ = choice.step;
    checkpoint = dir / "checkpoints" / fmt::format("step-{}", choice.step);
  }
  std::error_code ec;
  if (!std::filesystem::is_directory(checkpoint, ec))
    return Status::InvalidArgument(
        choice.kind == CheckpointChoice::kBest
            ? fmt::format("{}: no best checkpoint (a run keeps one unless --keep-best off, since issue 32)", checkpoint.string())
            : fmt::format("{}: no checkpoint (a run saves one at each evaluation)", checkpoint.string()));
  BPQL_RETURN_IF_ERROR(MakeRunEnvironment(t->config_, 0.0, 0, &t->probe_));
  t->codec_ = std::make_unique<ActionCodec>(*t->probe_);
  t->config_.agent.threads = threads;
  t->config_.run_dir = run_dir;
  AgentConfig ac = AgentConfigFor(t->config_, *t->probe_, *t->codec_);
  ac.replay_capacity = ac.batch_size;  // acting needs no replay memory; the smallest one allowed
  Rng init_rng(t->config_.seed);
  BPQL_RETURN_IF_ERROR(MakeAgent(ac, init_rng, &t->agent_));
  BPQL_RETURN_IF_ERROR(t->agent_->Load(checkpoint.string()));
  t->observation_dim_ = t->probe_->observation_dim();
  t->action_dim_ = t->probe_->action_dim();
  t->delay_ = ac.delay;
  t->start_actions_.resize(static_cast<std::size_t>(std::max(1, t->delay_ * t->codec_->width())));
  t->unit_action_.resize(static_cast<std::size_t>(t->codec_->width()));
  t->buffer_ = std::make_unique<TemporaryBuffer>(t->observation_dim_, t->codec_->width(), t->delay_);
  *out = std::move(t);
  return Status::Ok();
}

Status TrainedAgent::Act(const double* augmented_state, bool deterministic, Rng& rng, double* action) {
  for (int i = 0; i < observation_dim_; ++i)
    if (!std::isfinite(augmented_state[i]))
      return Status::InvalidArgument(fmt::format("augmented state entry {} (observation {}) is {}", i, i, augmented_state[i]));
  const int width = codec_->width();
  for (int k = 0; k < delay_; ++k) {
    Status s = codec_->FromEnv(augmented_state + observation_dim_ + k * action_dim_, start_actions_.data() + k * width);
    if (!s.ok())
      return Status::InvalidArgument(fmt::format("augmented state entry {} (pending action {} of {}): {}",
                                                 observation_dim_ + k * action_dim_, k + 1, delay_, s.message()));
  }
  // The buffer's augmented state is (y, c_1..c_d) exactly as given: what the agent acts on.
  buffer_->ResetWithStartActions(augmented_state, start_actions_.data());
  agent_->Act(*buffer_, deterministic, rng, unit_action_.data());
  codec_->ToEnv(unit_action_.data(), action);
  for (int i = 0; i < action_dim_; ++i)
    if (!std::isfinite(action[i]))
      return Status::NonFinite(fmt::format("the agent's action component {} is {}", i, action[i]));
  return Status::Ok();
}

Status TrainedAgent::Evaluate(int episodes, EvalPoint* point) {
  if (episodes < 1) return Status::InvalidArgument(fmt::format("episodes: {} is not >= 1", episodes));
  TrainConfig c = config_;
  c.eval_episodes = episodes;
  Rng eval_rng(0);  // as the trainer's evaluations: the mean action draws nothing
  return RunEvaluation(
      c, checkpoint_step_, [&](const TemporaryBuffer& b, float* a) { agent_->Act(b, true, eval_rng, a); }, point);
}

Status EvaluateCheckpointToFile(TrainedAgent& agent, int episodes, CheckpointEvaluation* result) {
  const TrainConfig& c = agent.config();
  CheckpointEvaluation r;
  r.episodes = episodes == 0 ? c.eval_episodes : episodes;
  r.path = (std::filesystem::path(c.run_dir) / fmt::format("eval-{}.json", agent.checkpoint_step())).string();
  BPQL_RETURN_IF_ERROR(CheckWritableOutput(r.path, "the evaluation file"));
  BPQL_RETURN_IF_ERROR(agent.Evaluate(r.episodes, &r.point));
  nlohmann::json doc;
  doc["format"] = "bpql-eval/1";
  doc["env"] = c.env;
  doc["algo"] = AlgorithmName(c.agent.algorithm);
  // With random delays, the constant delay D the agent works with, and the distribution.
  doc["obs_delay"] = ObservationDelay(c);
  if (!c.obs_delay_dist.empty()) doc["obs_delay_dist"] = c.obs_delay_dist;
  doc["action_delay"] = c.action_delay;
  doc["checkpoint_step"] = agent.checkpoint_step();
  doc["episodes"] = r.episodes;
  doc["mean"] = r.point.mean;
  doc["std"] = r.point.std;
  doc["min"] = r.point.min;
  doc["max"] = r.point.max;
  BPQL_RETURN_IF_ERROR(WriteFileAtomically(r.path, doc.dump(1) + "\n"));
  *result = std::move(r);
  return Status::Ok();
}

std::string CheckpointEvaluationReport(const TrainedAgent& agent, const CheckpointEvaluation& r) {
  const TrainConfig& c = agent.config();
  return fmt::format("{} {} d={}, checkpoint at step {}: return {:.2f} +- {:.2f} over {} episodes (min {:.2f}, max {:.2f}); "
                     "wrote {}",
                     AlgorithmName(c.agent.algorithm), PrintableText(c.env), agent.delay(), agent.checkpoint_step(),
                     r.point.mean, r.point.std, r.episodes, r.point.min, r.point.max, PrintableText(r.path));
}

}  // namespace bpql::deep
