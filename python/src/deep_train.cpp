// Training from Python (part of bpql._bpql): a Python object with Gymnasium's reset/step API as
// a task of the C++ trainer, the trainer's settings from keyword arguments, and a trained agent
// read back from its run folder. The trainer runs with the GIL released; a Python task takes
// the GIL for each of its calls (reset, step, and the copies a run makes), so other Python
// threads run while the networks learn.
//
// A Python task travels with its run as the run's own factory (TrainConfig::environment), so
// that the trainer builds it wherever it builds a built-in task (once to validate the settings,
// once to train, once per evaluation) and two calls at once on tasks of the same class never
// see each other's. An exception raised by the user's reset or
// step ends the episode, stops the run through the task's Health() and is raised again,
// unchanged (its type and traceback), when the trainer returns: KeyboardInterrupt included.
#include <pybind11/numpy.h>
#include <pybind11/pybind11.h>
#include <pybind11/stl.h>

#include <cmath>
#include <exception>
#include <functional>
#include <memory>
#include <mutex>
#include <string>
#include <type_traits>
#include <variant>
#include <vector>

#include <fmt/format.h>

#include "bpql/deep/envs/env.hpp"
#include "bpql/deep/training/run_files.hpp"
#include "bpql/deep/training/train_options.hpp"
#include "bpql/deep/training/trained_agent.hpp"
#include "bpql/deep/training/trainer.hpp"
#include "bpql/support/exit_status.hpp"
#include "bpql/support/file_io.hpp"
#include "errors.hpp"
#include "settings.hpp"

namespace py = pybind11;

namespace bpql::deep::python {
namespace {

using bpql::python::SettingText;
using bpql::python::ThrowIfError;

/// The spaces and time limit of a Python task, read by the Python layer (bpql._python_task_spec).
struct PythonTaskSpec {
  std::string name;
  int observation_dim = 0;
  std::vector<py::ssize_t> action_shape;  // the Box's shape; empty for a discrete task
  int action_dim = 1;
  bool discrete = false;
  int num_actions = 0;
  std::vector<double> low, high, noop;
  int max_episode_steps = 0;
};

/// The first exception a Python task raised during one run, to be raised again after it.
struct PythonFailure {
  std::mutex mutex;
  std::exception_ptr exception;
  void Record(std::exception_ptr e) {
    std::lock_guard<std::mutex> lock(mutex);
    if (!exception) exception = std::move(e);
  }
  /// Raises the recorded exception again (once), if there is one.
  void RaiseAgain() {
    std::exception_ptr e;
    {
      std::lock_guard<std::mutex> lock(mutex);
      e = exception;
      exception = nullptr;
    }
    if (e) std::rethrow_exception(e);
  }
};

/// A Python object with reset(seed=...) -> (obs, info) and step(action) -> (obs, reward,
/// terminated, truncated, info) as an Environment. Observations are flattened to
/// observation_dim doubles; episodes are truncated at the spec's time limit (as Gymnasium's
/// TimeLimit does) unless the task ends them earlier.
class PythonEnvironment final : public Environment {
 public:
  PythonEnvironment(py::object task, std::shared_ptr<const PythonTaskSpec> spec, std::shared_ptr<PythonFailure> failure)
      : task_(std::move(task)), spec_(std::move(spec)), failure_(std::move(failure)) {}
  ~PythonEnvironment() override {
    if (!Py_IsInitialized()) {  // destroyed after the interpreter's end: nothing left to release
      task_.release();
      return;
    }
    py::gil_scoped_acquire gil;
    try {
      if (py::hasattr(task_, "close")) task_.attr("close")();
    } catch (py::error_already_set&) {
      // A copy's close() failing changes nothing of the run.
    }
    task_ = py::object();
  }

  std::string name() const override { return spec_->name; }
  int observation_dim() const override { return spec_->observation_dim; }
  int action_dim() const override { return spec_->action_dim; }
  bool discrete() const override { return spec_->discrete; }
  int num_actions() const override { return spec_->num_actions; }
  const std::vector<double>& action_low() const override { return spec_->low; }
  const std::vector<double>& action_high() const override { return spec_->high; }
  std::vector<double> NoOpAction() const override { return spec_->noop; }
  int max_episode_steps() const override { return spec_->max_episode_steps; }

