// bpql::deep::ReadEvalCsv on mutated eval.csv files; accepted rows must be finite with
// increasing steps.
#include <cmath>

#include <fmt/format.h>

#include "bpql/deep/training/run_files.hpp"
#include "fuzz_common.hpp"

namespace bpql::fuzz {

std::vector<std::string> Seeds() {
  std::string long_curve = "step,mean,std,min,max\n";
  for (int k = 1; k <= 20; ++k)
    long_curve += fmt::format("{},{:.6g},{:.6g},{:.6g},{:.6g}\n", 5000 * k, -1200.0 + 50.0 * k, 30.5, -1300.0 + 50.0 * k, -1100.0 + 50.0 * k);
  return {"step,mean,std,min,max\n1000,1.5,0.25,1,2\n", long_curve};
}

}  // namespace bpql::fuzz

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  using namespace bpql;
  const std::string path = fuzz::WriteInput("eval.csv", data, size);
  std::vector<deep::EvalPoint> rows;
  const Status status = deep::ReadEvalCsv(path, &rows);
  fuzz::CheckReaderStatus(status, path);
  if (status.ok()) {
    if (rows.empty()) fuzz::FailProperty("accepted an empty curve");
    for (std::size_t k = 0; k < rows.size(); ++k) {
      const auto& r = rows[k];
      if (!std::isfinite(r.mean) || !std::isfinite(r.std) || !std::isfinite(r.min) || !std::isfinite(r.max))
        fuzz::FailProperty("accepted a non-finite field");
      if (k > 0 && r.step <= rows[k - 1].step) fuzz::FailProperty("accepted steps out of order");
    }
  }
  return 0;
}
