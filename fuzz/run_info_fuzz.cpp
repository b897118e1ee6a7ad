// bpql::deep::ReadRunInfo on mutated run_info.json files (as `bpql train --resume` reads them
// before it appends its launch); accepted launches must be written back by AppendRunLaunch
// and read again unchanged.
#include "bpql/deep/training/run_info.hpp"
#include "fuzz_common.hpp"

namespace bpql::fuzz {

namespace {

deep::RunLaunch Launch(const char* kind, std::vector<std::string> words, long from_step) {
  deep::RunLaunch l;
  l.kind = kind;
  l.command_line = std::move(words);
  l.version = bpql::BuildVersion();
  l.commit = bpql::BuildCommit();
  l.start_time = "2026-12-22T12:00:00Z";
  l.threads = 2;
  l.from_step = from_step;
  l.steps = 100000;
  return l;
}

}  // namespace

std::vector<std::string> Seeds() {
  const std::string path = WorkDir() + "/seed_run_info.json";
  std::vector<std::string> seeds;
  if (!deep::AppendRunLaunch(path, Launch("start", {"bpql", "train", "--env", "pendulum"}, 0), true).ok())
    FailProperty("AppendRunLaunch failed on a seed");
  seeds.push_back(ReadBack(path));
  if (!deep::AppendRunLaunch(path, Launch("resume", {}, 40000), false).ok() ||
      !deep::AppendRunLaunch(path, Launch("resume", {"bpql", "train", "--resume", "r\xc3\xa9sum\xc3\xa9 dir"}, 70000), false).ok())
    FailProperty("AppendRunLaunch failed on a seed");
  seeds.push_back(ReadBack(path));
  return seeds;
}

}  // namespace bpql::fuzz

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  using namespace bpql;
  const std::string path = fuzz::WriteInput("run_info.json", data, size);
  std::vector<deep::RunLaunch> launches;
  const Status status = deep::ReadRunInfo(path, &launches);
  fuzz::CheckReaderStatus(status, path);
  if (!status.ok()) return 0;
  if (launches.empty()) fuzz::FailProperty("accepted a file with no launch");
  const std::string again = fuzz::WorkDir() + "/run_info_again.json";
  for (std::size_t i = 0; i < launches.size(); ++i)
    if (!deep::AppendRunLaunch(again, launches[i], i == 0).ok()) fuzz::FailProperty("an accepted launch does not write back");
  std::vector<deep::RunLaunch> reread;
  if (!deep::ReadRunInfo(again, &reread).ok() || reread.size() != launches.size())
    fuzz::FailProperty("accepted launches written back do not read again");
  for (std::size_t i = 0; i < launches.size(); ++i) {
    const deep::RunLaunch &a = launches[i], &b = reread[i];
    if (a.kind != b.kind || a.command_line != b.command_line || a.version != b.version || a.commit != b.commit ||
        a.start_time != b.start_time || a.threads != b.threads || a.from_step != b.from_step || a.steps != b.steps)
      fuzz::FailProperty("an accepted launch reads back different");
  }
  return 0;
}