  void Reset(std::uint64_t seed, double* obs) override {
    steps_ = 0;
    std::fill(obs, obs + spec_->observation_dim, 0.0);
    if (!problem_.empty()) return;
    py::gil_scoped_acquire gil;
    try {
      py::object out = task_.attr("reset")(py::arg("seed") = py::int_(seed));
      if (!py::isinstance<py::tuple>(out) || py::len(out) != 2) {
        Fail("reset() must return (observation, info)");
        return;
      }
      ReadObservation(py::reinterpret_borrow<py::tuple>(out)[0], "reset()", obs);
    } catch (py::error_already_set& e) {
      Raised(e, "reset()");
    }
  }

  StepResult Step(const double* action, double* obs) override {
    if (!problem_.empty()) return {0.0, true, false};  // a failed task ends every episode at once
    ++steps_;
    py::gil_scoped_acquire gil;
    try {
      py::object a;
      if (spec_->discrete) {
        a = py::int_(static_cast<long>(action[0]));
      } else {
        py::array_t<double> box(spec_->action_shape);
        std::copy(action, action + spec_->action_dim, box.mutable_data());
        a = std::move(box);
      }
      py::object out = task_.attr("step")(a);
      if (!py::isinstance<py::tuple>(out) || py::len(out) != 5) {
        Fail(fmt::format("step() returned {}; Gymnasium's API returns (observation, reward, terminated, truncated, info)",
                         py::isinstance<py::tuple>(out) ? fmt::format("{} values", py::len(out)) : std::string("no tuple")));
        return {0.0, true, false};
      }
      py::tuple t = py::reinterpret_borrow<py::tuple>(out);
      if (!ReadObservation(t[0], "step()", obs)) return {0.0, true, false};
      StepResult r;
      r.reward = t[1].cast<double>();
      if (!std::isfinite(r.reward)) {
        Fail(fmt::format("step() returned the reward {} at episode step {}", r.reward, steps_), true);
        return {0.0, true, false};
      }
      r.terminated = py::bool_(t[2]);
      r.truncated = py::bool_(t[3]) || steps_ >= spec_->max_episode_steps;
      return r;
    } catch (py::error_already_set& e) {
      Raised(e, "step()");
    } catch (py::cast_error& e) {
      Fail(fmt::format("step() returned a value that is not a number: {}", e.what()));
    }
    return {0.0, true, false};
  }

  Status Health() const override {
    if (problem_.empty()) return Status::Ok();
    const std::string message = fmt::format("Python environment '{}': {}", spec_->name, problem_);
    return non_finite_ ? Status::NonFinite(message) : Status::InvalidArgument(message);
  }

 private:
  // Copies a returned observation into obs; false (and the task failed) when it is not
  // observation_dim finite numbers.
  bool ReadObservation(const py::handle& value, const char* where, double* obs) {
    auto array = py::array_t<double, py::array::c_style | py::array::forcecast>::ensure(value);
    if (!array) {
      PyErr_Clear();
      Fail(fmt::format("{} returned an observation that is not an array of numbers", where));
      return false;
    }
    if (array.size() != spec_->observation_dim) {
      Fail(fmt::format("{} returned an observation of {} values; its observation space has {}", where, array.size(),
                       spec_->observation_dim));
      return false;
    }
    const double* p = array.data();
    for (int i = 0; i < spec_->observation_dim; ++i) {
      if (!std::isfinite(p[i])) {
        Fail(fmt::format("{} returned observation entry {} = {} at episode step {}", where, i, p[i], steps_), true);
        return false;
      }
      obs[i] = p[i];
    }
    return true;
  }
  void Fail(std::string problem, bool non_finite = false) {
    problem_ = std::move(problem);
    non_finite_ = non_finite;
  }
  void Raised(py::error_already_set& e, const char* where) {
    Fail(fmt::format("{} raised {}", where, e.what()));
    failure_->Record(std::current_exception());
  }

