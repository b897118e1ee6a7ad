// bpql::deep::ReadTrainConfigFile on mutated config.json files (as `bpql train --resume`
// reads them); an accepted configuration must pass ValidateTrainConfig.
#include "bpql/deep/training/run_files.hpp"
#include "fuzz_common.hpp"

namespace bpql::fuzz {

std::vector<std::string> Seeds() {
  deep::TrainConfig plain;
  deep::TrainConfig delayed;
  delayed.env = "cartpole";
  delayed.obs_delay = 2;
  delayed.action_delay = 1;
  delayed.steps = 2000;
  delayed.agent.hidden = {32, 32};
  delayed.agent.discrete = true;
  delayed.agent.replay_capacity = 5000;
  deep::TrainConfig sac;
  sac.agent.algorithm = deep::Algorithm::kSac;
  sac.agent.batch_size = 16;
  return {deep::TrainConfigToJson(plain).dump(1), deep::TrainConfigToJson(delayed).dump(),
          deep::TrainConfigToJson(sac).dump(2)};
}

}  // namespace bpql::fuzz

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  using namespace bpql;
  const std::string path = fuzz::WriteInput("config.json", data, size);
  deep::TrainConfig config;
  const Status status = deep::ReadTrainConfigFile(path, &config);
  // ParseTrainConfig puts the path before ValidateTrainConfig's messages, so every refusal
  // names the file.
  fuzz::CheckReaderStatus(status, path);
  if (status.ok() && !deep::ValidateTrainConfig(config).ok())
    fuzz::FailProperty("accepted a configuration that ValidateTrainConfig refuses");
  return 0;
}
