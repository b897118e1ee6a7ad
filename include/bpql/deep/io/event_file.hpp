// TensorBoard's event files, written by the trainer beside its CSVs (docs/train-config.md,
// "TensorBoard"): a file of records, each a little-endian uint64 length, the masked CRC-32C of
// those 8 bytes, the bytes of one tensorflow.Event protocol buffer and their masked CRC-32C.
// The first event names the format ("brain.Event:2"); every other one carries a step and a
// Summary of scalar values (tag, simple_value). Written and read here without TensorFlow or
// protobuf: only these fields are ever produced, and a reader skips the fields it does not know.
#pragma once

#include <cstdint>
#include <string>
#include <string_view>
#include <utility>
#include <vector>

#include "bpql/support/status.hpp"

namespace bpql::deep {

/// The run folder's event file name: TensorBoard reads every file whose name holds "tfevents".
inline constexpr const char* kEventFileName = "events.out.tfevents.bpql";

/// CRC-32C (Castagnoli) of `bytes`, masked as TFRecord files store it:
/// ((crc >> 15) | (crc << 17)) + 0xa282ead8.
std::uint32_t MaskedCrc32c(std::string_view bytes);

/// The record of the file's first event: `wall_time` (seconds since the Unix epoch) and the
/// file version "brain.Event:2".
std::string EventFileHeader(double wall_time);

/// The record of one event at `step` whose summary holds `scalars` (tag, value) in order; the
/// values are stored as 32-bit floats (TensorBoard's simple_value).
std::string ScalarEventRecord(double wall_time, long step, const std::vector<std::pair<std::string, double>>& scalars);

/// One decoded scalar: the event's wall time and step, a tag of its summary and the value.
struct EventScalar {
  double wall_time = 0;
  long step = 0;
  std::string tag;
  float value = 0;
};

/// Decodes an event file's text: the scalars of its events in order into `scalars` (the
/// header contributes none), and in `*kept` the bytes of its whole records with step <=
/// `last_step` (the file as it was when the run was at that step, its events being appended in
/// step order). A record cut short at the end (a kill while appending) ends the file there.
/// InvalidArgument naming `path` and the record's byte offset: a checksum that does not match,
/// a record that is not an event, a first event that is not the header, or steps that go back.
[[nodiscard]] Status ReadEventFile(const std::string& path, std::string_view text, long last_step,
                                   std::vector<EventScalar>* scalars, std::string* kept);

}  // namespace bpql::deep
