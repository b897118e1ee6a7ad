// Experiments over seeds (multi_seed.hpp): the seed list, seeds.json, the runs on a few
// threads and the completeness of a seed's folder (the summary over seeds: seed_statistics.cpp).
#include "bpql/deep/training/multi_seed.hpp"

#include <unistd.h>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cmath>
#include <condition_variable>
#include <cstdio>
#include <exception>
#include <filesystem>
#include <limits>
#include <memory>
#include <mutex>
#include <numbers>
#include <set>
#include <thread>

#include <fmt/format.h>
#include <fmt/ranges.h>

#include "bpql/deep/io/run_folder.hpp"
#include "bpql/deep/training/run_files.hpp"
#include "bpql/deep/training/seed_statistics.hpp"
#include "bpql/deep/training/train_options.hpp"
#include "bpql/support/file_io.hpp"
#include "bpql/support/memory.hpp"
#include "io/json_file.hpp"
#include "training/progress_clock.hpp"
#include "training/train_folder.hpp"

namespace bpql::deep {

namespace fs = std::filesystem;

namespace {

constexpr const char* kExperimentFile = "seeds.json";
constexpr const char* kFormat = "bpql-seeds 1";

std::string InFolder(const std::string& dir, const std::string& name) { return (fs::path(dir) / name).string(); }

// seeds.json: the seeds and the settings every seed's run shares (config.json's keys but the seed).
std::string ExperimentText(const TrainConfig& config, const std::vector<std::uint64_t>& seeds) {
  nlohmann::json settings = TrainConfigToJson(config);
  settings.erase("seed");
  nlohmann::json doc = {{"format", kFormat}, {"seeds", seeds}, {"settings", settings}};
  return doc.dump(2) + "\n";
}

// The seed's own configuration in the experiment `config`.
TrainConfig SeedConfig(const TrainConfig& config, const std::string& dir, std::uint64_t seed) {
  TrainConfig c = config;
  c.seed = seed;
  c.run_dir = SeedFolder(dir, seed);
  c.overwrite = false;
  return c;
}

// True when the seed's folder holds its finished run: config.json with the experiment's
// settings (else `*mismatch` says so), an eval.csv ending at the last step, and no half-done save.
bool SeedComplete(const TrainConfig& seed_config, std::string* mismatch) {
  const std::string& dir = seed_config.run_dir;
  TrainConfig stored;
  if (!ReadTrainConfigFile(InFolder(dir, "config.json"), &stored).ok()) return false;
  if (FixedSettings(stored) != FixedSettings(seed_config)) {
    *mismatch = fmt::format("{}: its settings are not the experiment's (seeds.json); refusing to touch it",
                            PrintableText(InFolder(dir, "config.json")));
    return false;
  }
  if (stored.steps != seed_config.steps) return false;
  for (const char* staged : {"checkpoint.tmp", "checkpoint.old", "resume.tmp", "resume.old"}) {
    std::error_code ec;
    if (fs::exists(InFolder(dir, staged), ec) || ec) return false;
  }
  std::vector<EvalPoint> rows;
  if (!ReadEvalCsv(InFolder(dir, "eval.csv"), &rows).ok()) return false;
  return !rows.empty() && rows.back().step == seed_config.steps;
}

// One pending seed: a fresh run or a resumed one.
struct SeedJob {
  TrainConfig config;
  bool resume = false;
  std::size_t outcome = 0;
};

// The experiment's progress line on stderr (MultiSeedOptions::progress): the steps of all
// pending seeds together over their total, this launch's rate, the time left at that rate and
// the seeds done, from each run's StepProgress. Its own thread shows it (ProgressInterval);
// the caller holds `mutex` around the seeds' report lines, before which the line is cleared.
class ExperimentProgress {
 public:
  ExperimentProgress(const std::vector<SeedJob>& jobs, std::size_t total, std::size_t done, std::mutex& mutex)
      : slots_(new StepProgress[jobs.size()]), count_(jobs.size()), total_(total), done_(done), mutex_(mutex),
        terminal_(isatty(fileno(stderr)) == 1), start_(std::chrono::steady_clock::now()) {
    for (const SeedJob& job : jobs) steps_ += job.config.steps;
    const TrainConfig& c = jobs.front().config;
    title_ = fmt::format("[{} {} d={}] {} seed{}", AlgorithmName(c.agent.algorithm), c.env,
                         ObservationDelay(c) + c.action_delay, total, total == 1 ? "" : "s");
    thread_ = std::thread([this] {
      std::unique_lock<std::mutex> lock(mutex_);
      while (!stop_.wait_for(lock, ProgressInterval(terminal_), [this] { return stopping_; })) Show();
    });
  }
  ~ExperimentProgress() {
    {
      const std::lock_guard<std::mutex> hold(mutex_);
      stopping_ = true;
      Show();
      if (terminal_ && shown_) std::fputc('\n', stderr);
    }
    stop_.notify_all();
    thread_.join();
  }
  StepProgress* slot(std::size_t i) { return &slots_[i]; }
  /// Under the mutex: a seed ended (its report line follows).
  void SeedEnded() {
    ++done_;
    if (terminal_ && shown_) std::fputs("\r\033[K", stderr);
    shown_ = false;
  }

