// bpql::ReadWeightsFile on mutated weight files (8 augmented states); accepted weights must be
// finite, non-negative and sum to 1.
#include <cmath>

#include "bpql/io/mdp_io.hpp"
#include "fuzz_common.hpp"

namespace bpql::fuzz {

std::vector<std::string> Seeds() {
  return {"[1, 2, 3, 4, 5, 6, 7, 8]\n", R"({"weights": [0.125, 0.125, 0.125, 0.125, 0.125, 0.125, 0.125, 0.125]})",
          "[0, 0, 0, 1e-300, 0, 0, 0, 0]"};
}

}  // namespace bpql::fuzz

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  using namespace bpql;
  const std::string path = fuzz::WriteInput("weights.json", data, size);
  Eigen::VectorXd weights;
  const Status status = ReadWeightsFile(path, 8, &weights);
  fuzz::CheckReaderStatus(status, path);
  if (status.ok()) {
    if (weights.size() != 8) fuzz::FailProperty("accepted weights of the wrong size");
    for (Eigen::Index i = 0; i < weights.size(); ++i)
      if (!std::isfinite(weights[i]) || weights[i] < 0.0) fuzz::FailProperty("accepted a non-finite or negative weight");
    if (std::abs(weights.sum() - 1.0) > 1e-9) fuzz::FailProperty("accepted weights that do not sum to 1");
  }
  return 0;
}
