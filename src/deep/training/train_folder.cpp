#include "training/train_folder.hpp"

#include <algorithm>
#include <cerrno>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <set>

#include <fmt/format.h>

#include "bpql/deep/io/event_file.hpp"
#include "bpql/deep/training/multi_seed.hpp"
#include "bpql/deep/training/run_files.hpp"
#include "bpql/deep/training/train_options.hpp"
#include "bpql/support/file_io.hpp"

namespace bpql::deep {

namespace {

constexpr const char* kEvalHeader = "step,mean,std,min,max";
constexpr const char* kLossHeader =
    "step,critic_loss,actor_loss,alpha,entropy,model_loss,episodes,train_return,wall_time_s,steps_per_second";
constexpr int kLossFields = 10;
// losses.csv as builds before the wall-time columns wrote it: such a run keeps this format.
constexpr const char* kLossHeaderWithoutWallTime = "step,critic_loss,actor_loss,alpha,entropy,model_loss,episodes,train_return";
constexpr int kLossFieldsWithoutWallTime = 8;
constexpr const char* kEpisodeHeader = "step,return,length,wall_time_s";
constexpr int kEpisodeFields = 4;

std::string EvalRow(const EvalPoint& p) {
  return fmt::format("{},{:.6g},{:.6g},{:.6g},{:.6g}\n", p.step, p.mean, p.std, p.min, p.max);
}

// A save refused because the agent diverged names the step.
Status AtStep(long step, const Status& s) {
  return s.ok() || s.code() != StatusCode::kNonFinite ? s : Status::NonFinite(fmt::format("step {}: {}", step, s.message()));
}

std::string Under(const std::string& dir, const std::string& name) { return (std::filesystem::path(dir) / name).string(); }

// The first line of `text` (without its end of line).
std::string FirstLine(const std::string& text) { return text.substr(0, text.find('\n')); }

// The last field of the last row of `kept` (a CSV KeepCsvRows returned, with at least one row):
// a wall time, finite and >= 0, or InvalidArgument naming `path`.
Status LastWallTime(const std::string& path, const std::string& kept, double* seconds) {
  const std::size_t end = kept.size() - 1;  // the row's '\n'
  const std::size_t start = kept.rfind('\n', end - 1) + 1;
  const std::size_t comma = kept.rfind(',', end);
  const std::string field = kept.substr(comma + 1, end - comma - 1);
  char* stop = nullptr;
  errno = 0;
  const double v = std::strtod(field.c_str(), &stop);
  if (comma < start || field.empty() || *stop != '\0' || errno == ERANGE || !std::isfinite(v) || v < 0)
    return Status::InvalidArgument(fmt::format("{}: the wall time '{}' of its last row is not a number of seconds >= 0", path,
                                               PrintableText(field)));
  *seconds = v;
  return Status::Ok();
}

}  // namespace

bool SameFixedSettings(const nlohmann::json& recorded, const TrainConfig& config) {
  if (!recorded.is_object()) return false;
  // The recorded settings read as config.json is read (an older build wrote floats as their
  // double expansions and lacked the keys that are optional_in_json), then written as this
  // build writes them.
  TrainConfig read = config;
  for (const TrainOption& o : TrainOptions())
    if (o.key != nullptr && o.fixed_on_resume && !ReadOptionJson(o, recorded, "", &read).ok()) return false;
  return FixedSettings(read) == FixedSettings(config);
}

nlohmann::json FixedSettings(const TrainConfig& config) {
  nlohmann::json j = TrainConfigToJson(config);
  for (const TrainOption& o : TrainOptions())
    if (o.key != nullptr && !o.fixed_on_resume) j.erase(o.key);
  return j;
}

TrainFolder::TrainFolder(const TrainConfig& config)
    : config_(config),
      files_(!config.run_dir.empty()),
      dir_(config.run_dir),
      eval_path_(Under(dir_, "eval.csv")),
      loss_path_(Under(dir_, "losses.csv")),
      episode_path_(Under(dir_, "episodes.csv")),
      config_path_(Under(dir_, "config.json")),
      info_path_(Under(dir_, "run_info.json")),
      summary_path_(Under(dir_, "run_summary.json")),
      checkpoint_tmp_(Under(dir_, "checkpoint.tmp")),
      resume_tmp_(Under(dir_, "resume.tmp")),
      events_path_(Under(dir_, kEventFileName)) {}

namespace {
// The kept checkpoints' leftovers of a kill (checkpoints/NAME.tmp, .old), repaired as
// checkpoint/'s are.
Status RepairKeptCheckpoints(const std::string& dir, std::string* actions) {
  std::error_code ec;
  std::set<std::string> targets;
  for (const auto& e : std::filesystem::directory_iterator(Under(dir, "checkpoints"), ec)) {
    const std::string path = e.path().string();
    for (const char* suffix : {".tmp", ".old"})
      if (path.size() > 4 && path.compare(path.size() - 4, 4, suffix) == 0) targets.insert(path.substr(0, path.size() - 4));
  }
  for (const std::string& target : targets) BPQL_RETURN_IF_ERROR(RepairFolder(target, actions));
  return Status::Ok();
}

// Seconds since the Unix epoch: an event's wall time, as TensorBoard shows it.
double UnixSeconds() {
  return std::chrono::duration<double>(std::chrono::system_clock::now().time_since_epoch()).count();
}
}  // namespace

Status TrainFolder::AppendEvents(long step, const std::vector<std::pair<std::string, double>>& scalars) {
  if (!events_.is_open()) return Status::Ok();
  return events_.Append(ScalarEventRecord(UnixSeconds(), step, scalars), "event-record");
}

Status TrainFolder::WriteHeadersAndConfig() const {
  if (config_.tensorboard) BPQL_RETURN_IF_ERROR(WriteFileAtomically(events_path_, EventFileHeader(UnixSeconds())));
  BPQL_RETURN_IF_ERROR(WriteFileAtomically(eval_path_, std::string(kEvalHeader) + "\n"));
  BPQL_RETURN_IF_ERROR(WriteFileAtomically(loss_path_, std::string(kLossHeader) + "\n"));
  BPQL_RETURN_IF_ERROR(WriteFileAtomically(episode_path_, std::string(kEpisodeHeader) + "\n"));
  return WriteFileAtomically(config_path_, TrainConfigToJson(config_).dump(2) + "\n");
}

Status TrainFolder::Create(const RunLaunch& launch) {
  if (!files_) return Status::Ok();
  BPQL_RETURN_IF_ERROR(CheckRunFolderPath(dir_));
  std::error_code ec;
  std::filesystem::create_directories(dir_, ec);
  if (ec) return Status::InvalidArgument(fmt::format("{}: cannot create the run folder ({})", dir_, ec.message()));
  BPQL_RETURN_IF_ERROR(lock_.Acquire(dir_));
  std::string found;
  if (HoldsExperiment(dir_, &found)) {
    // A single run beside an experiment's seeds would be what `bpql plot` draws instead.
    if (!config_.overwrite)
      return Status::InvalidArgument(fmt::format(
          "{}: already holds an experiment ({}); --overwrite replaces it, --resume {} continues it", dir_, found, dir_));
    BPQL_RETURN_IF_ERROR(RemoveExperiment(dir_));
  }
  if (HoldsRunFiles(dir_, &found)) {
    if (!config_.overwrite)
      return Status::InvalidArgument(
          fmt::format("{}: already holds a run ({}); --overwrite replaces it, --resume {} continues it", dir_, found, dir_));
    BPQL_RETURN_IF_ERROR(RemoveRunFiles(dir_));
  }
  BPQL_RETURN_IF_ERROR(WriteFileAtomically(config_path_, TrainConfigToJson(config_).dump(2) + "\n"));
  BPQL_RETURN_IF_ERROR(AppendRunLaunch(info_path_, launch, /*fresh=*/true));
  FaultPoint("config-written");
  BPQL_RETURN_IF_ERROR(WriteFileAtomically(eval_path_, std::string(kEvalHeader) + "\n"));
  BPQL_RETURN_IF_ERROR(WriteFileAtomically(loss_path_, std::string(kLossHeader) + "\n"));
  if (config_.tensorboard) BPQL_RETURN_IF_ERROR(WriteFileAtomically(events_path_, EventFileHeader(UnixSeconds())));
  return WriteFileAtomically(episode_path_, std::string(kEpisodeHeader) + "\n");
}

Status TrainFolder::Restore(Agent& agent, ActuatorNoise* noisy, LoopState* state, std::string* repairs, bool* restart,
                            RunLaunch launch) {
  // A run folder's leftovers from a kill, repaired before anything reads it.
  std::string actions;
  BPQL_RETURN_IF_ERROR(RepairFolder(Under(dir_, "resume"), &actions));
  BPQL_RETURN_IF_ERROR(RepairFolder(Under(dir_, "checkpoint"), &actions));
  BPQL_RETURN_IF_ERROR(RepairKeptCheckpoints(dir_, &actions));
  if (config_.progress && !actions.empty()) std::fprintf(stderr, "%s", actions.c_str());
  *repairs += actions;
  const std::string point = Under(dir_, "resume");
  std::error_code ec;
  *restart = !std::filesystem::exists(point, ec);
  // Provenance first: a run_info.json that does not read is refused before anything changes.
  std::vector<RunLaunch> launches;
  if (std::filesystem::exists(info_path_, ec)) BPQL_RETURN_IF_ERROR(ReadRunInfo(info_path_, &launches));
  // The summary is of a finished run; once the files change, the run goes on without one.
  auto remove_summary = [&]() -> Status {
    if (std::filesystem::exists(summary_path_, ec) && !std::filesystem::remove(summary_path_, ec))
      return Status::IoError(fmt::format("{}: cannot be removed ({})", summary_path_, ec.message()));
    return Status::Ok();
  };
  if (*restart) {
    // config.json is there but no resume point yet: the run was killed while starting. It
    // starts again from step 0 (what it did so far is determined by config.json alone).
    const std::string note = dir_ + ": no resume point yet (stopped while starting): the run starts again from step 0\n";
    if (config_.progress) std::fprintf(stderr, "%s", note.c_str());
    *repairs += note;
    BPQL_RETURN_IF_ERROR(remove_summary());
    std::filesystem::remove_all(Under(dir_, "checkpoints"), ec);  // evaluations that are gone
    if (ec) return Status::IoError(fmt::format("{}: cannot be removed ({})", Under(dir_, "checkpoints"), ec.message()));
    BPQL_RETURN_IF_ERROR(WriteHeadersAndConfig());
    launch.from_step = 0;
    return AppendRunLaunch(info_path_, launch, /*fresh=*/false);
  }
  const std::string state_path = Under(point, "state.json");
  nlohmann::json body;
  BPQL_RETURN_IF_ERROR(ReadResumeState(state_path, &body));
  if (!body.contains("settings") || !SameFixedSettings(body.at("settings"), config_))
    return Status::InvalidArgument(
        fmt::format("{}: config.json does not match the settings of its resume point {}", dir_, state_path));
  LoopState loaded;
  BPQL_RETURN_IF_ERROR(LoopStateFromJson(body, state_path, &loaded));
  if (noisy != nullptr) {
    if (!loaded.noise_rng) return Status::InvalidArgument(state_path + ": bad actuator-noise generator state");
    noisy->noise_rng().set_state(*loaded.noise_rng);
  } else {
    loaded.noise_rng.reset();
  }
  if (loaded.step > config_.steps)
    return Status::InvalidArgument(fmt::format("--steps {} is before the resume point at step {}", config_.steps, loaded.step));
  BPQL_RETURN_IF_ERROR(agent.Load(Under(point, "agent")));
  BPQL_RETURN_IF_ERROR(agent.LoadReplay(Under(point, "replay.bin")));
  BPQL_RETURN_IF_ERROR(RestoreKeptCheckpoints(point, loaded.step));
  // The files are brought back to the resume point, each replaced atomically: eval.csv
  // from the evaluations the resume point holds, losses.csv by its whole rows up to it.
  std::string eval_text = std::string(kEvalHeader) + "\n";
  for (const EvalPoint& e : loaded.evals) eval_text += EvalRow(e);
  // losses.csv in its own format: with the wall-time columns, or as an earlier build wrote it
  // (then there is no episodes.csv either).
  std::string loss_text;
  const Status loss_read = ReadRegularFile(loss_path_, &loss_text);
  if (!loss_read.ok()) return Status::InvalidArgument(loss_read.message());
  wall_columns_ = FirstLine(loss_text) != kLossHeaderWithoutWallTime;
  std::string kept;
  long rows = 0;
  BPQL_RETURN_IF_ERROR(KeepCsvRows(loss_path_, loss_text, wall_columns_ ? kLossHeader : kLossHeaderWithoutWallTime,
                                   wall_columns_ ? kLossFields : kLossFieldsWithoutWallTime, loaded.step, &kept, &rows));
  if (rows != loaded.step / config_.log_every)
    return Status::InvalidArgument(fmt::format("{}: {} rows up to step {}, {} expected (rows are missing)", loss_path_, rows,
                                               loaded.step, loaded.step / config_.log_every));
  // episodes.csv: a row per episode ended by the resume point (which is at an episode's end);
  // the last one's wall time is the run's at the resume point, where its clock goes on.
  std::string episode_kept;
  const bool has_episodes = std::filesystem::exists(episode_path_, ec);
  if (has_episodes != wall_columns_)
    return Status::InvalidArgument(
        wall_columns_ ? fmt::format("{}: missing (losses.csv has wall-time columns, so the run wrote one)", episode_path_)
                      : fmt::format("{}: a run whose losses.csv has no wall-time columns has no episodes.csv", episode_path_));
  clock_start_ = 0.0;
  clock_from_step_ = 0;
  if (has_episodes) {
    std::string episode_text;
    const Status episode_read = ReadRegularFile(episode_path_, &episode_text);
    if (!episode_read.ok()) return Status::InvalidArgument(episode_read.message());
    long episodes = 0;
    BPQL_RETURN_IF_ERROR(
        KeepCsvRows(episode_path_, episode_text, kEpisodeHeader, kEpisodeFields, loaded.step, &episode_kept, &episodes));
    if (episodes != loaded.episode)
      return Status::InvalidArgument(fmt::format("{}: {} rows up to step {}, {} expected (rows are missing)", episode_path_,
                                                 episodes, loaded.step, loaded.episode));
    if (episodes > 0) BPQL_RETURN_IF_ERROR(LastWallTime(episode_path_, episode_kept, &clock_start_));
  } else {
    clock_from_step_ = loaded.step;  // an earlier build's run: no wall time before the resume point
  }
  BPQL_RETURN_IF_ERROR(remove_summary());
  BPQL_RETURN_IF_ERROR(WriteFileAtomically(eval_path_, eval_text));
  FaultPoint("resume-csv-rewritten");
  BPQL_RETURN_IF_ERROR(WriteFileAtomically(loss_path_, kept));
  if (has_episodes) BPQL_RETURN_IF_ERROR(WriteFileAtomically(episode_path_, episode_kept));
  if (config_.tensorboard) BPQL_RETURN_IF_ERROR(RestoreEvents(loaded.step));
  BPQL_RETURN_IF_ERROR(WriteFileAtomically(config_path_, TrainConfigToJson(config_).dump(2) + "\n"));
  launch.from_step = loaded.step;
  BPQL_RETURN_IF_ERROR(AppendRunLaunch(info_path_, launch, /*fresh=*/false));
  *state = std::move(loaded);
  return Status::Ok();
}

Status TrainFolder::OpenCsvs() {
  if (!files_) return Status::Ok();
  BPQL_RETURN_IF_ERROR(eval_csv_.Open(eval_path_));
  BPQL_RETURN_IF_ERROR(loss_csv_.Open(loss_path_));
  if (config_.tensorboard) BPQL_RETURN_IF_ERROR(events_.Open(events_path_));
  return wall_columns_ ? episode_csv_.Open(episode_path_) : Status::Ok();
}

Status TrainFolder::AppendLosses(const LoopState& s, double wall_time_s) {
  if (!files_) return Status::Ok();
  const float n = s.stat_count > 0 ? static_cast<float>(s.stat_count) : 1.0f;
  std::string row = fmt::format("{},{:.6g},{:.6g},{:.6g},{:.6g},{:.6g},{},{:.6g}", s.step, s.sum.critic_loss / n,
                                s.sum.actor_loss / n, s.sum.alpha / n, s.sum.entropy / n, s.sum.model_loss / n,
                                s.episodes_in_log,
                                s.episodes_in_log > 0 ? s.returns_in_log / static_cast<double>(s.episodes_in_log)
                                                      : std::nan(""));
  const double steps_per_second = static_cast<double>(s.step - clock_from_step_) / std::max(wall_time_s, 1e-3);
  if (wall_columns_) row += fmt::format(",{:.3f},{:.1f}", wall_time_s, steps_per_second);
  BPQL_RETURN_IF_ERROR(loss_csv_.Append(row + "\n"));
  // Stable-Baselines3's names; the values are the row's.
  std::vector<std::pair<std::string, double>> scalars = {
      {"train/critic_loss", s.sum.critic_loss / n}, {"train/actor_loss", s.sum.actor_loss / n},
      {"train/ent_coef", s.sum.alpha / n},          {"train/entropy", s.sum.entropy / n},
      {"train/n_updates", static_cast<double>(s.updates)}};
  if (config_.agent.algorithm == Algorithm::kDelayedSac) scalars.emplace_back("train/model_loss", s.sum.model_loss / n);
  if (s.episodes_in_log > 0)
    scalars.emplace_back("rollout/ep_rew_mean", s.returns_in_log / static_cast<double>(s.episodes_in_log));
  if (wall_columns_) {
    scalars.emplace_back("time/fps", steps_per_second);
    scalars.emplace_back("time/updates_per_second", static_cast<double>(s.updates) / std::max(wall_time_s, 1e-3));
    scalars.emplace_back("time/time_elapsed", wall_time_s);
  }
  return AppendEvents(s.step, scalars);
}

Status TrainFolder::AppendEpisode(long step, double true_return, long length, double wall_time_s) {
  if (!files_ || !wall_columns_) return Status::Ok();
  BPQL_RETURN_IF_ERROR(episode_csv_.Append(fmt::format("{},{:.6g},{},{:.3f}\n", step, true_return, length, wall_time_s)));
  // CleanRL's names for the return and length of each training episode.
  return AppendEvents(step, {{"charts/episodic_return", true_return}, {"charts/episodic_length", static_cast<double>(length)}});
}

Status TrainFolder::WriteSummary(const RunSummary& summary) {
  if (!files_) return Status::Ok();
  return WriteRunSummary(summary_path_, summary);
}

Status TrainFolder::SaveEvaluation(const Agent& agent, const EvalPoint& point, bool best) {
  if (!files_) return Status::Ok();
  BPQL_RETURN_IF_ERROR(StageFolder(checkpoint_tmp_));
  BPQL_RETURN_IF_ERROR(AtStep(point.step, agent.Save(checkpoint_tmp_)));
  BPQL_RETURN_IF_ERROR(eval_csv_.Append(EvalRow(point)));
  // Stable-Baselines3's EvalCallback names.
  BPQL_RETURN_IF_ERROR(AppendEvents(point.step, {{"eval/mean_reward", point.mean},
                                                 {"eval/std_reward", point.std},
                                                 {"eval/min_reward", point.min},
                                                 {"eval/max_reward", point.max}}));
  BPQL_RETURN_IF_ERROR(CommitFolder(checkpoint_tmp_, Under(dir_, "checkpoint"), "checkpoint"));
  const bool periodic = config_.checkpoint_every > 0 && point.step % config_.checkpoint_every == 0;
  if (!periodic && !(best && config_.keep_best)) return Status::Ok();
  const std::string kept = Under(dir_, "checkpoints");
  std::error_code ec;
  std::filesystem::create_directories(kept, ec);
  if (ec) return Status::IoError(fmt::format("{}: cannot be created ({})", kept, ec.message()));
  // Each a save of its own, staged and swapped in whole as checkpoint/ is.
  auto save = [&](const std::string& name) -> Status {
    const std::string target = Under(kept, name), staged = target + ".tmp";
    BPQL_RETURN_IF_ERROR(StageFolder(staged));
    BPQL_RETURN_IF_ERROR(AtStep(point.step, agent.Save(staged)));
    return CommitFolder(staged, target, "kept-checkpoint");
  };
  if (best && config_.keep_best) BPQL_RETURN_IF_ERROR(save("best"));
  if (!periodic) return Status::Ok();
  BPQL_RETURN_IF_ERROR(save(fmt::format("step-{}", point.step)));
  if (config_.keep <= 0) return Status::Ok();
  std::vector<long> steps = KeptCheckpointSteps(dir_);
  for (std::size_t i = 0; i + static_cast<std::size_t>(config_.keep) < steps.size(); ++i) {
    std::filesystem::remove_all(Under(kept, fmt::format("step-{}", steps[i])), ec);
    if (ec) return Status::IoError(fmt::format("{}: cannot be removed ({})", Under(kept, fmt::format("step-{}", steps[i])), ec.message()));
  }
  return Status::Ok();
}

Status TrainFolder::RestoreEvents(long step) const {
  // The events are appended in step order beside the rows: those up to the resume point are
  // the file as it was then (a run that had none, or a file cut before its header, starts
  // one here).
  std::string text, kept;
  std::vector<EventScalar> scalars;
  std::error_code ec;
  if (std::filesystem::exists(events_path_, ec)) {
    const Status read = ReadRegularFile(events_path_, &text);
    if (!read.ok()) return Status::InvalidArgument(read.message());
    BPQL_RETURN_IF_ERROR(ReadEventFile(events_path_, text, step, &scalars, &kept));
  }
  if (kept.empty()) kept = EventFileHeader(UnixSeconds());
  return WriteFileAtomically(events_path_, kept);
}

Status TrainFolder::RestoreKeptCheckpoints(const std::string& point, long step) const {
  // Those of evaluations after the resume point go (the resumed run saves them again, the
  // same); the best is the resume point's copy, or none if it had none.
  const std::string kept = Under(dir_, "checkpoints");
  std::error_code ec;
  for (long s : KeptCheckpointSteps(dir_))
    if (s > step) {
      std::filesystem::remove_all(Under(kept, fmt::format("step-{}", s)), ec);
      if (ec) return Status::IoError(fmt::format("{}/step-{}: cannot be removed ({})", kept, s, ec.message()));
    }
  const std::string best = Under(kept, "best"), saved = Under(point, "best");
  if (std::filesystem::is_directory(saved, ec)) {
    const std::string staged = best + ".tmp";
    BPQL_RETURN_IF_ERROR(StageFolder(staged));
    std::filesystem::copy(saved, staged, std::filesystem::copy_options::recursive, ec);
    if (ec) return Status::IoError(fmt::format("{}: cannot be copied to {} ({})", saved, staged, ec.message()));
    return CommitFolder(staged, best, "kept-checkpoint");
  }
  std::filesystem::remove_all(best, ec);
  if (ec) return Status::IoError(fmt::format("{}: cannot be removed ({})", best, ec.message()));
  return Status::Ok();
}

std::vector<long> KeptCheckpointSteps(const std::string& dir) {
  std::vector<long> steps;
  std::error_code ec;
  for (const auto& e : std::filesystem::directory_iterator(Under(dir, "checkpoints"), ec)) {
    const std::string name = e.path().filename().string();
    if (name.rfind("step-", 0) != 0 || name.size() <= 5 || name.size() > 5 + 18 ||
        name.find_first_not_of("0123456789", 5) != std::string::npos || !e.is_directory(ec))
      continue;
    steps.push_back(std::stol(name.substr(5)));
  }
  std::sort(steps.begin(), steps.end());
  return steps;
}

Status TrainFolder::SaveResumePoint(const Agent& agent, const LoopState& state) {
  if (!files_) return Status::Ok();
  // The rows the resume point counts on reach the disk before it does.
  BPQL_RETURN_IF_ERROR(eval_csv_.Sync());
  BPQL_RETURN_IF_ERROR(loss_csv_.Sync());
  if (episode_csv_.is_open()) BPQL_RETURN_IF_ERROR(episode_csv_.Sync());
  if (events_.is_open()) BPQL_RETURN_IF_ERROR(events_.Sync());
  BPQL_RETURN_IF_ERROR(StageFolder(resume_tmp_));  // whatever a failed save left there goes
  BPQL_RETURN_IF_ERROR(StageFolder(resume_tmp_ + "/agent"));
  BPQL_RETURN_IF_ERROR(AtStep(state.step, agent.Save(resume_tmp_ + "/agent")));
  // The best checkpoint as it is now: a resume from here puts it back (the launch that goes
  // on past this point may replace it with a later evaluation's).
  std::error_code ec;
  const std::string best = Under(Under(dir_, "checkpoints"), "best");
  if (std::filesystem::is_directory(best, ec)) {
    std::filesystem::copy(best, resume_tmp_ + "/best", std::filesystem::copy_options::recursive, ec);
    if (ec) return Status::IoError(fmt::format("{}: cannot be copied into the resume point ({})", best, ec.message()));
  }
  BPQL_RETURN_IF_ERROR(agent.SaveReplay(resume_tmp_ + "/replay.bin"));
  BPQL_RETURN_IF_ERROR(WriteResumeState(resume_tmp_ + "/state.json", FixedSettings(config_), state));
  FaultPoint("file");
  return CommitFolder(resume_tmp_, Under(dir_, "resume"), "resume");
}

}  // namespace bpql::deep
