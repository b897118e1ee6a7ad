// Streaming JSON output for documents whose arrays hold millions of numbers (ρ, V̄, Q̄ and π̄
// at j ≈ 3·10^6). Building such a document as an nlohmann::json tree costs several times the
// memory of the data and most of the run's time; these writers format straight into a
// buffered stream instead and produce a document that reads back to the same values.
#pragma once

#include <Eigen/Core>
#include <fmt/format.h>
#include <nlohmann/json.hpp>

#include <algorithm>
#include <cstdint>
#include <functional>
#include <ostream>
#include <string>
#include <string_view>
#include <utility>
#include <vector>

namespace bpql {

/// Appends `v` as a JSON number that parses back to the same double (shortest round-trip
/// form, always with a '.' or an exponent so readers see a float); NaN and ±inf become null.
void AppendJsonNumber(double v, fmt::memory_buffer* out);

/// Writes `values` as one JSON array on one line; entries as AppendJsonNumber.
void WriteJsonNumbers(std::ostream& out, const Eigen::Ref<const Eigen::VectorXd>& values);

/// Formats items [0, count) in batches of `batch` and writes them to `out` in order.
/// `format(begin, end, buf)` appends items [begin, end) to `buf`, each with the separator that
/// precedes it (none before item 0). Batches are formatted on the parallel runtime's threads
/// (ParallelThreads()) a group at a time and written in item order, so the bytes do not depend
/// on the thread count; `format` must be safe to call from several threads at once.
void WriteFormattedInOrder(std::ostream& out, std::int64_t count, std::int64_t batch,
                           const std::function<void(std::int64_t, std::int64_t, fmt::memory_buffer*)>& format);

/// Writes `x` as a JSON array of its rows, one row per line; entries as AppendJsonNumber.
template <typename Derived>
void WriteJsonRows(std::ostream& out, const Eigen::DenseBase<Derived>& x) {
  out.put('[');
  // About 4096 numbers per batch: long enough that a hand-off costs nothing, short enough
  // that a group of batches per thread stays a few megabytes.
  const std::int64_t batch = std::max<std::int64_t>(1, 4096 / std::max<Eigen::Index>(1, x.cols()));
  WriteFormattedInOrder(out, x.rows(), batch, [&x](std::int64_t begin, std::int64_t end, fmt::memory_buffer* buf) {
    for (std::int64_t i = begin; i < end; ++i) {
      if (i > 0) buf->append(std::string_view(",\n"));
      buf->push_back('[');
      for (Eigen::Index k = 0; k < x.cols(); ++k) {
        if (k > 0) buf->push_back(',');
        AppendJsonNumber(x(i, k), buf);
      }
      buf->push_back(']');
    }
  });
  out.put(']');
}

/// A large array member of a streamed object: its key and a function that writes its value.
using JsonMemberWriter = std::pair<std::string, std::function<void(std::ostream&)>>;

/// Writes the object `head` with the members of `tail` added after it, then a newline.
/// Keys of `tail` must not repeat keys of `head`.
void WriteJsonObject(std::ostream& out, const nlohmann::json& head, const std::vector<JsonMemberWriter>& tail);

}  // namespace bpql
