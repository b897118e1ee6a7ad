// Options shared by `bpql learn` and `bpql sweep`: the learner's and the simulator's knobs.
#pragma once

#include <boost/program_options.hpp>
#include <nlohmann/json.hpp>
#include <string>

#include "bpql/tabular/tabular_learners.hpp"

namespace bpql::cli {

struct LearnArgs {
  int action_delay = 0;
  std::int64_t steps = 200000;
  double alpha = 0.05;
  bool auto_alpha = false;
  double target_entropy = std::numeric_limits<double>::quiet_NaN();
  bool target_entropy_given = false;  // a given NaN is refused, not read as "the default"
  double alpha_rate = 1e-3;
  double step_scale = 1.0, step_offset = 10.0, step_exponent = 0.85;
  double policy_rate = 0.05;
  std::int64_t horizon = 0;
  std::string filler = "uniform";
  bool counted_model = false;
  double exploration = 0.0;
};

/// Adds --action-delay, --steps, --alpha, --auto-alpha, --target-entropy, --alpha-rate,
/// --step-scale, --step-offset, --step-exponent, --policy-rate, --horizon, --filler,
/// --counted-model, --exploration (default `default_exploration`).
void AddLearnOptions(boost::program_options::options_description& desc, LearnArgs& args, double default_exploration);

/// Fills the learner's and simulator's options (not kind, seed, evaluation policy) and
/// checks the simulator ones; the learner's are checked by MakeLearner.
Status BuildLearnOptions(const LearnArgs& args, int observation_delay, int num_actions, LearnerOptions* learner,
                         SimulatorOptions* simulator);

/// A matrix as JSON rows, non-finite entries as null.
nlohmann::json MatrixToJson(const Eigen::MatrixXd& x);

}  // namespace bpql::cli