  py::object task_;
  std::shared_ptr<const PythonTaskSpec> spec_;
  std::shared_ptr<PythonFailure> failure_;
  std::string problem_;
  bool non_finite_ = false;
  int steps_ = 0;
};

/// A Python task for one call of train or resume, or one loaded agent: the factory that makes
/// fresh copies of it, given to that run alone (TrainConfig::environment), never registered by
/// name for the process, so that concurrent calls on tasks of the same class each get theirs.
class PythonTask {
 public:
  PythonTask(py::object factory, const PythonTaskSpec& spec)
      : spec_(std::make_shared<PythonTaskSpec>(spec)), failure_(std::make_shared<PythonFailure>()) {
    // Copies of the run's configuration may drop the factory on a thread without the GIL: the
    // Python callable is released with the GIL taken.
    std::shared_ptr<py::object> callable(new py::object(std::move(factory)), [](py::object* o) {
      if (!Py_IsInitialized()) {  // a static destructor after the interpreter's end
        o->release();
        delete o;
        return;
      }
      py::gil_scoped_acquire gil;
      delete o;
    });
    auto spec_ptr = spec_;
    auto failure = failure_;
    factory_ = [callable, spec_ptr, failure](std::unique_ptr<Environment>* env) {
      py::gil_scoped_acquire gil;
      try {
        py::object task = (*callable)();
        *env = std::make_unique<PythonEnvironment>(std::move(task), spec_ptr, failure);
        return Status::Ok();
      } catch (py::error_already_set& e) {
        failure->Record(std::current_exception());
        return Status::InvalidArgument(fmt::format("Python environment '{}': making a copy raised {}", spec_ptr->name, e.what()));
      }
    };
  }
  ~PythonTask() {
    // The factory holds the Python callable: released with the GIL held (the caller holds it).
    factory_ = nullptr;
  }

  const EnvironmentFactory& factory() const { return factory_; }

  /// Raises again the first exception the task raised, if any.
  void RaiseIfFailed() { failure_->RaiseAgain(); }

 private:
  std::shared_ptr<PythonTaskSpec> spec_;
  std::shared_ptr<PythonFailure> failure_;
  EnvironmentFactory factory_;
};

/// Ctrl-C for a run on any task: the trainer asks before each step (TrainConfig::interrupted),
/// and every 32nd time this takes the GIL and lets Python look at its signals. A
/// KeyboardInterrupt (or whatever a signal handler raised) is kept, stops the run at that
/// step, and is raised again when the trainer returns (a Python task's own step sees a Ctrl-C
/// itself; a built-in task's run had nothing to see it with).
class InterruptCheck {
 public:
  std::function<bool()> hook() {
    auto failure = failure_;
    auto calls = std::make_shared<long>(0);
    return [failure, calls]() {
      if (++*calls % 32 != 0) return false;
      py::gil_scoped_acquire gil;
      if (PyErr_CheckSignals() == 0) return false;
      failure->Record(std::make_exception_ptr(py::error_already_set()));
      return true;
    };
  }
  /// Raises the interruption again, if there was one.
  void RaiseIfInterrupted() { failure_->RaiseAgain(); }

