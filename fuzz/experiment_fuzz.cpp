// bpql::deep::ReadExperiment on mutated seeds.json files (a multi-seed folder's experiment, as
// `bpql train --resume DIR` and `bpql plot DIR` read it); an accepted experiment has seeds,
// its configuration is the first seed's and passes ValidateTrainConfig.
#include <fmt/format.h>
#include <nlohmann/json.hpp>

#include "bpql/deep/training/multi_seed.hpp"
#include "bpql/deep/training/run_files.hpp"
#include "fuzz_common.hpp"

namespace bpql::fuzz {

namespace {

// seeds.json as the runner writes it: the settings of TrainConfigToJson without the seed.
std::string Experiment(const deep::TrainConfig& config, const std::vector<std::uint64_t>& seeds, int indent) {
  nlohmann::json settings = deep::TrainConfigToJson(config);
  settings.erase("seed");
  return nlohmann::json({{"format", "bpql-seeds 1"}, {"seeds", seeds}, {"settings", settings}}).dump(indent) + "\n";
}

}  // namespace

std::vector<std::string> Seeds() {
  deep::TrainConfig plain;
  deep::TrainConfig delayed;
  delayed.env = "cartpole";
  delayed.obs_delay = 2;
  delayed.steps = 2000;
  delayed.agent.hidden = {32, 32};
  delayed.agent.discrete = true;
  return {Experiment(plain, {0, 1, 2}, 2), Experiment(delayed, {7, 3}, -1)};
}

}  // namespace bpql::fuzz

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  using namespace bpql;
  const std::string path = fuzz::WriteInput("seeds.json", data, size);
  deep::TrainConfig config;
  std::vector<std::uint64_t> seeds;
  const Status status = deep::ReadExperiment(fuzz::WorkDir(), &config, &seeds);
  fuzz::CheckReaderStatus(status, path);
  if (!status.ok()) return 0;
  if (seeds.empty()) fuzz::FailProperty("accepted an experiment without seeds");
  if (config.seed != seeds.front()) fuzz::FailProperty("the configuration is not the first seed's");
  if (!deep::ValidateTrainConfig(config).ok()) fuzz::FailProperty("accepted settings that ValidateTrainConfig refuses");
  return 0;
}
