// The files of a run folder written by `bpql train`: config.json (every setting of the run)
// and eval.csv (the evaluation curve). Readers validate fully and name the file and the
// offending entry; they are what `--resume`, `bpql plot` and the fuzz targets call.
#pragma once

#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "bpql/deep/training/trainer.hpp"
#include "bpql/support/status.hpp"

namespace bpql::deep {

/// The settings of `config` as config.json stores them: one key per row of the options table
/// (train_options.hpp) that has one; the run folder, threads, memory limit, overwrite and
/// progress are not stored.
nlohmann::json TrainConfigToJson(const TrainConfig& config);

/// Parses a config.json document into `config`; `source` names it in messages. Every key of
/// the table must be present with the right type (but "model" and "start_actions", which
/// older files lack: then their defaults); other fields of `config` are left as they are.
/// The result is checked with ValidateTrainConfig.
[[nodiscard]] Status ParseTrainConfig(const nlohmann::json& doc, const std::string& source, TrainConfig* config);

/// Reads and parses a config.json file (ReadRegularFile, then ParseTrainConfig).
[[nodiscard]] Status ReadTrainConfigFile(const std::string& path, TrainConfig* config);

/// Reads an eval.csv (header `step,mean,std,min,max`, then one finite row per evaluation with
/// increasing steps). A last line without its end of line is a row cut by a kill while it
/// was written: refused, with the line named. An empty curve is refused too.
[[nodiscard]] Status ReadEvalCsv(const std::string& path, std::vector<EvalPoint>* rows);

}  // namespace bpql::deep
