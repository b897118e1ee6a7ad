// Checkpoint: a network file (bpql::deep::Mlp::LoadFile, the BPQLMLP1 format). An accepted
// network must have at least two positive layer sizes and as many parameters as they imply.
#include "bpql/deep/nn/mlp.hpp"
#include "fuzz_common.hpp"

namespace bpql::fuzz {

std::vector<std::string> Seeds() {
  std::vector<std::string> seeds;
  const std::vector<std::vector<int>> shapes = {{3, 8, 2}, {1, 1}, {4, 5, 5, 3}};
  for (const auto& sizes : shapes) {
    deep::Mlp net(sizes);
    Rng rng(11);
    net.InitOrthogonal(rng, 1.4f, 0.01f);
    const std::string path = WorkDir() + "/seed.bin";
    if (!net.SaveFile(path).ok()) FailProperty("cannot save a seed network");
    seeds.push_back(ReadBack(path));
  }
  return seeds;
}

}  // namespace bpql::fuzz

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  using namespace bpql;
  const std::string path = fuzz::WriteCheckpointInput("network.bin", data, size);
  deep::Mlp net;
  const Status status = net.LoadFile(path);
  fuzz::CheckReaderStatus(status, path);
  if (status.ok()) {
    long expected = 0;
    for (int l = 0; l < net.num_layers(); ++l) expected += static_cast<long>(net.sizes()[l + 1]) * (net.sizes()[l] + 1);
    if (net.num_layers() < 1 || expected != net.num_params()) fuzz::FailProperty("accepted a network with inconsistent sizes");
  }
  return 0;
}
