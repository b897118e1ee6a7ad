// Options shared by `bpql learn` and `bpql sweep`: the learner's and the simulator's knobs.
#pragma once

#include <boost/program_options.hpp>
#include <nlohmann/json.hpp>
#include <string>

#include "bpql/support/status.hpp"
#include "bpql/tabular/learn_experiment.hpp"

namespace bpql::cli {

/// The learner's and the simulator's settings (the library's LearnSettings).
using LearnArgs = LearnSettings;

/// Registers bpql::LearnSettingRows() (bpql/tabular/learn_settings.hpp), the help showing
/// `args`' values as the defaults.
void AddLearnOptions(boost::program_options::options_description& desc, const LearnArgs& args);

/// Reads them back into `args`, checks their ranges and finishes them (FinishLearnSettings).
[[nodiscard]] Status ApplyLearnOptions(const boost::program_options::variables_map& vm, LearnArgs* args);

}  // namespace bpql::cli
