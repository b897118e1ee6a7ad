#include "training/train_folder.hpp"

#include <cmath>
#include <cstdio>
#include <filesystem>

#include <fmt/format.h>

#include "bpql/deep/training/run_files.hpp"
#include "bpql/deep/training/train_options.hpp"
#include "bpql/support/file_io.hpp"

namespace bpql::deep {

namespace {

constexpr const char* kEvalHeader = "step,mean,std,min,max";
constexpr const char* kLossHeader = "step,critic_loss,actor_loss,alpha,entropy,model_loss,episodes,train_return";
constexpr int kLossFields = 8;

std::string EvalRow(const EvalPoint& p) {
  return fmt::format("{},{:.6g},{:.6g},{:.6g},{:.6g}\n", p.step, p.mean, p.std, p.min, p.max);
}

// A save refused because the agent diverged names the step.
Status AtStep(long step, const Status& s) {
  return s.ok() || s.code() != StatusCode::kNonFinite ? s : Status::NonFinite(fmt::format("step {}: {}", step, s.message()));
}

std::string Under(const std::string& dir, const char* name) { return (std::filesystem::path(dir) / name).string(); }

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
      config_path_(Under(dir_, "config.json")),
      checkpoint_tmp_(Under(dir_, "checkpoint.tmp")),
      resume_tmp_(Under(dir_, "resume.tmp")) {}

Status TrainFolder::WriteHeadersAndConfig() const {
  BPQL_RETURN_IF_ERROR(WriteFileAtomically(eval_path_, std::string(kEvalHeader) + "\n"));
  BPQL_RETURN_IF_ERROR(WriteFileAtomically(loss_path_, std::string(kLossHeader) + "\n"));
  return WriteFileAtomically(config_path_, TrainConfigToJson(config_).dump(2) + "\n");
}

Status TrainFolder::Create() {
  if (!files_) return Status::Ok();
  std::error_code ec;
  std::filesystem::create_directories(dir_, ec);
  if (ec) return Status::InvalidArgument(fmt::format("{}: cannot create the run folder ({})", dir_, ec.message()));
  BPQL_RETURN_IF_ERROR(lock_.Acquire(dir_));
  std::string found;
  if (HoldsRunFiles(dir_, &found)) {
    if (!config_.overwrite)
      return Status::InvalidArgument(
          fmt::format("{}: already holds a run ({}); --overwrite replaces it, --resume {} continues it", dir_, found, dir_));
    BPQL_RETURN_IF_ERROR(RemoveRunFiles(dir_));
  }
  BPQL_RETURN_IF_ERROR(WriteFileAtomically(config_path_, TrainConfigToJson(config_).dump(2) + "\n"));
  FaultPoint("config-written");
  BPQL_RETURN_IF_ERROR(WriteFileAtomically(eval_path_, std::string(kEvalHeader) + "\n"));
  return WriteFileAtomically(loss_path_, std::string(kLossHeader) + "\n");
}

Status TrainFolder::Restore(Agent& agent, ActuatorNoise* noisy, LoopState* state, std::string* repairs, bool* restart) {
  // A run folder's leftovers from a kill, repaired before anything reads it.
  std::string actions;
  BPQL_RETURN_IF_ERROR(RepairFolder(Under(dir_, "resume"), &actions));
  BPQL_RETURN_IF_ERROR(RepairFolder(Under(dir_, "checkpoint"), &actions));
  if (config_.progress && !actions.empty()) std::fprintf(stderr, "%s", actions.c_str());
  *repairs += actions;
  const std::string point = Under(dir_, "resume");
  std::error_code ec;
  *restart = !std::filesystem::exists(point, ec);
  if (*restart) {
    // config.json is there but no resume point yet: the run was killed while starting. It
    // starts again from step 0 (what it did so far is determined by config.json alone).
    const std::string note = dir_ + ": no resume point yet (stopped while starting): the run starts again from step 0\n";
    if (config_.progress) std::fprintf(stderr, "%s", note.c_str());
    *repairs += note;
    return WriteHeadersAndConfig();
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
  // The files are brought back to the resume point, each replaced atomically: eval.csv
  // from the evaluations the resume point holds, losses.csv by its whole rows up to it.
  std::string eval_text = std::string(kEvalHeader) + "\n";
  for (const EvalPoint& e : loaded.evals) eval_text += EvalRow(e);
  std::string loss_text;
  const Status loss_read = ReadRegularFile(loss_path_, &loss_text);
  if (!loss_read.ok()) return Status::InvalidArgument(loss_read.message());
  std::string kept;
  long rows = 0;
  BPQL_RETURN_IF_ERROR(KeepCsvRows(loss_path_, loss_text, kLossHeader, kLossFields, loaded.step, &kept, &rows));
  if (rows != loaded.step / config_.log_every)
    return Status::InvalidArgument(fmt::format("{}: {} rows up to step {}, {} expected (rows are missing)", loss_path_, rows,
                                               loaded.step, loaded.step / config_.log_every));
  BPQL_RETURN_IF_ERROR(WriteFileAtomically(eval_path_, eval_text));
  FaultPoint("resume-csv-rewritten");
  BPQL_RETURN_IF_ERROR(WriteFileAtomically(loss_path_, kept));
  BPQL_RETURN_IF_ERROR(WriteFileAtomically(config_path_, TrainConfigToJson(config_).dump(2) + "\n"));
  *state = std::move(loaded);
  return Status::Ok();
}

Status TrainFolder::OpenCsvs() {
  if (!files_) return Status::Ok();
  BPQL_RETURN_IF_ERROR(eval_csv_.Open(eval_path_));
  return loss_csv_.Open(loss_path_);
}

Status TrainFolder::AppendLosses(const LoopState& s) {
  if (!files_) return Status::Ok();
  const float n = s.stat_count > 0 ? static_cast<float>(s.stat_count) : 1.0f;
  return loss_csv_.Append(fmt::format("{},{:.6g},{:.6g},{:.6g},{:.6g},{:.6g},{},{:.6g}\n", s.step, s.sum.critic_loss / n,
                                      s.sum.actor_loss / n, s.sum.alpha / n, s.sum.entropy / n, s.sum.model_loss / n,
                                      s.episodes_in_log,
                                      s.episodes_in_log > 0 ? s.returns_in_log / static_cast<double>(s.episodes_in_log)
                                                            : std::nan("")));
}

Status TrainFolder::SaveEvaluation(const Agent& agent, const EvalPoint& point) {
  if (!files_) return Status::Ok();
  BPQL_RETURN_IF_ERROR(StageFolder(checkpoint_tmp_));
  BPQL_RETURN_IF_ERROR(AtStep(point.step, agent.Save(checkpoint_tmp_)));
  BPQL_RETURN_IF_ERROR(eval_csv_.Append(EvalRow(point)));
  return CommitFolder(checkpoint_tmp_, Under(dir_, "checkpoint"), "checkpoint");
}

Status TrainFolder::SaveResumePoint(const Agent& agent, const LoopState& state) {
  if (!files_) return Status::Ok();
  // The rows the resume point counts on reach the disk before it does.
  BPQL_RETURN_IF_ERROR(eval_csv_.Sync());
  BPQL_RETURN_IF_ERROR(loss_csv_.Sync());
  BPQL_RETURN_IF_ERROR(StageFolder(resume_tmp_));  // whatever a failed save left there goes
  BPQL_RETURN_IF_ERROR(StageFolder(resume_tmp_ + "/agent"));
  BPQL_RETURN_IF_ERROR(AtStep(state.step, agent.Save(resume_tmp_ + "/agent")));
  BPQL_RETURN_IF_ERROR(agent.SaveReplay(resume_tmp_ + "/replay.bin"));
  BPQL_RETURN_IF_ERROR(WriteResumeState(resume_tmp_ + "/state.json", FixedSettings(config_), state));
  FaultPoint("file");
  return CommitFolder(resume_tmp_, Under(dir_, "resume"), "resume");
}

}  // namespace bpql::deep
