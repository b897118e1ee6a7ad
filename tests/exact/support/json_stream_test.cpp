// The streaming JSON writers: every double reads back bit for bit, non-finite numbers become
// null, and a streamed object parses to the same tree as the nlohmann one.
#include "bpql/support/json_stream.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <cstring>
#include <limits>
#include <random>
#include <sstream>

#include "bpql/support/parallel.hpp"

namespace bpql {
namespace {

std::string Format(double v) {
  fmt::memory_buffer buf;
  AppendJsonNumber(v, &buf);
  return std::string(buf.data(), buf.size());
}

bool SameBits(double a, double b) { return std::memcmp(&a, &b, sizeof a) == 0; }

TEST(JsonStreamTest, NumbersRoundTripBitForBit) {
  std::mt19937_64 rng(7);
  std::vector<double> values = {0.0, -0.0, 1.0, -1.0, 0.1, 1.0 / 3.0, 1e300, -1e-300,
                                std::numeric_limits<double>::denorm_min(), std::numeric_limits<double>::max(),
                                std::numeric_limits<double>::epsilon(), 123456789.0, 1e16, 2.5e-5};
  for (int i = 0; i < 20000; ++i) {
    std::uint64_t bits = rng();
    double v;
    std::memcpy(&v, &bits, sizeof v);
    if (std::isfinite(v)) values.push_back(v);
    values.push_back(std::uniform_real_distribution<double>(0.0, 1.0)(rng));
  }
  for (double v : values) {
    const std::string text = Format(v);
    const nlohmann::json parsed = nlohmann::json::parse(text);
    ASSERT_TRUE(parsed.is_number_float()) << text;  // 1.0 stays a float for typed readers
    ASSERT_TRUE(SameBits(parsed.get<double>(), v) || (v == 0.0 && parsed.get<double>() == 0.0)) << text;
  }
}

TEST(JsonStreamTest, NonFiniteNumbersAreNull) {
  for (double v : {std::numeric_limits<double>::quiet_NaN(), std::numeric_limits<double>::infinity(),
                   -std::numeric_limits<double>::infinity()})
    EXPECT_EQ(Format(v), "null");
}

TEST(JsonStreamTest, StreamedObjectParsesToTheSameTree) {
  Eigen::VectorXd v = Eigen::VectorXd::Random(70001);  // spans several 64 KiB flushes
  v[5] = std::numeric_limits<double>::quiet_NaN();
  Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor> rows = decltype(rows)::Random(30001, 3);
  Eigen::MatrixXd empty(0, 2);
  for (bool with_head : {true, false}) {
    nlohmann::json head = nlohmann::json::object();
    if (with_head) head = {{"format", "x/1"}, {"n", 3}, {"nested", {{"a", 1.5}}}};
    std::ostringstream out;
    WriteJsonObject(out, head,
                    {{"v", [&](std::ostream& o) { WriteJsonNumbers(o, v); }},
                     {"rows", [&](std::ostream& o) { WriteJsonRows(o, rows); }},
                     {"empty", [&](std::ostream& o) { WriteJsonRows(o, empty); }}});
    const nlohmann::json doc = nlohmann::json::parse(out.str());
    nlohmann::json expected = head;
    expected["v"] = nlohmann::json::array();
    for (Eigen::Index i = 0; i < v.size(); ++i)
      expected["v"].push_back(std::isfinite(v[i]) ? nlohmann::json(v[i]) : nlohmann::json(nullptr));
    expected["rows"] = nlohmann::json::array();
    for (Eigen::Index i = 0; i < rows.rows(); ++i)
      expected["rows"].push_back({rows(i, 0), rows(i, 1), rows(i, 2)});
    expected["empty"] = nlohmann::json::array();
    EXPECT_EQ(doc, expected) << "with_head " << with_head;
  }
}

// The writers format batches on several threads and write them in order: the bytes are those
// of a plain one-element-at-a-time loop for every size around the batch and group boundaries,
// on 1 thread and on more threads than this machine has cores.
TEST(JsonStreamTest, ParallelFormattingWritesTheSameBytesOnAnyThreadCount) {
  const auto reference_numbers = [](const Eigen::VectorXd& v) {
    fmt::memory_buffer buf;
    buf.push_back('[');
    for (Eigen::Index i = 0; i < v.size(); ++i) {
      if (i > 0) buf.push_back(',');
      AppendJsonNumber(v[i], &buf);
    }
    buf.push_back(']');
    return std::string(buf.data(), buf.size());
  };
  const auto reference_rows = [](const Eigen::MatrixXd& x) {
    fmt::memory_buffer buf;
    buf.push_back('[');
    for (Eigen::Index i = 0; i < x.rows(); ++i) {
      if (i > 0) buf.append(std::string_view(",\n"));
      buf.push_back('[');
      for (Eigen::Index k = 0; k < x.cols(); ++k) {
        if (k > 0) buf.push_back(',');
        AppendJsonNumber(x(i, k), &buf);
      }
      buf.push_back(']');
    }
    buf.push_back(']');
    return std::string(buf.data(), buf.size());
  };
  for (const Eigen::Index size : {0, 1, 1365, 1366, 4095, 4096, 4097, 2 * 8 * 4 * 4096 + 3}) {
    Eigen::VectorXd v = Eigen::VectorXd::Random(size);
    if (size > 7) v[7] = std::numeric_limits<double>::infinity();
    Eigen::MatrixXd cols = Eigen::MatrixXd::Random(size, 3);  // column-major, as Q-bar
    Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor> rows = cols;
    if (size > 2) rows(size - 1, 2) = std::numeric_limits<double>::quiet_NaN();
    for (const int threads : {1, 2, 4}) {
      const ScopedParallelThreads scope(threads);  // this iteration\'s count, on this thread
      std::ostringstream a, b, c;
      WriteJsonNumbers(a, v);
      WriteJsonRows(b, cols);
      WriteJsonRows(c, rows);
      EXPECT_EQ(a.str(), reference_numbers(v)) << "size " << size << ", threads " << threads;
      EXPECT_EQ(b.str(), reference_rows(cols)) << "size " << size << ", threads " << threads;
      EXPECT_EQ(c.str(), reference_rows(rows)) << "size " << size << ", threads " << threads;
    }
  }
}

}  // namespace
}  // namespace bpql