 private:
  std::shared_ptr<PythonFailure> failure_ = std::make_shared<PythonFailure>();
};

/// Sets the settings `settings` (bpql train's option names, and the aliases RL users know,
/// with "_" for "-") in `config` through the options table, as the command line does; the
/// values are checked afterwards by ValidateTrainConfig, as the CLI's are.
void ApplySettings(const py::dict& settings, TrainConfig* config) {
  // An alias and what it stands for, both given, are refused as on the command line
  // ("total_timesteps and steps set the same setting"): neither may silently win.
  std::vector<std::pair<std::string, std::string>> set;  // (row, keyword that set it)
  for (const auto& [k, value] : settings) {
    std::string name = py::str(k).cast<std::string>();
    std::replace(name.begin(), name.end(), '_', '-');
    std::vector<std::string> rows{name};
    for (const TrainAlias& a : TrainAliases())
      if (name == a.name) {
        rows.clear();
        for (const char* target : a.options)
          if (target != nullptr) rows.emplace_back(target);
      }
    for (const std::string& row : rows) {
      for (const auto& [other_row, other_key] : set)
        if (other_row == row)
          throw py::value_error(fmt::format("{} and {} set the same setting: give one of them", other_key,
                                            py::str(k).cast<std::string>()));
      set.emplace_back(row, py::str(k).cast<std::string>());
    }
  }
  for (const auto& [k, value] : settings) {
    const std::string key = py::str(k).cast<std::string>();
    std::string name = key;
    std::replace(name.begin(), name.end(), '_', '-');
    const TrainOption* option = FindTrainOption(name);
    const TrainAlias* alias = nullptr;
    for (const TrainAlias& a : TrainAliases())
      if (name == a.name) alias = &a;
    if ((option == nullptr && alias == nullptr) || name == "env" || name == "out") {
      std::string known;
      for (const TrainOption& o : TrainOptions()) {
        std::string n = o.name;
        if (n == "env" || n == "out" || n == "quiet") continue;
        std::replace(n.begin(), n.end(), '-', '_');
        known += (known.empty() ? "" : ", ") + n;
      }
      throw py::type_error(fmt::format("unknown setting '{}' (the settings are bpql train's options: {})", key, known));
    }
    if (value.is_none()) continue;  // a keyword left at None: the option's default
    if (alias != nullptr) {
      const TrainOption* target = FindTrainOption(alias->options[0]);
      ThrowIfError(ParseAliasText(*alias, SettingText(key, target->form, value), config));
      continue;
    }
    ThrowIfError(ParseOptionText(*option, SettingText(key, option->form, value), config));
  }
}

py::dict EvalPointDict(const EvalPoint& p) {
  py::dict d;
  d["step"] = p.step;
  d["mean"] = p.mean;
  d["std"] = p.std;
  d["min"] = p.min;
  d["max"] = p.max;
  return d;
}

py::dict ResultDict(const TrainResult& r) {
  py::array_t<double> evals({static_cast<py::ssize_t>(r.evals.size()), py::ssize_t{5}});
  auto e = evals.mutable_unchecked<2>();
  for (std::size_t i = 0; i < r.evals.size(); ++i) {
    const EvalPoint& p = r.evals[i];
    const double row[5] = {static_cast<double>(p.step), p.mean, p.std, p.min, p.max};
    for (int k = 0; k < 5; ++k) e(static_cast<py::ssize_t>(i), k) = row[k];
  }
  py::dict d;
  d["evals"] = evals;
  d["updates"] = r.updates;
  d["seconds"] = r.seconds;
  d["steps_per_second"] = r.steps_per_second;
  d["repairs"] = r.repairs;
  return d;
}

std::unique_ptr<PythonTask> MaybePythonTask(const py::object& factory, const py::object& spec) {
  if (factory.is_none()) return nullptr;
  return std::make_unique<PythonTask>(factory, spec.cast<PythonTaskSpec>());
}

/// bpql.train's core: `factory` (None for a built-in task) makes a fresh Python task.
py::dict TrainPython(const std::string& env, const py::object& factory, const py::object& spec, const std::string& run_dir,
                     const py::dict& settings) {
  TrainConfig config;
  ThrowIfError(ParseOptionText(*FindTrainOption("env"), env, &config));  // Gymnasium ids, any case
  config.run_dir = run_dir;
  config.progress = false;
  ApplySettings(settings, &config);
  auto task = MaybePythonTask(factory, spec);
  if (task) config.environment = task->factory();
  InterruptCheck interrupt;
  config.interrupted = interrupt.hook();
  TrainResult result;
  Status status;
  {
    py::gil_scoped_release release;
    status = ValidateTrainConfig(config);
    if (status.ok()) status = Train(config, &result);
  }
  if (task) task->RaiseIfFailed();
  interrupt.RaiseIfInterrupted();
  ThrowIfError(status);
  return ResultDict(result);
}

/// bpql.resume's run and the hand-off's: ResumeTraining's status, after raising again the
/// exception the Python task raised or the Ctrl-C that stopped it.
Status ResumeWithPythonTask(const std::string& run_dir, const py::object& factory, const py::object& spec, long steps,
                            int threads, bool progress, std::uint64_t memory_limit, TrainResult* result) {
  auto task = MaybePythonTask(factory, spec);
  ResumeOptions options;
  if (task) options.environment = task->factory();
  InterruptCheck interrupt;
  options.interrupted = interrupt.hook();
  options.steps = steps;
  options.threads = threads;
  options.progress = progress;
  options.memory_limit_bytes = memory_limit;
  Status status;
  {
    py::gil_scoped_release release;
    status = ResumeTraining(run_dir, options, result);
  }
  if (task) task->RaiseIfFailed();
  interrupt.RaiseIfInterrupted();
  return status;
}

/// bpql.resume's core.
py::dict ResumePython(const std::string& run_dir, const py::object& factory, const py::object& spec, long steps,
                      int threads, bool progress, std::uint64_t memory_limit) {
  TrainResult result;
  ThrowIfError(ResumeWithPythonTask(run_dir, factory, spec, steps, threads, progress, memory_limit, &result));
  return ResultDict(result);
}

/// `bpql train --resume`'s work for a run the command line handed over
/// (python/bpql/_command_line.py): (exit status, the command's closing line or its one-line
/// error). A Ctrl-C is raised as KeyboardInterrupt.
py::tuple ResumeForCommandLine(const std::string& run_dir, const py::object& factory, const py::object& spec, long steps,
                               int threads, bool progress, std::uint64_t memory_limit) {
  TrainResult result;
  const Status status = ResumeWithPythonTask(run_dir, factory, spec, steps, threads, progress, memory_limit, &result);
  if (!status.ok()) return py::make_tuple(CommandExitStatus(status), "--resume: " + status.message());
  const EvalPoint& last = result.evals.back();
  return py::make_tuple(0, fmt::format("resumed {}: final eval {:.1f} +- {:.1f} at step {}; {:.1f} s ({:.0f} steps/s, {} "
                                       "updates in total)",
                                       PrintableText(run_dir), last.mean, last.std, last.step, result.seconds,
                                       result.steps_per_second, result.updates));
}

/// A trained agent for Python: its Python task (if any) lives as long as it.
class PythonAgent {
 public:
  PythonAgent(const std::string& run_dir, const py::object& factory, const py::object& spec, int threads,
              const std::string& checkpoint)
      : task_(MaybePythonTask(factory, spec)) {
    CheckpointChoice choice;
    ThrowIfError(ParseCheckpointChoice(checkpoint, &choice));
    Status s;
    {
      py::gil_scoped_release release;
      s = TrainedAgent::Load(run_dir, threads, task_ ? task_->factory() : EnvironmentFactory(), choice, &agent_);
    }
    if (task_) task_->RaiseIfFailed();
    ThrowIfError(s);
    action_.resize(static_cast<std::size_t>(agent_->action_dim()));
  }

