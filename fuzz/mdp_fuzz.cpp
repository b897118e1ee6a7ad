// bpql::ReadMdpFile on mutated bpql-mdp/1 files; an accepted MDP must pass ValidateMdp.
#include "bpql/io/mdp_io.hpp"
#include "fuzz_common.hpp"

namespace bpql::fuzz {

std::vector<std::string> Seeds() {
  std::vector<std::string> seeds;
  for (const std::string& name : ToyMdpNames()) {
    FiniteMdp mdp;
    if (!MakeToyMdp(name, 0.9, &mdp).ok()) FailProperty("toy MDP " + name + " cannot be built");
    seeds.push_back(MdpToJson(mdp).dump(1));
  }
  FiniteMdp garnet;
  if (!MakeGarnet(5, 3, 2, 7, 0.95, &garnet).ok()) FailProperty("garnet cannot be built");
  seeds.push_back(MdpToJson(garnet).dump());
  return seeds;
}

}  // namespace bpql::fuzz

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  using namespace bpql;
  const std::string path = fuzz::WriteInput("mdp.json", data, size);
  FiniteMdp mdp;
  const Status status = ReadMdpFile(path, &mdp);
  fuzz::CheckReaderStatus(status, path);
  if (status.ok() && !ValidateMdp(mdp, path).ok()) fuzz::FailProperty("accepted an MDP that ValidateMdp refuses");
  return 0;
}
