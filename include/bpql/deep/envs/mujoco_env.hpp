// MuJoCo tasks for the deep trainer: an adapter from a MuJoCo model (MJCF, loaded with
// mj_loadXML from a file or from a string through a virtual file system) to the Environment
// interface, with the paper's six tasks following Gymnasium's v4 definitions of observation,
// reward, termination, frame skip, reset noise and time limit (docs/mujoco.md):
//
//   task              obs act  frame skip x timestep  reward                          ends
//   InvertedPendulum   4   1   2 x 0.02  = 0.04 s     1 per step                      |angle| > 0.2
//   HalfCheetah       17   6   5 x 0.01  = 0.05 s     x velocity - 0.1 |a|^2          time limit
//   Hopper            11   3   4 x 0.002 = 0.008 s    x velocity + 1 - 1e-3 |a|^2     unhealthy
//   Walker2d          17   6   4 x 0.002 = 0.008 s    x velocity + 1 - 1e-3 |a|^2     unhealthy
//   Swimmer            8   2   4 x 0.01  = 0.04 s     x velocity - 1e-4 |a|^2         time limit
//   Reacher           11   2   2 x 0.01  = 0.02 s     -|fingertip - target| - |a|^2   time limit
//
// Episodes are truncated after 1000 steps (Reacher: 50, as Gymnasium registers it). The
// project's own models are embedded (src/deep/envs/mujoco_models.cpp); any other MJCF model with
// the task's structure (joint and actuator counts, and for Reacher bodies "fingertip" and
// "target"), e.g. Gymnasium's own assets, can be loaded instead.
#pragma once

#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include "bpql/deep/envs/env.hpp"
#include "bpql/support/status.hpp"

struct mjModel_;
struct mjData_;

namespace bpql::deep {

enum class MujocoTask { kInvertedPendulum, kHalfCheetah, kHopper, kWalker2d, kSwimmer, kReacher };

/// The task names accepted by ParseMujocoTask, in the order of the paper's Table 2 columns.
std::vector<std::string> MujocoTaskNames();
/// "Hopper" -> MujocoTask::kHopper; false when `name` is not one of MujocoTaskNames().
bool ParseMujocoTask(const std::string& name, MujocoTask* task);
std::string MujocoTaskName(MujocoTask task);
/// The project's MJCF model of `task` (the XML text).
const char* BuiltInMujocoModel(MujocoTask task);

/// Largest MJCF file Create reads, with every file it includes or names as an asset together
/// (a model is text of a few kilobytes; this only keeps a mistaken argument, e.g. a disk
/// image, from being parsed).
constexpr std::uint64_t kMaxMujocoModelBytes = 64ULL << 20;

/// MuJoCo speaks only through the toolkit: its warning and error handlers are replaced, once
/// per process (the first Create does it), so that nothing is written to MUJOCO_LOG.TXT or
/// printed on stdout. Warnings are collected per thread and become part of the Status of
/// the load or step that raised them; a MuJoCo error (fatal by MuJoCo's contract: its
/// handler must not return) prints one line "bpql: MuJoCo error: ..." on stderr and exits
/// with status 1.
void InstallMujocoHandlers();

class MujocoEnvironment final : public Environment {
 public:
  /// Loads the task's model: the built-in one when `model_file` is empty, else that MJCF file.
  /// The file is first checked as ReadRegularFile does (a regular file, at most
  /// kMaxMujocoModelBytes). Fails (InvalidArgument) with a one-line message naming the file
  /// (or "built-in <Task> model") and MuJoCo's own message when MuJoCo cannot load or compile
  /// it, warns while loading it (e.g. a NaN in the XML), finds its initial state unstable, or
  /// when it does not fit the task.
  static Status Create(MujocoTask task, const std::string& model_file, std::unique_ptr<MujocoEnvironment>* env);
  /// Loads the task's model from MJCF text; `label` names it in error messages.
  static Status CreateFromString(MujocoTask task, const std::string& xml, const std::string& label,
                                 std::unique_ptr<MujocoEnvironment>* env);
  ~MujocoEnvironment() override;
  MujocoEnvironment(const MujocoEnvironment&) = delete;
  MujocoEnvironment& operator=(const MujocoEnvironment&) = delete;

  std::string name() const override { return MujocoTaskName(task_); }
  int observation_dim() const override { return obs_dim_; }
  int action_dim() const override { return static_cast<int>(low_.size()); }
  const std::vector<double>& action_low() const override { return low_; }
  const std::vector<double>& action_high() const override { return high_; }
  std::vector<double> NoOpAction() const override;
  int max_episode_steps() const override { return max_steps_; }
  /// Gymnasium's reset: qpos = qpos0 + noise, qvel = noise (the task's law and scale).
  void Reset(std::uint64_t seed, double* obs) override;
  /// Sets the controls to the action clipped to the actuators' control ranges (MuJoCo's own
  /// clamping), runs frame_skip physics steps; the control cost uses the action as given,
  /// as Gymnasium's does.
  /// A step after which MuJoCo flagged a bad number (qpos, qvel, qacc or ctrl: the simulation
  /// turned unstable and MuJoCo reset it) or after which the observation is not finite ends
  /// the episode (terminated), and Health() then says NonFinite, naming the model, the step of
  /// the episode and MuJoCo's warning.
  StepResult Step(const double* action, double* obs) override;
  Status Health() const override { return health_; }

  MujocoTask task() const { return task_; }
  int frame_skip() const { return frame_skip_; }
  /// Seconds of simulated time per Step (timestep x frame skip).
  double dt() const;
  int nq() const;
  int nv() const;
  /// Generalised positions and velocities (nq and nv values).
  const double* qpos() const;
  const double* qvel() const;
  /// Overwrites the state (nq and nv values) as Gymnasium's set_state does; for tests.
  void SetState(const double* qpos, const double* qvel);
  /// Hopper and Walker2d: Gymnasium's is_healthy on the current state; true for the others.
  bool healthy() const;
  /// Writes the observation of the current state.
  void Observe(double* obs) const;

 private:
  MujocoEnvironment(MujocoTask task, mjModel_* model, mjData_* data, std::string label);
  // Checks that `model` (null when loading failed with `error`) fits `task`; takes ownership.
  static Status Adopt(MujocoTask task, mjModel_* model, const char* error, const std::string& label,
                      std::unique_ptr<MujocoEnvironment>* env);

  MujocoTask task_;
  mjModel_* model_;
  mjData_* data_;
  int obs_dim_ = 0, frame_skip_ = 1, max_steps_ = 1000, steps_ = 0;
  int fingertip_body_ = -1, target_body_ = -1;
  std::vector<double> low_, high_;
  std::string label_;  // the model file, or "built-in <Task> model"
  Status health_;
};

}  // namespace bpql::deep
