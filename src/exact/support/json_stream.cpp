#include "bpql/support/json_stream.hpp"

#include <algorithm>
#include <cmath>
#include <iterator>
#include <vector>

#include "bpql/support/parallel.hpp"

namespace bpql {

void AppendJsonNumber(double v, fmt::memory_buffer* out) {
  if (!std::isfinite(v)) {
    out->append(std::string_view("null"));
    return;
  }
  const std::size_t start = out->size();
  fmt::format_to(std::back_inserter(*out), "{}", v);
  // fmt writes 1.0 as "1"; keep the float form, as nlohmann-json and Python's json do.
  for (std::size_t i = start; i < out->size(); ++i) {
    const char c = (*out)[i];
    if (c == '.' || c == 'e') return;
  }
  out->append(std::string_view(".0"));
}

void WriteFormattedInOrder(std::ostream& out, std::int64_t count, std::int64_t batch,
                           const std::function<void(std::int64_t, std::int64_t, fmt::memory_buffer*)>& format) {
  // Formatting shortest round-trip doubles is most of the time a large document takes (a
  // d = 10 verify writes about 30 million numbers); it is cut into batches that threads
  // format into their own buffers, and the buffers are written in order.
  batch = std::max<std::int64_t>(batch, 1);
  const std::int64_t batches = (count + batch - 1) / batch;
  const int threads = ParallelThreads();
  if (threads <= 1 || batches <= 1) {
    fmt::memory_buffer buf;
    for (std::int64_t b = 0; b < batches; ++b) {
      buf.clear();
      format(b * batch, std::min(count, (b + 1) * batch), &buf);
      out.write(buf.data(), static_cast<std::streamsize>(buf.size()));
    }
    return;
  }
  const std::int64_t group = std::min<std::int64_t>(batches, 8 * static_cast<std::int64_t>(threads));
  std::vector<fmt::memory_buffer> buffers(static_cast<std::size_t>(group));
  for (std::int64_t first = 0; first < batches; first += group) {
    const std::int64_t n = std::min(group, batches - first);
    ParallelFor(n, threads, [&](std::int64_t k, int) {
      fmt::memory_buffer& buf = buffers[static_cast<std::size_t>(k)];
      buf.clear();
      const std::int64_t begin = (first + k) * batch;
      format(begin, std::min(count, begin + batch), &buf);
    });
    for (std::int64_t k = 0; k < n; ++k) {
      const fmt::memory_buffer& buf = buffers[static_cast<std::size_t>(k)];
      out.write(buf.data(), static_cast<std::streamsize>(buf.size()));
    }
  }
}

void WriteJsonNumbers(std::ostream& out, const Eigen::Ref<const Eigen::VectorXd>& values) {
  out.put('[');
  WriteFormattedInOrder(out, values.size(), 4096, [&values](std::int64_t begin, std::int64_t end, fmt::memory_buffer* buf) {
    for (std::int64_t i = begin; i < end; ++i) {
      if (i > 0) buf->push_back(',');
      AppendJsonNumber(values[i], buf);
    }
  });
  out.put(']');
}

void WriteJsonObject(std::ostream& out, const nlohmann::json& head, const std::vector<JsonMemberWriter>& tail) {
  // dump(1) of a non-empty object ends in "\n}": reopen it and add the streamed members.
  bool first = head.empty();
  if (first) {
    out << '{';
  } else {
    std::string text = head.dump(1);
    text.resize(text.size() - 2);
    out << text;
  }
  for (const auto& [key, write] : tail) {
    out << (first ? "\n " : ",\n ") << nlohmann::json(key).dump() << ": ";
    first = false;
    write(out);
  }
  out << "\n}\n";
}

}  // namespace bpql
