// The tabular learners for Python (part of bpql._bpql): bpql.learn runs the experiment of
// `bpql learn` (RunLearnExperiment) and hands back the bpql-learn/1 document and the learned
// tables as numpy arrays.
#include <pybind11/eigen.h>
#include <pybind11/numpy.h>
#include <pybind11/pybind11.h>
#include <pybind11/stl.h>

#include <limits>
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

/// bpql.learn's keywords, read and checked by the options tables of `bpql learn`: the run's
/// (LearnRunRows: delay, algo, seed, curve_points) and the learner's and simulator's
/// (LearnSettingRows), each keyword given to the table that has it.
struct LearnKeywords {
  LearnRunSettings run;
  LearnSettings settings;
};

LearnKeywords ReadLearnKeywords(const py::dict& keywords) {
  const auto run_rows = LearnRunRows();
  const auto rows = LearnSettingRows();
  py::dict run_keywords, setting_keywords;
  for (const auto& [k, value] : keywords) {
    const std::string keyword = py::str(k).cast<std::string>();
    (FindKeyword(run_rows, keyword) != nullptr ? run_keywords : setting_keywords)[k] = value;
  }
  LearnKeywords out;
  ApplyKeywords(run_rows, run_keywords, "learn", &out.run);
  ThrowIfSettingError(run_rows, CheckOptionRanges(run_rows, out.run));
  ApplyKeywords(rows, setting_keywords, "learn", &out.settings);
  ThrowIfSettingError(rows, CheckOptionRanges(rows, out.settings));
  FinishLearnSettings(&out.settings);
  return out;
}

/// The memory refusal of `bpql learn`, before any j-sized array (a policy) is made.
void CheckLearnSize(const FiniteMdp& mdp, long long total_delay) {
  if (total_delay > std::numeric_limits<int>::max())
    throw py::value_error(fmt::format("delay: the total delay delay + action_delay = {} is too large", total_delay));
  AugmentedSpace space;
  ThrowIfError(AugmentedSpace::Create(mdp.num_states, mdp.num_actions, static_cast<int>(total_delay), &space));
  ThrowIfError(EstimateVerifyMemory(mdp, space).Check(0));
}

py::dict Learn(const FiniteMdp& mdp, const py::dict& keywords, bool curve, const py::object& policy) {
  const LearnKeywords read = ReadLearnKeywords(keywords);
  const LearnRunSettings& run = read.run;
  const LearnSettings& settings = read.settings;
  LearnExperimentOptions options;
  options.learner.kind = run.algo;
  ThrowIfSettingError(LearnSettingRows(), BuildLearnOptions(settings, run.delay, mdp.num_actions, &options.learner,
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
  options.learner.seed = run.seed;
  options.training.simulator.seed = run.seed + 1;
  options.training.steps = settings.steps;
  options.alpha = settings.alpha;
  options.curve_points = curve ? run.curve_points : 0;  // as bpql learn without --curve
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
  m.def("_learn_total_delay", [](const py::dict& keywords) {
    const LearnKeywords read = ReadLearnKeywords(keywords);
    return static_cast<long long>(read.run.delay) + read.settings.action_delay;
  }, py::arg("keywords"), "Reads and checks bpql.learn's keywords; the total delay d = delay + action_delay.");
  m.def("_check_learn_size", &CheckLearnSize, py::arg("mdp"), py::arg("total_delay"));
  m.def("_learn", &Learn, py::arg("mdp"), py::arg("keywords"), py::arg("curve"), py::arg("policy"));
}

}  // namespace bpql::python
