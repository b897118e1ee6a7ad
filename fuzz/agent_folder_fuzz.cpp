// Checkpoint: an agent's folder (bpql::deep::Agent::Load), for a small delayed-sac agent (it
// has every part: actor, twin critics and targets, forward model, optimiser states). The
// input's first byte picks one file of the folder that Agent::Save wrote; the rest of the
// input replaces that file, the other files stay as saved. The file list is whatever Save
// writes, so parts added to the format later are fuzzed too.
#include <algorithm>
#include <filesystem>
#include <memory>

#include "bpql/deep/agents/agent.hpp"
#include "bpql/deep/agents/registry.hpp"
#include "fuzz_common.hpp"

namespace bpql::fuzz {
namespace {

namespace fs = std::filesystem;

struct SavedAgent {
  std::unique_ptr<deep::Agent> agent;
  std::vector<std::string> names, contents;  // the saved files, sorted by name
  std::string dir;
};

const SavedAgent& Saved() {
  static const SavedAgent saved = [] {
    SavedAgent s;
    deep::AgentConfig config;
    config.algorithm = deep::Algorithm::kDelayedSac;
    config.obs_dim = 3;
    config.act_dim = 2;
    config.delay = 2;
    config.hidden = {8};
    config.model_hidden = {6};
    config.batch_size = 4;
    config.replay_capacity = 32;
    Rng rng(5);
    if (!deep::MakeAgent(config, rng, &s.agent).ok()) FailProperty("cannot build the agent");
    s.dir = WorkDir() + "/agent";
    fs::create_directories(s.dir);
    if (!s.agent->Save(s.dir).ok()) FailProperty("cannot save the agent");
    for (const auto& entry : fs::directory_iterator(s.dir)) s.names.push_back(entry.path().filename().string());
    std::sort(s.names.begin(), s.names.end());
    for (const auto& name : s.names) s.contents.push_back(ReadBack(s.dir + "/" + name));
    if (s.names.empty() || s.names.size() > 256) FailProperty("unexpected agent folder");
    return s;
  }();
  return saved;
}

}  // namespace

std::vector<std::string> Seeds() {
  std::vector<std::string> seeds;
  const SavedAgent& s = Saved();
  for (std::size_t k = 0; k < s.names.size(); ++k) seeds.push_back(std::string(1, static_cast<char>(k)) + s.contents[k]);
  return seeds;
}

}  // namespace bpql::fuzz

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  using namespace bpql;
  if (size == 0) return 0;
  const fuzz::SavedAgent& s = fuzz::Saved();
  const std::size_t pick = data[0] % s.names.size();
  for (std::size_t k = 0; k < s.names.size(); ++k)
    if (k == pick)
      fuzz::WriteCheckpointInput("agent/" + s.names[k], data + 1, size - 1);
    else
      fuzz::WriteInput("agent/" + s.names[k], s.contents[k]);
  const Status status = s.agent->Load(s.dir);
  // The refusal should name the folder (or its file). Known defect, left to the owners of the
  // checkpoint code (agent_state.cpp, mlp.cpp): Adam::Load's messages ("optimiser: not a
  // BPQLADM1 record") reach the user without the path of optimizer.bin; counted, not fatal.
  fuzz::CheckReaderStatus(status, s.dir, /*strict=*/false);
  return 0;
}
