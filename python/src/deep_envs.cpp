// The deep side's environments for Python (bpql._bpql): a built-in task, optionally behind
// constant observation and action delays, with Gymnasium's reset/step protocol. The Python
// layer (bpql.make) adds the spaces and the info dictionary.
#include <pybind11/numpy.h>
#include <pybind11/pybind11.h>
#include <pybind11/stl.h>

#include <deque>
#include <memory>
#include <string>
#include <vector>

#include <fmt/format.h>

#include "bpql/deep/agents/delayed_environment.hpp"
#include "bpql/deep/envs/env.hpp"
#include "bpql/deep/envs/mujoco_env.hpp"
#include "errors.hpp"

namespace py = pybind11;

namespace bpql::deep::python {
namespace {

using bpql::python::ThrowIfError;

/// A task seen through constant delays d_o and d_a (both 0: the task itself). After reset it
/// keeps the agent's augmented state s̄ = (y_{j-d}, c_{j-d}, ..., c_{j-1}): the latest
/// observation that arrived and the d actions chosen since, oldest first, in the task's own
/// action coordinates (the first d of them are the no-ops of Reset).
class DelayedTask {
 public:
  DelayedTask(const std::string& name, int observation_delay, int action_delay, double actuator_noise,
              const std::string& model, std::uint64_t noise_seed) {
    if (observation_delay < 0 || action_delay < 0)
      throw py::value_error(fmt::format("delays must be >= 0, got obs_delay={} action_delay={}", observation_delay,
                                        action_delay));
    if (observation_delay + action_delay > 10000)
      throw py::value_error(fmt::format("obs_delay + action_delay = {} is above 10000", observation_delay + action_delay));
    ThrowIfError(MakeEnvironment(name, model, actuator_noise, noise_seed, &env_));
    delayed_ = std::make_unique<DelayedEnvironment>(env_.get(), observation_delay, action_delay);
    observation_.resize(static_cast<std::size_t>(env_->observation_dim()));
  }

  Environment& env() { return *env_; }
  int delay() const { return delayed_->delay(); }
  int observation_delay() const { return delayed_->observation_delay(); }
  int action_delay() const { return delayed_->action_delay(); }
  double true_return() const { return delayed_->true_return(); }

  py::array_t<double> Reset(std::uint64_t seed) {
    const double* y0 = nullptr;
    {
      py::gil_scoped_release release;
      y0 = delayed_->Reset(seed);
    }
    std::copy(y0, y0 + observation_.size(), observation_.begin());
    pending_.clear();
    const std::vector<double> noop = env_->NoOpAction();
    for (int k = 0; k < delay(); ++k) pending_.push_back(noop);
    started_ = true;
    done_ = false;
    return Copy(observation_);
  }

  py::tuple Step(const py::array_t<double, py::array::c_style | py::array::forcecast>& action) {
    if (!started_) throw std::runtime_error("step() before reset()");
    if (done_) throw std::runtime_error("step() after the episode ended: call reset()");
    const int dim = env_->action_dim();
    std::vector<double> c(static_cast<std::size_t>(dim));
    if (env_->discrete()) {
      if (action.size() != 1) throw py::value_error("action: expected one integer action");
      const double a = action.data()[0];
      if (!(a >= 0 && a < env_->num_actions() && a == static_cast<double>(static_cast<long>(a))))
        throw py::value_error(fmt::format("action: {} is not one of 0..{}", a, env_->num_actions() - 1));
      c.assign(1, a);
    } else {
      if (action.size() != dim) throw py::value_error(fmt::format("action: expected {} values, got {}", dim, action.size()));
      for (int i = 0; i < dim; ++i) {
        c[i] = action.data()[i];
        if (!std::isfinite(c[i])) throw py::value_error(fmt::format("action[{}] is not finite", i));
      }
    }
    DelayedFeedback feedback;
    {
      py::gil_scoped_release release;
      feedback = delayed_->Step(c.data());
    }
    ThrowIfError(env_->Health());
    std::copy(feedback.observation, feedback.observation + observation_.size(), observation_.begin());
    if (delay() > 0) {
      pending_.pop_front();
      pending_.push_back(c);
    }
    done_ = feedback.done();
    return py::make_tuple(Copy(observation_), feedback.reward, feedback.terminated, feedback.truncated);
  }

