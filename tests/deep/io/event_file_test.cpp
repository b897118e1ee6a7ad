// TensorBoard's event files (event_file.hpp): the checksum is CRC-32C's, records read back as
// written, a record cut at any byte ends the file at the record before, damage is named, and
// the records up to a step are the file as it was then. (TensorBoard's own reader reads the
// trainer's files in python/tests/test_run_conventions.py.)
#include "bpql/deep/io/event_file.hpp"

#include <cstdint>
#include <limits>
#include <string>
#include <vector>

#include <gtest/gtest.h>

namespace {

using bpql::deep::EventScalar;
using bpql::deep::ReadEventFile;

constexpr long kAll = std::numeric_limits<long>::max();

std::uint32_t Mask(std::uint32_t crc) { return ((crc >> 15) | (crc << 17)) + 0xa282ead8u; }

TEST(EventFileTest, TheChecksumIsCrc32cMaskedAsTfRecordStoresIt) {
  // CRC-32C check values (RFC 3720, B.4): "123456789", 32 zero bytes, 32 bytes of 0xff.
  EXPECT_EQ(bpql::deep::MaskedCrc32c("123456789"), Mask(0xe3069283u));
  EXPECT_EQ(bpql::deep::MaskedCrc32c(std::string(32, '\0')), Mask(0x8a9136aau));
  EXPECT_EQ(bpql::deep::MaskedCrc32c(std::string(32, '\xff')), Mask(0x62a8ab43u));
  EXPECT_EQ(bpql::deep::MaskedCrc32c(""), Mask(0));
}

std::string ThreeEvents(std::vector<std::vector<EventScalar>>* written) {
  std::string file = bpql::deep::EventFileHeader(1.7e9);
  const std::vector<std::pair<long, std::vector<std::pair<std::string, double>>>> events = {
      {100, {{"train/critic_loss", 0.25}, {"train/ent_coef", 0.9}}},
      {200, {{"eval/mean_reward", -1234.5}, {"eval/std_reward", 12.0}}},
      {200, {{"charts/episodic_return", -1.0e-3}}}};
  double wall = 1.7e9;
  for (const auto& [step, scalars] : events) {
    wall += 0.5;
    file += bpql::deep::ScalarEventRecord(wall, step, scalars);
    std::vector<EventScalar> row;
    for (const auto& [tag, value] : scalars) row.push_back({wall, step, tag, static_cast<float>(value)});
    written->push_back(row);
  }
  return file;
}

TEST(EventFileTest, RecordsReadBackAsWrittenAndTheStepLimitKeepsTheFileAsItWas) {
  std::vector<std::vector<EventScalar>> written;
  const std::string file = ThreeEvents(&written);
  std::vector<EventScalar> read;
  std::string kept;
  ASSERT_TRUE(ReadEventFile("f", file, kAll, &read, &kept).ok());
  EXPECT_EQ(kept, file);
  std::vector<EventScalar> expected;
  for (const auto& row : written) expected.insert(expected.end(), row.begin(), row.end());
  ASSERT_EQ(read.size(), expected.size());
  for (std::size_t i = 0; i < read.size(); ++i) {
    EXPECT_EQ(read[i].tag, expected[i].tag);
    EXPECT_EQ(read[i].step, expected[i].step);
    EXPECT_EQ(read[i].value, expected[i].value);
    EXPECT_EQ(read[i].wall_time, expected[i].wall_time);
  }
  // Up to step 150: the header and the first event, byte for byte a prefix of the file.
  ASSERT_TRUE(ReadEventFile("f", file, 150, &read, &kept).ok());
  EXPECT_EQ(read.size(), 2u);
  EXPECT_EQ(file.compare(0, kept.size(), kept), 0);
  std::string header_and_first = bpql::deep::EventFileHeader(1.7e9) +
                                 bpql::deep::ScalarEventRecord(1.7e9 + 0.5, 100, {{"train/critic_loss", 0.25}, {"train/ent_coef", 0.9}});
  EXPECT_EQ(kept, header_and_first);
}

TEST(EventFileTest, ARecordCutAtAnyByteEndsTheFileAtTheRecordBefore) {
  std::vector<std::vector<EventScalar>> written;
  const std::string file = ThreeEvents(&written);
  std::vector<std::size_t> ends;  // the end of each whole record
  std::string whole;
  std::vector<EventScalar> read;
  std::string kept;
  for (std::size_t cut = 0; cut <= file.size(); ++cut) {
    const bpql::Status s = ReadEventFile("f", std::string_view(file).substr(0, cut), kAll, &read, &kept);
    ASSERT_TRUE(s.ok()) << cut << ": " << s.message();
    EXPECT_EQ(file.compare(0, kept.size(), kept), 0) << cut;
    EXPECT_LE(kept.size(), cut);
    if (kept.size() == cut) ends.push_back(cut);
  }
  EXPECT_EQ(ends.size(), 1u + 4u);  // nothing, then each of the four records whole
}

TEST(EventFileTest, DamageIsNamedWithTheRecordsOffset) {
  std::vector<std::vector<EventScalar>> written;
  const std::string file = ThreeEvents(&written);
  std::vector<EventScalar> read;
  std::string kept;
  const std::size_t second = bpql::deep::EventFileHeader(1.7e9).size();
  for (std::size_t at : {second + 3, second + 9, second + 20, file.size() - 1}) {
    std::string damaged = file;
    damaged[at] = static_cast<char>(damaged[at] ^ 0x40);
    const bpql::Status s = ReadEventFile("run/events", damaged, kAll, &read, &kept);
    EXPECT_EQ(s.code(), bpql::StatusCode::kInvalidArgument) << at;
    EXPECT_NE(s.message().find("run/events: the record at byte "), std::string::npos) << s.message();
    EXPECT_NE(s.message().find("checksum does not match"), std::string::npos) << s.message();
  }
  // Steps that go back, and a first event that is no header.
  const std::string back = bpql::deep::EventFileHeader(1) + bpql::deep::ScalarEventRecord(2, 200, {{"a", 1}}) +
                           bpql::deep::ScalarEventRecord(3, 100, {{"a", 1}});
  EXPECT_NE(ReadEventFile("f", back, kAll, &read, &kept).message().find("step 100 after step 200"), std::string::npos);
  const std::string headless = bpql::deep::ScalarEventRecord(2, 200, {{"a", 1}});
  EXPECT_NE(ReadEventFile("f", headless, kAll, &read, &kept).message().find("does not name the file version"),
            std::string::npos);
}

}  // namespace
