#include "bpql/deep/envs/mujoco_env.hpp"

#include <algorithm>
#include <array>
#include <cmath>
#include <cstring>
#include <cstdio>
#include <cstdlib>
#include <mutex>

#include <mujoco/mujoco.h>

#include "bpql/support/file_io.hpp"
#include "envs/mjcf_files.hpp"
#include "bpql/support/random.hpp"

namespace bpql::deep {

namespace {

// What a model must have, and the task's Gymnasium v4 constants.
struct TaskSpec {
  const char* name;
  int nq, nv, nu, obs_dim, frame_skip, max_steps;
};

TaskSpec Spec(MujocoTask task) {
  switch (task) {
    case MujocoTask::kInvertedPendulum: return {"InvertedPendulum", 2, 2, 1, 4, 2, 1000};
    case MujocoTask::kHalfCheetah: return {"HalfCheetah", 9, 9, 6, 17, 5, 1000};
    case MujocoTask::kHopper: return {"Hopper", 6, 6, 3, 11, 4, 1000};
    case MujocoTask::kWalker2d: return {"Walker2d", 9, 9, 6, 17, 4, 1000};
    case MujocoTask::kSwimmer: return {"Swimmer", 5, 5, 2, 8, 4, 1000};
    case MujocoTask::kReacher: return {"Reacher", 4, 4, 2, 11, 2, 50};
  }
  return {"?", 0, 0, 0, 0, 1, 1};
}

constexpr std::array<MujocoTask, 6> kTasks = {MujocoTask::kHalfCheetah, MujocoTask::kWalker2d, MujocoTask::kHopper,
                                              MujocoTask::kSwimmer, MujocoTask::kInvertedPendulum, MujocoTask::kReacher};

// Each reset draws from its own stream, as the built-in tasks do (env.cpp).

std::string OneLine(std::string text) {
  while (!text.empty() && (text.back() == '\n' || text.back() == ' ' || text.back() == '\r')) text.pop_back();
  std::replace(text.begin(), text.end(), '\n', ' ');
  return PrintableText(text);
}

// MuJoCo's warnings of this thread since the last TakeMujocoWarnings (a few hundred bytes at
// most: MuJoCo warns once per kind and episode, and the rest would repeat it).
thread_local std::string t_warnings;

void CollectWarning(const char* message) {
  if (t_warnings.size() > 600) return;
  if (!t_warnings.empty()) t_warnings += "; ";
  t_warnings += OneLine(message != nullptr ? message : "");
}

std::string TakeMujocoWarnings() {
  std::string w;
  w.swap(t_warnings);
  return w;
}

[[noreturn]] void FatalMujocoError(const char* message) {
  // MuJoCo's contract: this handler must not return (the engine is not written to continue).
  const std::string line = OneLine(message != nullptr ? message : "");
  std::fprintf(stderr, "bpql: MuJoCo error: %s\n", line.c_str());
  std::fflush(stderr);
  std::_Exit(1);
}

// The warnings that mean the state is garbage (MuJoCo then resets the simulation itself).
bool BadNumberFlagged(const mjData* data) {
  for (int w : {mjWARN_BADQPOS, mjWARN_BADQVEL, mjWARN_BADQACC, mjWARN_BADCTRL})
    if (data->warning[w].number > 0) return true;
  return false;
}

}  // namespace

void InstallMujocoHandlers() {
  static std::once_flag once;
  std::call_once(once, [] {
    mju_user_warning = CollectWarning;
    mju_user_error = FatalMujocoError;
  });
}

std::vector<std::string> MujocoTaskNames() {
  std::vector<std::string> names;
  for (MujocoTask t : kTasks) names.push_back(Spec(t).name);
  return names;
}

bool ParseMujocoTask(const std::string& name, MujocoTask* task) {
  for (MujocoTask t : kTasks)
    if (name == Spec(t).name) {
      *task = t;
      return true;
    }
  return false;
}

std::string MujocoTaskName(MujocoTask task) { return Spec(task).name; }

MujocoEnvironment::MujocoEnvironment(MujocoTask task, mjModel* model, mjData* data, std::string label)
    : task_(task), model_(model), data_(data), label_(std::move(label)) {
  const TaskSpec spec = Spec(task);
  obs_dim_ = spec.obs_dim;
  frame_skip_ = spec.frame_skip;
  max_steps_ = spec.max_steps;
  for (int i = 0; i < model_->nu; ++i) {
    low_.push_back(model_->actuator_ctrlrange[2 * i]);
    high_.push_back(model_->actuator_ctrlrange[2 * i + 1]);
  }
  fingertip_body_ = mj_name2id(model_, mjOBJ_BODY, "fingertip");
  target_body_ = mj_name2id(model_, mjOBJ_BODY, "target");
}

MujocoEnvironment::~MujocoEnvironment() {
  mj_deleteData(data_);
  mj_deleteModel(model_);
}

Status MujocoEnvironment::Create(MujocoTask task, const std::string& model_file,
                                 std::unique_ptr<MujocoEnvironment>* env) {
  if (model_file.empty())
    return CreateFromString(task, BuiltInMujocoModel(task), "built-in " + MujocoTaskName(task) + " model", env);
  InstallMujocoHandlers();
  // The checks of ReadRegularFile (no folder, device or fifo; a size cap) before MuJoCo sees it.
  std::string text;
  if (Status read = ReadRegularFile(model_file, kMaxMujocoModelBytes, &text); !read.ok()) return read;
  // So is every file the model makes MuJoCo open (includes, meshes, textures), all together
  // within the same cap: MuJoCo would read a fifo forever and an included file whole.
  BPQL_RETURN_IF_ERROR(CheckMjcfFiles(model_file, text, kMaxMujocoModelBytes));
  // Loaded from the file itself, so that its includes and assets resolve next to it.
  char error[1000] = "";
  TakeMujocoWarnings();
  mjModel* model = mj_loadXML(model_file.c_str(), nullptr, error, sizeof(error));
  return Adopt(task, model, error, model_file, env);
}

Status MujocoEnvironment::CreateFromString(MujocoTask task, const std::string& xml, const std::string& label,
                                           std::unique_ptr<MujocoEnvironment>* env) {
  InstallMujocoHandlers();
  auto vfs = std::make_unique<mjVFS>();
  mj_defaultVFS(vfs.get());
  const char* vname = "model.xml";
  if (mj_makeEmptyFileVFS(vfs.get(), vname, static_cast<int>(xml.size())) != 0)
    return Status::ResourceExhausted(label + ": MuJoCo's virtual file system refused the model");
  const int index = mj_findFileVFS(vfs.get(), vname);
  std::memcpy(vfs->filedata[index], xml.data(), xml.size());
  char error[1000] = "";
  TakeMujocoWarnings();
  mjModel* model = mj_loadXML(vname, vfs.get(), error, sizeof(error));
  mj_deleteVFS(vfs.get());
  return Adopt(task, model, error, label, env);
}

Status MujocoEnvironment::Adopt(MujocoTask task, mjModel* model, const char* error, const std::string& label,
                                std::unique_ptr<MujocoEnvironment>* env) {
  const TaskSpec spec = Spec(task);
  const std::string warnings = TakeMujocoWarnings();
  const std::string shown = PrintableText(label);
  if (model == nullptr) {
    std::string message = shown + ": MuJoCo cannot load the model: " + OneLine(error);
    if (!warnings.empty()) message += " (MuJoCo warned: " + warnings + ")";
    return Status::InvalidArgument(message);
  }
  if (!warnings.empty()) {
    mj_deleteModel(model);
    return Status::InvalidArgument(shown + ": MuJoCo warned while loading the model: " + warnings);
  }
  auto fail = [&](const std::string& what) {
    mj_deleteModel(model);
    return Status::InvalidArgument(shown + ": does not fit " + spec.name + ": " + what);
  };
  if (model->nu != spec.nu)
    return fail("needs " + std::to_string(spec.nu) + " actuators, the model has " + std::to_string(model->nu));
  if (model->nq != spec.nq || model->nv != spec.nv)
    return fail("needs " + std::to_string(spec.nq) + " position and " + std::to_string(spec.nv) +
                " velocity coordinates (joints), the model has " + std::to_string(model->nq) + " and " +
                std::to_string(model->nv));
  for (int i = 0; i < model->nu; ++i) {
    if (!model->actuator_ctrllimited[i] || !(model->actuator_ctrlrange[2 * i] < model->actuator_ctrlrange[2 * i + 1]))
      return fail("actuator " + std::to_string(i) + " has no control range (ctrllimited, ctrlrange)");
  }
  if (task == MujocoTask::kReacher &&
      (mj_name2id(model, mjOBJ_BODY, "fingertip") < 0 || mj_name2id(model, mjOBJ_BODY, "target") < 0))
    return fail("needs bodies named 'fingertip' and 'target'");
  mjData* data = mj_makeData(model);
  if (data == nullptr) {
    mj_deleteModel(model);
    return Status::ResourceExhausted(shown + ": MuJoCo cannot allocate the simulation data");
  }
  // The initial state must be sound too (a NaN or absurd inertia, range or gear that the
  // compiler let through shows here or in the first step).
  mj_forward(model, data);
  bool finite = true;
  for (int i = 0; i < model->nq; ++i) finite = finite && std::isfinite(data->qpos[i]);
  for (int i = 0; i < model->nv; ++i) finite = finite && std::isfinite(data->qacc[i]) && std::abs(data->qacc[i]) < mjMAXVAL;
  const std::string forward_warnings = TakeMujocoWarnings();
  if (!finite || BadNumberFlagged(data) || !forward_warnings.empty()) {
    mj_deleteData(data);
    mj_deleteModel(model);
    return Status::InvalidArgument(shown + ": the model's initial state is not sound" +
                                   (forward_warnings.empty() ? std::string(" (non-finite qpos or qacc)")
                                                             : " (MuJoCo: " + forward_warnings + ")"));
  }
  env->reset(new MujocoEnvironment(task, model, data, shown));
  return Status::Ok();
}

std::vector<double> MujocoEnvironment::NoOpAction() const {
  std::vector<double> a(low_.size(), 0.0);
  for (std::size_t i = 0; i < a.size(); ++i) a[i] = std::clamp(0.0, low_[i], high_[i]);
  return a;
}

double MujocoEnvironment::dt() const { return model_->opt.timestep * frame_skip_; }
int MujocoEnvironment::nq() const { return model_->nq; }
int MujocoEnvironment::nv() const { return model_->nv; }
const double* MujocoEnvironment::qpos() const { return data_->qpos; }
const double* MujocoEnvironment::qvel() const { return data_->qvel; }

void MujocoEnvironment::SetState(const double* qpos, const double* qvel) {
  std::copy(qpos, qpos + model_->nq, data_->qpos);
  std::copy(qvel, qvel + model_->nv, data_->qvel);
  mj_forward(model_, data_);
}

void MujocoEnvironment::Reset(std::uint64_t seed, double* obs) {
  Rng rng = ResetRng(seed);
  mj_resetData(model_, data_);
  const int nq = model_->nq, nv = model_->nv;
  std::vector<double> qpos(model_->qpos0, model_->qpos0 + nq), qvel(static_cast<std::size_t>(nv), 0.0);
  auto uniform = [&](std::vector<double>& v, double scale) {
    for (double& x : v) x += rng.Uniform(-scale, scale);
  };
  switch (task_) {
    case MujocoTask::kInvertedPendulum:
      uniform(qpos, 0.01);
      uniform(qvel, 0.01);
      break;
    case MujocoTask::kHalfCheetah:
      uniform(qpos, 0.1);
      for (double& x : qvel) x += 0.1 * rng.Normal();
      break;
    case MujocoTask::kHopper:
    case MujocoTask::kWalker2d:
      uniform(qpos, 5e-3);
      uniform(qvel, 5e-3);
      break;
    case MujocoTask::kSwimmer:
      uniform(qpos, 0.1);
      uniform(qvel, 0.1);
      break;
    case MujocoTask::kReacher: {
      uniform(qpos, 0.1);
      double gx, gy;
      do {
        gx = rng.Uniform(-0.2, 0.2);
        gy = rng.Uniform(-0.2, 0.2);
      } while (std::sqrt(gx * gx + gy * gy) >= 0.2);
      qpos[nq - 2] = gx;
      qpos[nq - 1] = gy;
      uniform(qvel, 0.005);
      qvel[nv - 2] = qvel[nv - 1] = 0.0;
      break;
    }
  }
  SetState(qpos.data(), qvel.data());
  steps_ = 0;
  health_ = Status::Ok();
  TakeMujocoWarnings();
  Observe(obs);
}

void MujocoEnvironment::Observe(double* obs) const {
  const double* q = data_->qpos;
  const double* v = data_->qvel;
  const int nq = model_->nq, nv = model_->nv;
  int k = 0;
  switch (task_) {
    case MujocoTask::kInvertedPendulum:
      for (int i = 0; i < nq; ++i) obs[k++] = q[i];
      for (int i = 0; i < nv; ++i) obs[k++] = v[i];
      break;
    case MujocoTask::kHalfCheetah:  // x excluded
      for (int i = 1; i < nq; ++i) obs[k++] = q[i];
      for (int i = 0; i < nv; ++i) obs[k++] = v[i];
      break;
    case MujocoTask::kHopper:  // x excluded, velocities clipped to [-10, 10]
    case MujocoTask::kWalker2d:
      for (int i = 1; i < nq; ++i) obs[k++] = q[i];
      for (int i = 0; i < nv; ++i) obs[k++] = std::clamp(v[i], -10.0, 10.0);
      break;
    case MujocoTask::kSwimmer:  // x and y excluded
      for (int i = 2; i < nq; ++i) obs[k++] = q[i];
      for (int i = 0; i < nv; ++i) obs[k++] = v[i];
      break;
    case MujocoTask::kReacher: {
      obs[k++] = std::cos(q[0]);
      obs[k++] = std::cos(q[1]);
      obs[k++] = std::sin(q[0]);
      obs[k++] = std::sin(q[1]);
      for (int i = 2; i < nq; ++i) obs[k++] = q[i];
      obs[k++] = v[0];
      obs[k++] = v[1];
      for (int i = 0; i < 3; ++i) obs[k++] = data_->xpos[3 * fingertip_body_ + i] - data_->xpos[3 * target_body_ + i];
      break;
    }
  }
}

bool MujocoEnvironment::healthy() const {
  const double* q = data_->qpos;
  if (task_ == MujocoTask::kHopper) {
    // Gymnasium: state_vector()[2:] in (-100, 100), z in (0.7, inf), angle in (-0.2, 0.2).
    for (int i = 2; i < model_->nq; ++i)
      if (!(q[i] > -100.0 && q[i] < 100.0)) return false;
    for (int i = 0; i < model_->nv; ++i)
      if (!(data_->qvel[i] > -100.0 && data_->qvel[i] < 100.0)) return false;
    return q[1] > 0.7 && q[2] > -0.2 && q[2] < 0.2;
  }
  if (task_ == MujocoTask::kWalker2d) return q[1] > 0.8 && q[1] < 2.0 && q[2] > -1.0 && q[2] < 1.0;
  return true;
}

StepResult MujocoEnvironment::Step(const double* action, double* obs) {
  const int nu = model_->nu;
  double ctrl_sq = 0.0;
  for (int i = 0; i < nu; ++i) {
    data_->ctrl[i] = std::clamp(action[i], low_[i], high_[i]);
    ctrl_sq += action[i] * action[i];
  }
  StepResult r;
  double reacher_dist = 0.0;
  if (task_ == MujocoTask::kReacher) {  // Gymnasium v4 measures the distance before the step
    double ss = 0.0;
    for (int i = 0; i < 3; ++i) {
      const double d = data_->xpos[3 * fingertip_body_ + i] - data_->xpos[3 * target_body_ + i];
      ss += d * d;
    }
    reacher_dist = std::sqrt(ss);
  }
  const double x_before = data_->qpos[0];
  for (int i = 0; i < frame_skip_; ++i) mj_step(model_, data_);
  const double x_velocity = (data_->qpos[0] - x_before) / dt();
  ++steps_;
  Observe(obs);
  bool finite = std::isfinite(x_velocity);
  for (int i = 0; i < obs_dim_; ++i) finite = finite && std::isfinite(obs[i]);
  if (!finite || BadNumberFlagged(data_)) {
    // MuJoCo has reset the state behind our back (or it holds NaN): what follows would be
    // training on garbage. End the episode and say why.
    const std::string warnings = TakeMujocoWarnings();
    health_ = Status::NonFinite(label_ + ": the simulation became unstable at step " + std::to_string(steps_) +
                                " of the episode (" +
                                (warnings.empty() ? std::string("non-finite state") : "MuJoCo: " + warnings) + ")");
    StepResult bad;
    bad.terminated = true;
    return bad;
  }
  switch (task_) {
    case MujocoTask::kInvertedPendulum:
      r.reward = 1.0;
      r.terminated = std::abs(obs[1]) > 0.2;  // the observation is finite: checked above
      break;
    case MujocoTask::kHalfCheetah: r.reward = x_velocity - 0.1 * ctrl_sq; break;
    case MujocoTask::kHopper:
    case MujocoTask::kWalker2d:
      r.reward = x_velocity + 1.0 - 1e-3 * ctrl_sq;
      r.terminated = !healthy();
      break;
    case MujocoTask::kSwimmer: r.reward = x_velocity - 1e-4 * ctrl_sq; break;
    case MujocoTask::kReacher: r.reward = -reacher_dist - ctrl_sq; break;
  }
  r.truncated = steps_ >= max_steps_;
  return r;
}

}  // namespace bpql::deep
