#include "bpql/tabular/learn_settings.hpp"

#include <cmath>

namespace bpql {

namespace {

using F = OptionForm;

const OptionRow<LearnSettings> kRows[] = {
    {.name = "action-delay", .field = OptionMember<&LearnSettings::action_delay>(),
     .help = "action delay d_a >= 0; the agent's total delay is d = --delay + --action-delay", .low = 0},
    {.name = "steps", .field = OptionMember<&LearnSettings::steps>(), .help = "simulator steps", .low = 1},
    {.name = "alpha", .form = F::kReal, .field = OptionMember<&LearnSettings::alpha>(),
     .help = "temperature alpha >= 0 (the start when --auto-alpha)", .low = 0},
    {.name = "auto-alpha", .form = F::kSwitch, .field = OptionMember<&LearnSettings::auto_alpha>(),
     .help = "tune alpha towards --target-entropy (SAC)"},
    {.name = "target-entropy", .form = F::kReal, .field = OptionMember<&LearnSettings::target_entropy>(),
     .help = "target entropy, finite and below log m (auto: 0.5 log m)", .value_name = "H", .nan_word = "auto"},
    {.name = "alpha-rate", .form = F::kReal, .field = OptionMember<&LearnSettings::alpha_rate>(),
     .help = "step of the log-alpha update", .low = 0, .low_open = true},
    {.name = "step-scale", .form = F::kReal, .field = OptionMember<&LearnSettings::step_scale>(),
     .help = "critic step size scale * (offset/(offset+N))^exponent, N the entry's update count", .low = 0, .high = 1,
     .low_open = true},
    {.name = "step-offset", .form = F::kReal, .field = OptionMember<&LearnSettings::step_offset>(), .help = "see --step-scale",
     .low = 0, .low_open = true},
    {.name = "step-exponent", .form = F::kReal, .field = OptionMember<&LearnSettings::step_exponent>(),
     .help = "see --step-scale (in (1/2, 1])", .low = 0.5, .high = 1, .low_open = true},
    {.name = "policy-rate", .form = F::kReal, .field = OptionMember<&LearnSettings::policy_rate>(),
     .help = "bpql: rate of the running mean of Q_beta(s_t, .) behind the policy (equation (25))", .low = 0, .high = 1,
     .low_open = true},
    {.name = "horizon", .field = OptionMember<&LearnSettings::horizon>(),
     .help = "episode length; 0: one continuing stream", .low = 0},
    {.name = "filler", .form = F::kText, .field = OptionMember<&LearnSettings::filler>(),
     .help = "actions before the first informed choice: uniform or an action index ('No-Op')"},
    {.name = "exploration", .form = F::kReal, .field = OptionMember<&LearnSettings::exploration>(),
     .help = "behaviour: act uniformly with this probability (the reported policy is the learned one)", .low = 0,
     .high = 1},
    {.name = "counted-model", .form = F::kSwitch, .field = OptionMember<&LearnSettings::counted_model>(),
     .help = "model-based: predict with transition counts, not the known model"},
    {.name = "aux-delay", .field = OptionMember<&LearnSettings::aux_delay>(),
     .help = "ad-ql: the auxiliary delay n in 0..d of the critic's input (x_{t-n}, a_{t-n..t-1}); 0 is bpql", .low = 0},
};

const OptionCodec kLearnerCodec = {
    .name = [](int value) { return std::string(LearnerKindName(static_cast<LearnerKind>(value))); },
    .parse = [](const std::string& text, int* value) {
      LearnerKind kind{};
      const Status s = ParseLearnerKind(text, &kind);
      *value = static_cast<int>(kind);
      return s;
    }};

const OptionEnumField<LearnRunSettings> kLearnerField = {
    .get = [](const LearnRunSettings& r) { return static_cast<int>(r.algo); },
    .set = [](LearnRunSettings& r, int value) { r.algo = static_cast<LearnerKind>(value); }};

const OptionRow<LearnRunSettings> kRunRows[] = {
    {.name = "delay", .field = OptionMember<&LearnRunSettings::delay>(), .help = "observation delay d >= 0", .low = 0},
    {.name = "algo", .form = F::kEnum, .field = kLearnerField, .help = "bpql, augmented, normal, model-based or ad-ql",
     .codec = &kLearnerCodec},
    {.name = "seed", .field = OptionMember<&LearnRunSettings::seed>(),
     .help = "seeds the run: the learner, the simulator (seed + 1) and a --garnet MDP"},
    {.name = "curve-points", .field = OptionMember<&LearnRunSettings::curve_points>(),
     .help = "rows of the learning curve (with --curve; Python: curve=True)", .low = 1},
};

}  // namespace

std::span<const OptionRow<LearnSettings>> LearnSettingRows() { return kRows; }

std::span<const OptionRow<LearnRunSettings>> LearnRunRows() { return kRunRows; }

void FinishLearnSettings(LearnSettings* settings) { settings->target_entropy_given = !std::isnan(settings->target_entropy); }

}  // namespace bpql