  TrainedAgent& agent() { return *agent_; }

  /// One augmented state (augmented_dim values): its action (an int for a discrete task); a
  /// batch (n, augmented_dim): the actions (n, action_dim), or (n,) indices, row by row in
  /// C++ (sampled rows draw from the one sampler in row order).
  py::object Act(const py::array_t<double, py::array::c_style | py::array::forcecast>& augmented, bool deterministic,
                 std::uint64_t seed, bool seeded) {
    const py::ssize_t width = agent_->augmented_dim();
    const bool batch = augmented.ndim() == 2 && augmented.shape(1) == width && augmented.shape(0) > 0;
    if (!batch && (augmented.ndim() != 1 || augmented.size() != width))
      throw py::value_error(fmt::format("augmented_state: expected {} values (observation {} + delay {} x action {}) "
                                        "or a batch (n, {}), got an array of shape {}",
                                        width, agent_->observation_dim(), agent_->delay(), agent_->action_dim(), width,
                                        ShapeText(augmented)));
    if (seeded) rng_ = Rng(seed);
    const int action_dim = static_cast<int>(action_.size());
    if (!batch) {
      ThrowIfError(agent_->Act(augmented.data(), deterministic, rng_, action_.data()));
      if (agent_->discrete()) return py::int_(static_cast<long>(action_[0]));
      py::array_t<double> out(static_cast<py::ssize_t>(action_dim));
      std::copy(action_.begin(), action_.end(), out.mutable_data());
      return out;
    }
    const py::ssize_t rows = augmented.shape(0);
    if (agent_->discrete()) {
      py::array_t<long> out(rows);
      for (py::ssize_t i = 0; i < rows; ++i) {
        ThrowIfError(agent_->Act(augmented.data(i, 0), deterministic, rng_, action_.data()));
        out.mutable_at(i) = static_cast<long>(action_[0]);
      }
      return out;
    }
    py::array_t<double> out({rows, static_cast<py::ssize_t>(action_dim)});
    for (py::ssize_t i = 0; i < rows; ++i)
      ThrowIfError(agent_->Act(augmented.data(i, 0), deterministic, rng_, out.mutable_data(i, 0)));
    return out;
  }

  py::dict Evaluate(int episodes) {
    EvalPoint p;
    Status s;
    {
      py::gil_scoped_release release;
      s = agent_->Evaluate(episodes, &p);
    }
    if (task_) task_->RaiseIfFailed();
    ThrowIfError(s);
    return EvalPointDict(p);
  }

