// The settings of a training run as one table (bpql/support/option_table.hpp): a row per
// setting, with its name on the command line and in config.json, the TrainConfig field it
// fills, how it is spelled, its help text and its range. `bpql train` registers its options by
// iterating the table, config.json is written and read by iterating it (run_files.hpp), the
// Python door's keywords are its rows, and ValidateTrainConfig checks each field against its
// row before the checks that involve several fields. docs/train-config.md says how to add a
// setting.
#pragma once

#include <span>
#include <string>

#include <nlohmann/json.hpp>

#include "bpql/deep/training/train_config.hpp"
#include "bpql/support/option_table.hpp"
#include "bpql/support/status.hpp"

namespace bpql::deep {

using bpql::OptionForm;
using bpql::OptionWord;
using bpql::kAutoThreadsWord;
template <typename T>
using OptionFieldOf = bpql::OptionFieldOf<TrainConfig, T>;
/// One setting. The default is the TrainConfig field's initial value (train_config.hpp).
using TrainOption = OptionRow<TrainConfig>;
using TrainAlias = OptionAlias;

/// The aliases, in the order of `bpql train --help`.
std::span<const TrainAlias> TrainAliases();

/// The table, in the order of `bpql train --help`.
std::span<const TrainOption> TrainOptions();

/// The row named `name` (as on the command line), or nullptr.
const TrainOption* FindTrainOption(const std::string& name);

/// Reads a row's field of a const configuration (the accessors never write).
template <typename T>
const T& OptionValue(OptionFieldOf<T> field, const TrainConfig& config) {
  return option_detail::Value(field, config);
}

using bpql::CheckOptionRange;
using bpql::OptionText;
using bpql::ParseOptionText;
using bpql::ReadOptionJson;

/// Writes `option`'s field of `config` into `doc` under the row's key (the learning rates
/// that follow --lr as its value). Precondition: the row has a key.
void WriteOptionJson(const TrainOption& option, const TrainConfig& config, nlohmann::json* doc);

/// Sets the rows `alias` stands for from its command-line text (bpql::ParseAliasText over
/// the table).
[[nodiscard]] Status ParseAliasText(const TrainAlias& alias, const std::string& text, TrainConfig* config);

}  // namespace bpql::deep
