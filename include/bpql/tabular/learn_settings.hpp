// The settings of `bpql learn`, `bpql sweep` and bpql.learn that tune the learner and the
// simulator, as one options table (bpql/support/option_table.hpp) over LearnSettings
// (learn_experiment.hpp): one name, default, range and message in every door.
#pragma once

#include <span>

#include "bpql/support/option_table.hpp"
#include "bpql/tabular/learn_experiment.hpp"

namespace bpql {

/// --action-delay, --steps, --alpha, --auto-alpha, --target-entropy, --alpha-rate,
/// --step-scale, --step-offset, --step-exponent, --policy-rate, --horizon, --filler,
/// --exploration, --counted-model, --aux-delay, in the order of the commands' help. The
/// defaults are LearnSettings' (sweep explores by default: it sets --exploration before it
/// registers the rows). --target-entropy's NaN is its "auto" (0.5 log m).
std::span<const OptionRow<LearnSettings>> LearnSettingRows();

/// After the rows are read: target_entropy_given from the value (a number, not "auto").
void FinishLearnSettings(LearnSettings* settings);

/// The settings of one `bpql learn` run (and one bpql.learn call) that are not the learner's
/// tuning: the observation delay, the learner, its seed and the rows of the learning curve.
struct LearnRunSettings {
  int delay = 2;                          // --delay: the observation delay
  LearnerKind algo = LearnerKind::kBpql;  // --algo
  std::uint64_t seed = 0;                 // --seed: the learner's; the simulator's is seed + 1
  std::int64_t curve_points = 100;        // --curve-points: rows of the curve, when one is asked for
};

/// --delay, --algo, --seed, --curve-points, in the order of `bpql learn --help`; the defaults
/// are LearnRunSettings'. --algo's words are LearnerKindName's.
std::span<const OptionRow<LearnRunSettings>> LearnRunRows();

}  // namespace bpql
