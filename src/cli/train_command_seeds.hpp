// bpql train --seeds: an experiment over seeds (bpql/deep/training/multi_seed.hpp) from the
// train command's options; train_command.cpp registers the options and dispatches here.
#pragma once

#include <string>

#include <boost/program_options.hpp>

#include "bpql/deep/training/trainer.hpp"
#include "bpql/support/status.hpp"

namespace bpql::cli {

/// Adds --resume, --seeds and --jobs to the train command's options.
void AddSeedsOptions(boost::program_options::options_description* desc);

/// True when the command line asks for an experiment: --seeds or --jobs given, or --resume
/// naming an experiment folder (one with a seeds.json).
bool UsesSeeds(const boost::program_options::variables_map& vm);

/// Runs (or, with --resume, finishes) the experiment with the settings parsed into `config`;
/// prints a line per seed on stderr (unless --quiet) and the summary on stdout. Refused
/// (InvalidArgument): --jobs without --seeds or --resume of an experiment, --seed with
/// --seeds, a bad seed list, --jobs < 1, and, with --resume, settings (the seed list
/// included) that differ from the experiment's seeds.json.
[[nodiscard]] Status TrainSeedsCommand(const boost::program_options::variables_map& vm, deep::TrainConfig* config);

/// Refuses the settings given with --resume that differ from those of `stored` (read from
/// `config_path`, the run's config.json or an experiment's seeds.json), and an --out that is
/// not `dir` (train_command.cpp).
[[nodiscard]] Status CheckResumeSettings(const boost::program_options::variables_map& vm, const deep::TrainConfig& given,
                                         const std::string& dir, const std::string& config_path,
                                         const deep::TrainConfig& stored);

}  // namespace bpql::cli