  /// Overwrites a MuJoCo task's state as Gymnasium's set_state does (qpos, qvel) and returns
  /// its observation: the hook of the fidelity tests against Gymnasium's tasks. Without delays
  /// only (the state is the true one, not what a delayed agent has seen), after reset.
  py::array_t<double> SetMujocoState(const std::vector<double>& qpos, const std::vector<double>& qvel) {
    auto* mujoco = dynamic_cast<MujocoEnvironment*>(env_.get());
    if (mujoco == nullptr)
      throw py::value_error(fmt::format("set_mujoco_state: {} is not a MuJoCo task (or has actuator noise)",
                                        env_->name()));
    if (delay() != 0) throw py::value_error("set_mujoco_state: only without delays");
    if (!started_) throw std::runtime_error("set_mujoco_state before reset()");
    if (qpos.size() != static_cast<std::size_t>(mujoco->nq()) || qvel.size() != static_cast<std::size_t>(mujoco->nv()))
      throw py::value_error(fmt::format("set_mujoco_state: {} qpos and {} qvel values for a model with nq = {}, nv = {}",
                                        qpos.size(), qvel.size(), mujoco->nq(), mujoco->nv()));
    mujoco->SetState(qpos.data(), qvel.data());
    mujoco->Observe(observation_.data());
    return Copy(observation_);
  }

  /// s̄: the latest observation, then the d pending actions (oldest first).
  py::array_t<double> AugmentedState() const {
    if (!started_) throw std::runtime_error("augmented_state before reset()");
    const std::size_t width = pending_.empty() ? 0 : pending_.front().size();
    py::array_t<double> out(static_cast<py::ssize_t>(observation_.size() + pending_.size() * width));
    double* p = out.mutable_data();
    p = std::copy(observation_.begin(), observation_.end(), p);
    for (const auto& a : pending_) p = std::copy(a.begin(), a.end(), p);
    return out;
  }

 private:
  static py::array_t<double> Copy(const std::vector<double>& v) {
    py::array_t<double> out(static_cast<py::ssize_t>(v.size()));
    std::copy(v.begin(), v.end(), out.mutable_data());
    return out;
  }

  std::unique_ptr<Environment> env_;
  std::unique_ptr<DelayedEnvironment> delayed_;
  std::vector<double> observation_;
  std::deque<std::vector<double>> pending_;
  bool started_ = false, done_ = false;
};

}  // namespace

void BindDeep(py::module_& m) {
  m.def("_environment_names", &EnvironmentNames);
  py::class_<DelayedTask>(m, "_DelayedTask")
      .def(py::init<const std::string&, int, int, double, const std::string&, std::uint64_t>(), py::arg("name"),
           py::arg("obs_delay"), py::arg("action_delay"), py::arg("actuator_noise"), py::arg("model"),
           py::arg("noise_seed"))
      .def_property_readonly("name", [](DelayedTask& t) { return t.env().name(); })
      .def_property_readonly("observation_dim", [](DelayedTask& t) { return t.env().observation_dim(); })
      .def_property_readonly("action_dim", [](DelayedTask& t) { return t.env().action_dim(); })
      .def_property_readonly("discrete", [](DelayedTask& t) { return t.env().discrete(); })
      .def_property_readonly("num_actions", [](DelayedTask& t) { return t.env().num_actions(); })
      .def_property_readonly("action_low", [](DelayedTask& t) { return t.env().action_low(); })
      .def_property_readonly("action_high", [](DelayedTask& t) { return t.env().action_high(); })
      .def_property_readonly("noop_action", [](DelayedTask& t) { return t.env().NoOpAction(); })
      .def_property_readonly("max_episode_steps", [](DelayedTask& t) { return t.env().max_episode_steps(); })
      .def_property_readonly("delay", &DelayedTask::delay)
      .def_property_readonly("obs_delay", &DelayedTask::observation_delay)
      .def_property_readonly("action_delay", &DelayedTask::action_delay)
      .def_property_readonly("true_return", &DelayedTask::true_return)
      .def("reset", &DelayedTask::Reset, py::arg("seed"))
      .def("step", &DelayedTask::Step, py::arg("action"))
      .def("augmented_state", &DelayedTask::AugmentedState)
      .def("set_mujoco_state", &DelayedTask::SetMujocoState, py::arg("qpos"), py::arg("qvel"));
}

}  // namespace bpql::deep::python
