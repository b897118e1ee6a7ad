// bpql::ReadPolicyFile on mutated bpql-policy/1 files, against the augmented space of
// examples/two-state-d2-policy.json (2 states, 2 actions, delay 2); an accepted policy must
// pass ValidatePolicy.
#include "bpql/io/mdp_io.hpp"
#include "bpql/delay/policy.hpp"
#include "fuzz_common.hpp"

namespace bpql::fuzz {
namespace {

const AugmentedSpace& Space() {
  static const AugmentedSpace space = [] {
    AugmentedSpace s;
    if (!AugmentedSpace::Create(2, 2, 2, &s).ok()) FailProperty("augmented space cannot be built");
    return s;
  }();
  return space;
}

}  // namespace

std::vector<std::string> Seeds() {
  return {PolicyToJson(Space(), UniformPolicy(Space())).dump(),
          PolicyToJson(Space(), SoftmaxPolicy(Space(), 3, 0.5)).dump(1)};
}

}  // namespace bpql::fuzz

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  using namespace bpql;
  const std::string path = fuzz::WriteInput("policy.json", data, size);
  RowMatrix policy;
  const Status status = ReadPolicyFile(path, fuzz::Space(), &policy);
  fuzz::CheckReaderStatus(status, path);
  if (status.ok() && !ValidatePolicy(policy, fuzz::Space(), path).ok())
    fuzz::FailProperty("accepted a policy that ValidatePolicy refuses");
  return 0;
}
