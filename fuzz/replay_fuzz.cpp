// Checkpoint: the replay memory file (bpql::deep::ReplayMemory::Load) for a memory of actor
// dimension 5, critic dimension 3, action dimension 2 and capacity 16.
#include "bpql/deep/agents/replay_memory.hpp"
#include "fuzz_common.hpp"

namespace bpql::fuzz {
namespace {

constexpr int kActor = 5, kCritic = 3, kAct = 2;
constexpr long kCapacity = 16;

}  // namespace

std::vector<std::string> Seeds() {
  std::vector<std::string> seeds;
  for (int entries : {0, 5, 21}) {  // empty, part full, wrapped around
    deep::ReplayMemory memory(kActor, kCritic, kAct, kCapacity);
    std::vector<float> a(kActor), c(kCritic), u(kAct);
    for (int k = 0; k < entries; ++k) {
      for (auto* v : {&a, &c, &u})
        for (std::size_t i = 0; i < v->size(); ++i) (*v)[i] = 0.25f * static_cast<float>(k) - static_cast<float>(i);
      memory.Add(a.data(), c.data(), u.data(), 0.5f * static_cast<float>(k), k % 7 == 6, a.data(), c.data());
    }
    const std::string path = WorkDir() + "/seed.bin";
    if (!memory.Save(path).ok()) FailProperty("cannot save a seed replay memory");
    seeds.push_back(ReadBack(path));
  }
  return seeds;
}

}  // namespace bpql::fuzz

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  using namespace bpql;
  static deep::ReplayMemory memory(fuzz::kActor, fuzz::kCritic, fuzz::kAct, fuzz::kCapacity);
  const std::string path = fuzz::WriteCheckpointInput("replay.bin", data, size);
  const Status status = memory.Load(path);
  fuzz::CheckReaderStatus(status, path);
  if (status.ok() && (memory.size() < 0 || memory.size() > memory.capacity()))
    fuzz::FailProperty("accepted a replay memory with a size outside [0, capacity]");
  return 0;
}