  /// `bpql eval`'s work for a run the command line handed over (python/bpql/_command_line.py):
  /// (exit status, the report line or the one-line error), the file written as the CLI does.
  py::tuple EvaluateForCommandLine(int episodes) {
    CheckpointEvaluation r;
    Status s;
    {
      py::gil_scoped_release release;
      s = EvaluateCheckpointToFile(*agent_, episodes, &r);
    }
    if (task_) task_->RaiseIfFailed();
    return py::make_tuple(CommandExitStatus(s), s.ok() ? CheckpointEvaluationReport(*agent_, r) : s.message());
  }

  py::object Config() const { return py::module_::import("json").attr("loads")(TrainConfigToJson(agent_->config()).dump()); }

 private:
  static std::string ShapeText(const py::array& a) {
    std::string s = "(";
    for (py::ssize_t i = 0; i < a.ndim(); ++i) s += (i ? ", " : "") + std::to_string(a.shape(i));
    return s + (a.ndim() == 1 ? ",)" : ")");
  }
  std::unique_ptr<PythonTask> task_;  // outlives agent_ (declared first)
  std::unique_ptr<TrainedAgent> agent_;
  std::vector<double> action_;
  Rng rng_{0};
};

}  // namespace

void BindTraining(py::module_& m) {
  py::class_<PythonTaskSpec>(m, "_PythonTaskSpec")
      .def(py::init<>())
      .def_readwrite("name", &PythonTaskSpec::name)
      .def_readwrite("observation_dim", &PythonTaskSpec::observation_dim)
      .def_readwrite("action_shape", &PythonTaskSpec::action_shape)
      .def_readwrite("action_dim", &PythonTaskSpec::action_dim)
      .def_readwrite("discrete", &PythonTaskSpec::discrete)
      .def_readwrite("num_actions", &PythonTaskSpec::num_actions)
      .def_readwrite("low", &PythonTaskSpec::low)
      .def_readwrite("high", &PythonTaskSpec::high)
      .def_readwrite("noop", &PythonTaskSpec::noop)
      .def_readwrite("max_episode_steps", &PythonTaskSpec::max_episode_steps);
  m.def("_train", &TrainPython, py::arg("env"), py::arg("factory"), py::arg("spec"), py::arg("run_dir"),
        py::arg("settings"));
  m.def("_resume", &ResumePython, py::arg("run_dir"), py::arg("factory"), py::arg("spec"), py::arg("steps"),
        py::arg("threads"), py::arg("progress"), py::arg("memory_limit"));
  m.def("_resume_for_command_line", &ResumeForCommandLine, py::arg("run_dir"), py::arg("factory"), py::arg("spec"),
        py::arg("steps"), py::arg("threads"), py::arg("progress"), py::arg("memory_limit"));
  py::class_<PythonAgent>(m, "_Agent")
      .def(py::init<const std::string&, const py::object&, const py::object&, int, const std::string&>(),
           py::arg("run_dir"), py::arg("factory"), py::arg("spec"), py::arg("threads"), py::arg("checkpoint"))
      .def("act", &PythonAgent::Act, py::arg("augmented_state"), py::arg("deterministic"), py::arg("seed"),
           py::arg("seeded"))
      .def("evaluate", &PythonAgent::Evaluate, py::arg("episodes"))
      .def("_evaluate_for_command_line", &PythonAgent::EvaluateForCommandLine, py::arg("episodes"))
      .def("config", &PythonAgent::Config)
      .def("evaluation_seed", [](PythonAgent& a, long e) { return a.agent().evaluation_seed(e); }, py::arg("episode"))
      .def_property_readonly("checkpoint_step", [](PythonAgent& a) { return a.agent().checkpoint_step(); })
      .def_property_readonly("observation_dim", [](PythonAgent& a) { return a.agent().observation_dim(); })
      .def_property_readonly("action_dim", [](PythonAgent& a) { return a.agent().action_dim(); })
      .def_property_readonly("delay", [](PythonAgent& a) { return a.agent().delay(); })
      .def_property_readonly("augmented_dim", [](PythonAgent& a) { return a.agent().augmented_dim(); })
      .def_property_readonly("discrete", [](PythonAgent& a) { return a.agent().discrete(); })
      .def_property_readonly("algorithm",
                             [](PythonAgent& a) { return AlgorithmName(a.agent().config().agent.algorithm); });
}

}  // namespace bpql::deep::python
