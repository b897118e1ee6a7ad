// The tabular learners for Python (part of bpql._bpql): bpql.learn runs the experiment of
// `bpql learn` (RunLearnExperiment) and hands back the bpql-learn/1 document and the learned
// tables as numpy arrays.
#include <pybind11/eigen.h>
#include <pybind11/numpy.h>
#include <pybind11/pybind11.h>
#include <pybind11/stl.h>

#include <memory>
#include <string>

#include <fmt/format.h>

#include "bpql/delay/policy.hpp"
#include "bpql/tabular/learn_experiment.hpp"
#include "bpql/verify/verify_request.hpp"
#include "bpql/tabular/learn_settings.hpp"
#include "errors.hpp"
#include "settings.hpp"

namespace py = pybind11;

namespace bpql::python {
namespace {

/// bpql.learn's arguments other than the MDP, the policy and the learner's settings (the
/// keywords of LearnSettingRows, read by ReadLearnKeywords), named as bpql learn's options.
struct LearnArguments {
  int delay = 2;  // observation delay (--delay)
  std::string algo = "bpql";
  std::uint64_t seed = 0;
  std::int64_t curve_points = 0;
};

/// The learner's and the simulator's settings from bpql.learn's keywords, read and checked by
/// the options table of `bpql learn` (bpql/tabular/learn_settings.hpp).
LearnSettings ReadLearnKeywords(const py::dict& keywords) {
  const auto rows = LearnSettingRows();
  LearnSettings settings;
  ApplyKeywords(rows, keywords, "learn", &settings);
  ThrowIfSettingError(rows, CheckOptionRanges(rows, settings));
  FinishLearnSettings(&settings);
  return settings;
}

/// The memory refusal of `bpql learn`, before any j-sized array (a policy) is made.
void CheckLearnSize(const FiniteMdp& mdp, int total_delay) {
  AugmentedSpace space;
  ThrowIfError(AugmentedSpace::Create(mdp.num_states, mdp.num_actions, total_delay, &space));
  ThrowIfError(EstimateVerifyMemory(mdp, space).Check(0));
}

py::dict Learn(const FiniteMdp& mdp, const LearnArguments& args, const py::dict& keywords, const py::object& policy) {
  const LearnSettings settings = ReadLearnKeywords(keywords);
  LearnExperimentOptions options;
  ThrowIfError(ParseLearnerKind(args.algo, &options.learner.kind));
  ThrowIfSettingError(LearnSettingRows(), BuildLearnOptions(settings, args.delay, mdp.num_actions, &options.learner,
                                                            &options.training.simulator));
  const int d = options.training.simulator.total_delay();
  CheckLearnSize(mdp, d);
  if (!policy.is_none()) {
    if (settings.auto_alpha) throw py::value_error("auto_alpha: not with a policy (evaluation keeps alpha fixed)");
    AugmentedSpace space;
    ThrowIfError(AugmentedSpace::Create(mdp.num_states, mdp.num_actions, d, &space));
    options.learner.evaluation_mode = true;
    options.learner.fixed_policy = policy.cast<RowMatrix>();
    ThrowIfError(ValidatePolicy(options.learner.fixed_policy, space, "policy"));
  }
  options.learner.seed = args.seed;
  options.training.simulator.seed = args.seed + 1;
  options.training.steps = settings.steps;
  options.alpha = settings.alpha;
  if (args.curve_points < 0) throw py::value_error(fmt::format("curve_points: {} is negative", args.curve_points));
  options.curve_points = args.curve_points;
  LearnExperimentResult result;
  Status status;
  {
    py::gil_scoped_release release;
    status = RunLearnExperiment(mdp, options, &result);
  }
  ThrowIfError(status);
  py::dict out;
  out["document"] = py::module_::import("json").attr("loads")(result.document.dump());
  out["policy"] = result.final_policy;
  out["curve_csv"] = result.curve_csv;
  if (const auto* b = dynamic_cast<const BpqlLearner*>(result.learner.get())) {
    out["beta_q"] = result.beta_q;
    out["visits"] = Eigen::MatrixXd(b->visits().cast<double>());
  }
  if (const auto* a = dynamic_cast<const AugmentedLearner*>(result.learner.get())) out["augmented_q"] = a->augmented_q();
  // ad-ql (`bpql learn --algo ad-ql --aux-delay n`): the learned Q_n, its visits and, in
  // evaluation mode, the exact sampled n-critic it is compared with.
  if (const auto* a = dynamic_cast<const AuxDelayLearner*>(result.learner.get())) {
    out["aux_q"] = result.aux_q;
    out["aux_visits"] = Eigen::MatrixXd(a->visits().cast<double>());
    if (options.learner.evaluation_mode) out["aux_sampled_q"] = result.aux_sampled.q;
  }
  return out;
}

}  // namespace

void BindLearn(py::module_& m) {
  py::class_<LearnArguments>(m, "_LearnArguments")
      .def(py::init<>())
      .def_readwrite("delay", &LearnArguments::delay)
      .def_readwrite("algo", &LearnArguments::algo)
      .def_readwrite("seed", &LearnArguments::seed)
      .def_readwrite("curve_points", &LearnArguments::curve_points);
  m.def("_learn_settings", [](const py::dict& keywords) {
    const LearnSettings settings = ReadLearnKeywords(keywords);
    return py::make_tuple(settings.action_delay, settings.auto_alpha);
  }, py::arg("keywords"), "Reads and checks bpql.learn's settings; (action_delay, auto_alpha).");
  m.def("_check_learn_size", &CheckLearnSize, py::arg("mdp"), py::arg("total_delay"));
  m.def("_learn", &Learn, py::arg("mdp"), py::arg("args"), py::arg("keywords"), py::arg("policy"));
}

}  // namespace bpql::python
