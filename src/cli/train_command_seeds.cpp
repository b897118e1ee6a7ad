// bpql train --seeds LIST --out DIR [--jobs N], and --resume DIR of such an experiment.
#include "train_command_seeds.hpp"

#include "option_rows.hpp"

#include <algorithm>
#include <cstdio>
#include <filesystem>

#include <fmt/format.h>

#include "bpql/deep/training/multi_seed.hpp"
#include "bpql/support/file_io.hpp"
#include "bpql/support/parallel.hpp"

namespace bpql::cli {

namespace po = boost::program_options;

namespace {

std::string Interval(const deep::SeedStatistic& s) {
  if (s.n < 2) return fmt::format("{:.1f} (one seed: no interval)", s.mean);
  return fmt::format("{:.1f}, std {:.1f}, 95% CI [{:.1f}, {:.1f}]", s.mean, s.std, s.ci_low, s.ci_high);
}

}  // namespace

namespace {

// --resume, --seeds and --jobs: which runs the command makes, beside the table of a run's settings.
struct RunsArgs {
  std::string resume, seeds;
  int jobs = 0;
};

const OptionRow<RunsArgs> kRunsRows[] = {
    {.name = "resume", .form = OptionForm::kText, .field = OptionMember<&RunsArgs::resume>(),
     .help = "continue the run in this folder exactly, up to --steps in total (its other options come from its "
             "config.json)",
     .show_default = false},
    {.name = "seeds", .form = OptionForm::kText, .field = OptionMember<&RunsArgs::seeds>(),
     .help = "an experiment: one run per seed of LIST (e.g. 0,1,2,3,4) in OUT/seed-S, each the run --seed S --out "
             "OUT/seed-S would write, --jobs at a time; then OUT/seeds.json, OUT/summary.csv (final evaluation and "
             "mean of the last three, a row per seed), OUT/summary_statistics.csv (mean, std and 95% confidence "
             "interval over seeds) and OUT/summary.json (both). --resume OUT finishes it",
     .show_default = false, .value_name = "LIST"},
    {.name = "jobs", .field = OptionMember<&RunsArgs::jobs>(),
     .help = "with --seeds: runs at once, one thread each (default: the CPUs this process may use; 1 with --threads 2)",
     .show_default = false, .value_name = "N"},
};

}  // namespace

void AddSeedsOptions(po::options_description* desc) {
  AddOptionRows(std::span<const OptionRow<RunsArgs>>(kRunsRows), RunsArgs{}, desc);
}

bool UsesSeeds(const po::variables_map& vm) {
  return vm.count("seeds") > 0 || vm.count("jobs") > 0 ||
         (vm.count("resume") > 0 && deep::IsExperimentFolder(vm["resume"].as<std::string>()));
}

Status TrainSeedsCommand(const po::variables_map& vm, deep::TrainConfig* config) {
  const bool resume = vm.count("resume") > 0;
  if (!resume && vm.count("seeds") == 0)
    return Status::InvalidArgument("--jobs needs --seeds (or --resume of an experiment folder); one run uses --threads");
  if (Given(vm, "seed")) return Status::InvalidArgument("--seed and --seeds exclude each other (an experiment's seeds are --seeds)");
  deep::MultiSeedOptions options;
  const bool auto_threads = vm["threads"].as<std::string>() == "auto";
  if (vm.count("jobs")) {
    RunsArgs runs;
    BPQL_RETURN_IF_ERROR(ApplyOptionRows(std::span<const OptionRow<RunsArgs>>(kRunsRows), vm, &runs));
    if (runs.jobs < 1) return Status::InvalidArgument(fmt::format("--jobs: {} is not >= 1", runs.jobs));
    options.jobs = runs.jobs;
  } else {
    // One thread per run on every CPU; a run given two threads explicitly runs alone.
    options.jobs = config->agent.threads > 1 && !auto_threads ? 1 : AvailableCpus();
  }
  if (auto_threads && options.jobs > 1) config->agent.threads = 1;  // auto: the CPUs go to the runs
  if (config->progress) {
    options.report = [](const std::string& line) { std::fprintf(stderr, "%s\n", PrintableText(line).c_str()); };
    options.progress = true;
  }
  std::vector<std::uint64_t> given_seeds;
  if (vm.count("seeds")) BPQL_RETURN_IF_ERROR(deep::ParseSeedList(vm["seeds"].as<std::string>(), "--seeds", &given_seeds));
  std::vector<deep::SeedOutcome> outcomes;
  std::string dir;
  if (resume) {
    dir = vm["resume"].as<std::string>();
    const std::string path = (std::filesystem::path(dir) / "seeds.json").string();
    deep::TrainConfig stored;
    std::vector<std::uint64_t> seeds;
    Status s = deep::ReadExperiment(dir, &stored, &seeds);
    if (s.ok() && vm.count("seeds") && given_seeds != seeds)
      s = Status::InvalidArgument(fmt::format("--seeds {} differs from the experiment's seeds ({}); a resumed experiment "
                                              "keeps its seeds", PrintableText(vm["seeds"].as<std::string>()), PrintableText(path)));
    if (s.ok()) s = CheckResumeSettings(vm, *config, dir, path, stored);
    deep::ResumeOptions r;
    r.steps = vm["steps"].defaulted() ? 0 : config->steps;
    r.progress = config->progress;
    r.threads = config->agent.threads;
    r.memory_limit_bytes = config->memory_limit_bytes;
    r.command_line = config->command_line;
    if (s.ok()) s = deep::ResumeSeeds(dir, r, options, &outcomes);
    if (!s.ok()) return Status(s.code(), "--resume: " + s.message());
  } else {
    dir = config->run_dir;
    BPQL_RETURN_IF_ERROR(deep::TrainSeeds(*config, given_seeds, options, &outcomes));
  }
  deep::ExperimentSummary summary;
  BPQL_RETURN_IF_ERROR(deep::SummarizeExperiment(dir, [&] {
    std::vector<std::uint64_t> seeds;
    for (const deep::SeedOutcome& o : outcomes) seeds.push_back(o.seed);
    return seeds;
  }(), &summary));
  std::string files;
  for (const std::string& name : deep::ExperimentSummaryFiles())
    files += (files.empty() ? "" : ", ") + PrintableText((std::filesystem::path(dir) / name).string());
  std::printf("%s: %zu seeds (%d at once): final eval %s; mean of the last three evaluations %s; wrote %s\n",
              PrintableText(dir).c_str(), outcomes.size(), std::min<int>(options.jobs, static_cast<int>(outcomes.size())),
              Interval(summary.final_eval).c_str(), Interval(summary.last3_mean).c_str(), files.c_str());
  return Status::Ok();
}

}  // namespace bpql::cli