 private:
  void Show() {
    long at = 0, from = 0;
    for (std::size_t i = 0; i < count_; ++i) {
      const long start = slots_[i].start.load(std::memory_order_relaxed);
      at += slots_[i].step.load(std::memory_order_relaxed);
      if (start >= 0) from += start;
    }
    const double secs = std::chrono::duration<double>(std::chrono::steady_clock::now() - start_).count();
    const double rate = static_cast<double>(at - from) / std::max(secs, 1e-9);
    const std::string line = fmt::format(
        "{}: step {}/{} ({:3.0f}%)  {:.0f} steps/s  elapsed {}  eta {}  seeds done {}/{}", title_, at, steps_,
        100.0 * static_cast<double>(at) / static_cast<double>(std::max(1L, steps_)), rate, ProgressClock(secs),
        rate > 0 ? ProgressClock(static_cast<double>(steps_ - at) / rate) : std::string("-"), done_, total_);
    if (terminal_)
      std::fprintf(stderr, "\r%s\033[K", line.c_str());
    else
      std::fprintf(stderr, "%s\n", line.c_str());
    std::fflush(stderr);
    shown_ = true;
  }
  std::unique_ptr<StepProgress[]> slots_;
  std::size_t count_, total_, done_;
  long steps_ = 0;
  std::mutex& mutex_;
  bool terminal_;
  std::chrono::steady_clock::time_point start_;
  std::string title_;
  std::condition_variable stop_;
  bool stopping_ = false, shown_ = false;
  std::thread thread_;
};

// Runs `jobs` on options.jobs threads, a job at a time per thread, in list order; the
// statuses go to `statuses` by job index. An exception of a run (std::bad_alloc) would end the
// process from a worker thread: it is kept and rethrown here, on the calling thread, once every
// thread has ended, so that the command ends as a single run's would.
void RunJobs(const std::vector<SeedJob>& jobs, const MultiSeedOptions& options, std::size_t total,
             std::vector<SeedOutcome>* outcomes, std::vector<Status>* statuses) {
  std::atomic<std::size_t> next{0};
  std::mutex report_mutex;
  std::size_t finished = total - jobs.size();
  std::vector<std::exception_ptr> thrown(jobs.size());
  std::unique_ptr<ExperimentProgress> progress;
  if (options.progress && !jobs.empty())
    progress = std::make_unique<ExperimentProgress>(jobs, total, finished, report_mutex);
  auto work = [&] {
    for (std::size_t i = next.fetch_add(1); i < jobs.size(); i = next.fetch_add(1)) {
      SeedJob job = jobs[i];
      if (progress) job.config.step_progress = progress->slot(i);
      SeedOutcome& out = (*outcomes)[job.outcome];
      Status s;
      try {
        if (job.resume) {
          ResumeOptions r;
          r.step_progress = job.config.step_progress;
          r.steps = job.config.steps;
          r.progress = job.config.progress;
          r.tensorboard = job.config.tensorboard;
          r.resume_every_seconds = job.config.resume_every_seconds;
          r.threads = job.config.agent.threads;
          r.memory_limit_bytes = job.config.memory_limit_bytes;
          r.command_line = job.config.command_line;
          s = ResumeTraining(job.config.run_dir, r, &out.result);
        } else {
          s = Train(job.config, &out.result);
        }
      } catch (...) {
        thrown[i] = std::current_exception();
        s = Status::IoError("ended by an exception");
      }
      out.resumed = job.resume;
      (*statuses)[i] = s;
      if (!options.report && !progress) continue;
      const std::lock_guard<std::mutex> hold(report_mutex);
      ++finished;
      if (progress) progress->SeedEnded();
      if (!options.report) continue;
      if (s.ok() && !out.result.evals.empty()) {
        const EvalPoint& last = out.result.evals.back();
        options.report(fmt::format("seed {} {} ({}/{}): final eval {:.1f} +- {:.1f} at step {}; {:.1f} s ({:.0f} steps/s)",
                                   out.seed, job.resume ? "resumed and done" : "done", finished, total, last.mean,
                                   last.std, last.step, out.result.seconds, out.result.steps_per_second));
      } else {
        options.report(fmt::format("seed {} failed ({}/{}): {}", out.seed, finished, total, s.message()));
      }
    }
  };
  const int threads = std::max(1, std::min<int>(options.jobs, static_cast<int>(jobs.size())));
  std::vector<std::thread> team;
  std::vector<std::exception_ptr> reporting(static_cast<std::size_t>(threads));  // the report callback's
  auto guarded = [&](int t) {
    try {
      work();
    } catch (...) {
      reporting[static_cast<std::size_t>(t)] = std::current_exception();
    }
  };
  for (int t = 1; t < threads; ++t) team.emplace_back(guarded, t);
  guarded(0);
  for (std::thread& t : team) t.join();
  progress.reset();  // its last line, before the summary's
  for (const auto* list : {&thrown, &reporting})
    for (const std::exception_ptr& e : *list)
      if (e) std::rethrow_exception(e);
}

// Checks shared by TrainSeeds and ResumeSeeds, and the share of memory each run may take.
Status CheckJobs(const TrainConfig& config, const MultiSeedOptions& options, std::size_t running, TrainConfig* each) {
  if (options.jobs < 1) return Status::InvalidArgument(fmt::format("--jobs: {} is not >= 1", options.jobs));
  if (options.jobs > 1 && config.agent.threads > 1)
    return Status::InvalidArgument(fmt::format(
        "--threads {} with --jobs {}: the parallel runtime's workers serve one run at a time, so several runs "
        "at once take one thread each (give --threads 1, or --jobs 1 for two threads per run)",
        config.agent.threads, options.jobs));
  *each = config;
  const std::uint64_t at_once = std::max<std::uint64_t>(1, std::min<std::uint64_t>(options.jobs, running));
  if (at_once > 1) {
    const std::uint64_t limit = config.memory_limit_bytes > 0 ? config.memory_limit_bytes : AvailableMemoryBytes();
    each->memory_limit_bytes = std::max<std::uint64_t>(1, limit / at_once);
  }
  const Status valid = ValidateTrainConfig(*each);
  if (!valid.ok() && at_once > 1 && valid.code() == StatusCode::kResourceExhausted)
    return Status(valid.code(), fmt::format("{} runs at once (--jobs), each within 1/{} of the memory: {}", at_once,
                                            at_once, valid.message()));
  return valid;
}

// The runs of `jobs`, then the summary when all of them (and the complete ones) are done.
Status RunAndSummarize(const std::string& dir, const std::vector<std::uint64_t>& seeds, std::vector<SeedJob> jobs,
                       const TrainConfig& each, const MultiSeedOptions& options, std::vector<SeedOutcome>* all) {
  for (SeedJob& job : jobs) {
    job.config.memory_limit_bytes = each.memory_limit_bytes;
    // Several runs at once would interleave their progress lines: the report lines stand for
    // them, and the experiment's own line (options.progress) for all.
    if ((options.jobs > 1 && jobs.size() > 1) || options.progress) job.config.progress = false;
  }
  std::vector<Status> statuses(jobs.size());
  RunJobs(jobs, options, seeds.size(), all, &statuses);
  for (std::size_t i = 0; i < jobs.size(); ++i)
    if (!statuses[i].ok())
      return Status(statuses[i].code(), fmt::format("seed {}: {}", jobs[i].config.seed, statuses[i].message()));
  ExperimentSummary summary;
  BPQL_RETURN_IF_ERROR(SummarizeExperiment(dir, seeds, &summary));
  return WriteExperimentSummary(dir, summary);
}

// The summary's files, removed when seeds are about to run (a summary never describes runs
// that have changed since).
Status RemoveSummary(const std::string& dir) {
  for (const std::string& name : ExperimentSummaryFiles()) {
    std::error_code ec;
    fs::remove(InFolder(dir, name), ec);
    if (ec) return Status::IoError(fmt::format("{}: cannot remove ({})", PrintableText(InFolder(dir, name)), ec.message()));
  }
  return Status::Ok();
}

}  // namespace

Status ParseSeedList(const std::string& text, const std::string& option, std::vector<std::uint64_t>* seeds) {
  seeds->clear();
  if (text.empty()) return Status::InvalidArgument(option + ": the seed list is empty (e.g. 0,1,2)");
  std::set<std::uint64_t> seen;
  std::size_t start = 0;
  while (true) {
    const std::size_t comma = text.find(',', start);
    const std::string entry = text.substr(start, comma == std::string::npos ? std::string::npos : comma - start);
    if (entry.empty())
      return Status::InvalidArgument(fmt::format("{}: '{}' has an empty entry", option, PrintableText(text)));
    std::uint64_t v = 0;
    bool ok = entry.size() <= 19;
    for (char ch : entry) {
      if (ch < '0' || ch > '9') ok = false;
      else v = v * 10 + static_cast<std::uint64_t>(ch - '0');
    }
    if (!ok || v > static_cast<std::uint64_t>(std::numeric_limits<std::int64_t>::max()))
      return Status::InvalidArgument(
          fmt::format("{}: '{}' is not an integer in [0, 2^63) (seeds are comma separated: 0,1,2)", option, PrintableText(entry)));
    if (!seen.insert(v).second) return Status::InvalidArgument(fmt::format("{}: seed {} is given twice", option, v));
    seeds->push_back(v);
    if (comma == std::string::npos) break;
    start = comma + 1;
  }
  return Status::Ok();
}

std::string SeedFolder(const std::string& dir, std::uint64_t seed) {
  return (fs::path(dir) / fmt::format("seed-{}", seed)).string();
}

bool IsExperimentFolder(const std::string& dir) {
  std::error_code ec;
  return fs::is_regular_file(InFolder(dir, kExperimentFile), ec);
}

namespace {
// The seed-<n>/ folders of `dir` that hold run files, sorted.
std::vector<std::string> SeedRunFolders(const std::string& dir) {
  std::vector<std::string> folders;
  std::error_code ec;
  std::string found;
  if (fs::is_directory(dir, ec))
    for (const fs::directory_entry& e : fs::directory_iterator(dir, ec)) {
      const std::string name = e.path().filename().string();
      if (name.rfind("seed-", 0) == 0 && e.is_directory(ec) && HoldsRunFiles(e.path().string(), &found))
        folders.push_back(e.path().string());
    }
  std::sort(folders.begin(), folders.end());
  return folders;
}
}  // namespace

bool HoldsExperiment(const std::string& dir, std::string* found) {
  std::vector<std::string> held;
  std::error_code ec;
  std::vector<std::string> files = {kExperimentFile};
  files.insert(files.end(), ExperimentSummaryFiles().begin(), ExperimentSummaryFiles().end());
  for (const std::string& name : files)
    if (fs::exists(InFolder(dir, name), ec)) held.push_back(name);
  for (const std::string& folder : SeedRunFolders(dir)) held.push_back(fs::path(folder).filename().string() + "/");
  *found = fmt::format("{}", fmt::join(held, ", "));
  return !held.empty();
}

Status RemoveExperiment(const std::string& dir) {
  for (const std::string& folder : SeedRunFolders(dir)) {
    BPQL_RETURN_IF_ERROR(RemoveRunFiles(folder));
    std::error_code ec;
    fs::remove(InFolder(folder, ".lock"), ec);
    fs::remove(folder, ec);  // only when nothing else is left in it
  }
  BPQL_RETURN_IF_ERROR(RemoveSummary(dir));
  std::error_code ec;
  fs::remove(InFolder(dir, kExperimentFile), ec);
  if (ec) return Status::IoError(fmt::format("{}: cannot remove ({})", PrintableText(InFolder(dir, kExperimentFile)), ec.message()));
  return SyncPath(dir);
}

Status ReadExperiment(const std::string& dir, TrainConfig* config, std::vector<std::uint64_t>* seeds) {
  const std::string path = InFolder(dir, kExperimentFile);
  nlohmann::json doc;
  BPQL_RETURN_IF_ERROR(ReadJsonFile(path, &doc));
  const std::string source = PrintableText(path);
  if (!doc.is_object() || !doc.contains("format") || doc.at("format") != kFormat)
    return Status::InvalidArgument(fmt::format("{}: not an experiment file (no \"format\": \"{}\")", source, kFormat));
  if (!doc.contains("seeds") || !doc.at("seeds").is_array() || doc.at("seeds").empty())
    return Status::InvalidArgument(source + ": key 'seeds' must be a non-empty array of seeds");
  std::string list;
  for (const nlohmann::json& s : doc.at("seeds")) {
    if (!s.is_number_unsigned()) return Status::InvalidArgument(fmt::format("{}: seed {} is not an integer >= 0", source, s.dump()));
    if (!list.empty()) list += ',';
    list += std::to_string(s.get<std::uint64_t>());
  }
  BPQL_RETURN_IF_ERROR(ParseSeedList(list, source, seeds));
  if (!doc.contains("settings") || !doc.at("settings").is_object())
    return Status::InvalidArgument(source + ": key 'settings' must be an object");
  nlohmann::json settings = doc.at("settings");
  settings["seed"] = seeds->front();
  BPQL_RETURN_IF_ERROR(ParseTrainConfig(settings, source, config));
  config->run_dir = dir;
  return Status::Ok();
}

Status TrainSeeds(const TrainConfig& config, const std::vector<std::uint64_t>& seeds, const MultiSeedOptions& options,
                  std::vector<SeedOutcome>* outcomes) {
  std::vector<SeedOutcome> local;
  std::vector<SeedOutcome>& all = outcomes != nullptr ? *outcomes : local;
  all.clear();
  if (seeds.empty()) return Status::InvalidArgument("--seeds: the seed list is empty");
  if (std::set<std::uint64_t>(seeds.begin(), seeds.end()).size() != seeds.size())
    return Status::InvalidArgument("--seeds: a seed is given twice");
  if (config.run_dir.empty()) return Status::InvalidArgument("--out is required (the experiment folder to write)");
  TrainConfig each;
  BPQL_RETURN_IF_ERROR(CheckJobs(config, options, seeds.size(), &each));
  const std::string& dir = config.run_dir;
  std::error_code ec;
  BPQL_RETURN_IF_ERROR(CheckRunFolderPath(dir));
  // What the folder already holds: an experiment, a single run, or seed folders with runs.
  std::vector<std::string> held;
  std::string found;
  if (HoldsExperiment(dir, &found)) held.push_back(found);
  if (HoldsRunFiles(dir, &found)) held.push_back(found);
  if (!held.empty() && !config.overwrite)
    return Status::InvalidArgument(fmt::format(
        "--out {} already holds an experiment or runs ({}); give --overwrite to replace them, or --resume {} to finish it",
        PrintableText(dir), PrintableText(fmt::format("{}", fmt::join(held, ", "))),
        PrintableText(dir)));
  fs::create_directories(dir, ec);
  // A folder that cannot be made (read-only file system, no permission) is bad input, as for a
  // single run (exit 2), not a failure while running.
  if (ec) return Status::InvalidArgument(fmt::format("--out {}: cannot create the folder ({})", PrintableText(dir), ec.message()));
  RunFolderLock lock;
  BPQL_RETURN_IF_ERROR(lock.Acquire(dir));
  if (config.overwrite) {
    BPQL_RETURN_IF_ERROR(RemoveRunFiles(dir));
    BPQL_RETURN_IF_ERROR(RemoveExperiment(dir));
  }
  BPQL_RETURN_IF_ERROR(RemoveSummary(dir));
  BPQL_RETURN_IF_ERROR(WriteFileAtomically(InFolder(dir, kExperimentFile), ExperimentText(config, seeds)));
  std::vector<SeedJob> jobs;
  for (std::uint64_t seed : seeds) {
    all.emplace_back();
    all.back().seed = seed;
    jobs.push_back(SeedJob{SeedConfig(config, dir, seed), false, all.size() - 1});
  }
  return RunAndSummarize(dir, seeds, std::move(jobs), each, options, &all);
}

Status ResumeSeeds(const std::string& dir, const ResumeOptions& resume, const MultiSeedOptions& options,
                   std::vector<SeedOutcome>* outcomes) {
  std::vector<SeedOutcome> local;
  std::vector<SeedOutcome>& all = outcomes != nullptr ? *outcomes : local;
  all.clear();
  std::error_code ec;
  if (!fs::is_directory(dir, ec)) return Status::InvalidArgument(PrintableText(dir) + ": not an experiment folder (no such folder)");
  RunFolderLock lock;
  BPQL_RETURN_IF_ERROR(lock.Acquire(dir));
  TrainConfig config;
  std::vector<std::uint64_t> seeds;
  BPQL_RETURN_IF_ERROR(ReadExperiment(dir, &config, &seeds));
  const bool longer = resume.steps > 0 && resume.steps != config.steps;
  if (resume.steps > 0) config.steps = resume.steps;
  config.progress = resume.progress;
  config.agent.threads = resume.threads;
  config.memory_limit_bytes = resume.memory_limit_bytes;
  config.command_line = resume.command_line;
  BPQL_RETURN_IF_ERROR(ValidateTrainConfig(config));
  std::vector<SeedJob> jobs;
  for (std::uint64_t seed : seeds) {
    all.emplace_back();
    all.back().seed = seed;
    const TrainConfig c = SeedConfig(config, dir, seed);
    std::string mismatch;
    if (SeedComplete(c, &mismatch)) {
      all.back().was_complete = true;
      continue;
    }
    if (!mismatch.empty()) return Status::InvalidArgument(mismatch);
    std::string found;
    jobs.push_back(SeedJob{c, HoldsRunFiles(c.run_dir, &found), all.size() - 1});
    if (jobs.back().resume) {
      TrainConfig stored;
      if (ReadTrainConfigFile(InFolder(c.run_dir, "config.json"), &stored).ok() && FixedSettings(stored) != FixedSettings(c))
        return Status::InvalidArgument(fmt::format("{}: its settings are not the experiment's (seeds.json); refusing to touch it",
                                                   PrintableText(InFolder(c.run_dir, "config.json"))));
    }
  }
  TrainConfig each;
  BPQL_RETURN_IF_ERROR(CheckJobs(config, options, std::max<std::size_t>(1, jobs.size()), &each));
  if (options.report) {
    std::size_t done = 0;
    for (const SeedOutcome& o : all)
      if (o.was_complete) options.report(fmt::format("seed {} complete already ({}/{})", o.seed, ++done, seeds.size()));
  }
  if (!jobs.empty()) BPQL_RETURN_IF_ERROR(RemoveSummary(dir));
  if (longer) BPQL_RETURN_IF_ERROR(WriteFileAtomically(InFolder(dir, kExperimentFile), ExperimentText(config, seeds)));
  return RunAndSummarize(dir, seeds, std::move(jobs), each, options, &all);
}

}  // namespace bpql::deep
