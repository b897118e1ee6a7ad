// TensorBoard's event files (event_file.hpp): TFRecord framing and the few protocol-buffer
// fields of tensorflow.Event and Summary that the trainer writes.
#include "bpql/deep/io/event_file.hpp"

#include <array>
#include <cstring>
#include <limits>

#include <fmt/format.h>

#include "bpql/support/file_io.hpp"

namespace bpql::deep {

namespace {

// The table of CRC-32C, reflected polynomial 0x82f63b78.
const std::array<std::uint32_t, 256>& Crc32cTable() {
  static const std::array<std::uint32_t, 256> table = [] {
    std::array<std::uint32_t, 256> t{};
    for (std::uint32_t i = 0; i < 256; ++i) {
      std::uint32_t c = i;
      for (int k = 0; k < 8; ++k) c = (c & 1) ? (c >> 1) ^ 0x82f63b78u : c >> 1;
      t[i] = c;
    }
    return t;
  }();
  return table;
}

void PutFixed32(std::uint32_t v, std::string* out) {
  for (int i = 0; i < 4; ++i) out->push_back(static_cast<char>((v >> (8 * i)) & 0xff));
}
void PutFixed64(std::uint64_t v, std::string* out) {
  for (int i = 0; i < 8; ++i) out->push_back(static_cast<char>((v >> (8 * i)) & 0xff));
}
void PutVarint(std::uint64_t v, std::string* out) {
  while (v >= 0x80) {
    out->push_back(static_cast<char>((v & 0x7f) | 0x80));
    v >>= 7;
  }
  out->push_back(static_cast<char>(v));
}
void PutBytesField(int field, std::string_view bytes, std::string* out) {
  PutVarint(static_cast<std::uint64_t>(field) << 3 | 2, out);
  PutVarint(bytes.size(), out);
  out->append(bytes);
}
std::uint64_t GetFixed(std::string_view b, std::size_t at, int bytes) {
  std::uint64_t v = 0;
  for (int i = 0; i < bytes; ++i) v |= static_cast<std::uint64_t>(static_cast<unsigned char>(b[at + i])) << (8 * i);
  return v;
}

// The framing of one record around the bytes of an event.
std::string Record(const std::string& event) {
  std::string out, length;
  PutFixed64(event.size(), &length);
  out += length;
  PutFixed32(MaskedCrc32c(length), &out);
  out += event;
  PutFixed32(MaskedCrc32c(event), &out);
  return out;
}

std::string EventStart(double wall_time) {
  std::string event;
  std::uint64_t bits = 0;
  std::memcpy(&bits, &wall_time, sizeof bits);
  PutVarint(1 << 3 | 1, &event);  // wall_time: double
  PutFixed64(bits, &event);
  return event;
}

// A protocol buffer's fields, one at a time: false at the end or on malformed bytes.
class FieldReader {
 public:
  explicit FieldReader(std::string_view bytes) : b_(bytes) {}
  bool ok() const { return ok_; }
  // The next field: its number and wire type; for type 0 its varint in `value`, for 1 and 5
  // the fixed bits in `value`, for 2 the bytes in `bytes`.
  bool Next(int* field, int* type, std::uint64_t* value, std::string_view* bytes) {
    if (at_ >= b_.size()) return false;
    std::uint64_t key = 0;
    if (!Varint(&key)) return ok_ = false;
    *field = static_cast<int>(key >> 3);
    *type = static_cast<int>(key & 7);
    switch (*type) {
      case 0: return Varint(value) || (ok_ = false);
      case 1:
      case 5: {
        const std::size_t n = *type == 1 ? 8 : 4;
        if (b_.size() - at_ < n) return ok_ = false;
        *value = GetFixed(b_, at_, static_cast<int>(n));
        at_ += n;
        return true;
      }
      case 2: {
        std::uint64_t n = 0;
        if (!Varint(&n) || b_.size() - at_ < n) return ok_ = false;
        *bytes = b_.substr(at_, n);
        at_ += n;
        return true;
      }
      default: return ok_ = false;
    }
  }

 private:
  bool Varint(std::uint64_t* v) {
    *v = 0;
    for (int shift = 0; shift < 64 && at_ < b_.size(); shift += 7) {
      const auto c = static_cast<unsigned char>(b_[at_++]);
      *v |= static_cast<std::uint64_t>(c & 0x7f) << shift;
      if ((c & 0x80) == 0) return true;
    }
    return false;
  }
  std::string_view b_;
  std::size_t at_ = 0;
  bool ok_ = true;
};

}  // namespace

std::uint32_t MaskedCrc32c(std::string_view bytes) {
  const auto& table = Crc32cTable();
  std::uint32_t crc = 0xffffffffu;
  for (char ch : bytes) crc = table[(crc ^ static_cast<unsigned char>(ch)) & 0xff] ^ (crc >> 8);
  crc ^= 0xffffffffu;
  return ((crc >> 15) | (crc << 17)) + 0xa282ead8u;
}

std::string EventFileHeader(double wall_time) {
  std::string event = EventStart(wall_time);
  PutBytesField(3, "brain.Event:2", &event);  // file_version
  return Record(event);
}

std::string ScalarEventRecord(double wall_time, long step, const std::vector<std::pair<std::string, double>>& scalars) {
  std::string event = EventStart(wall_time);
  PutVarint(2 << 3 | 0, &event);  // step: int64
  PutVarint(static_cast<std::uint64_t>(step), &event);
  std::string summary;
  for (const auto& [tag, value] : scalars) {
    std::string v;
    PutBytesField(1, tag, &v);  // Summary.Value.tag
    PutVarint(2 << 3 | 5, &v);  // Summary.Value.simple_value: float
    const float f = static_cast<float>(value);
    std::uint32_t bits = 0;
    std::memcpy(&bits, &f, sizeof bits);
    PutFixed32(bits, &v);
    PutBytesField(1, v, &summary);  // Summary.value
  }
  PutBytesField(5, summary, &event);  // Event.summary
  return Record(event);
}

Status ReadEventFile(const std::string& path, std::string_view text, long last_step, std::vector<EventScalar>* scalars,
                     std::string* kept) {
  scalars->clear();
  kept->clear();
  std::size_t at = 0;
  long previous_step = std::numeric_limits<long>::min();
  auto bad = [&](std::size_t where, const std::string& what) {
    return Status::InvalidArgument(fmt::format("{}: the record at byte {}: {}", PrintableText(path), where, what));
  };
  for (int index = 0; text.size() - at >= 12; ++index) {
    const std::uint64_t length = GetFixed(text, at, 8);
    if (static_cast<std::uint32_t>(GetFixed(text, at + 8, 4)) != MaskedCrc32c(text.substr(at, 8)))
      return bad(at, "its length's checksum does not match");
    if (length > text.size() - at - 12 || text.size() - at - 12 - length < 4) break;  // cut short at the end
    const std::string_view event = text.substr(at + 12, length);
    if (static_cast<std::uint32_t>(GetFixed(text, at + 12 + length, 4)) != MaskedCrc32c(event))
      return bad(at, "its checksum does not match");
    FieldReader fields(event);
    int field = 0, type = 0;
    std::uint64_t value = 0;
    std::string_view bytes;
    double wall_time = 0;
    long step = 0;
    bool version = false;
    std::vector<EventScalar> found;
    while (fields.Next(&field, &type, &value, &bytes)) {
      if (field == 1 && type == 1) {
        std::memcpy(&wall_time, &value, sizeof wall_time);
      } else if (field == 2 && type == 0) {
        step = static_cast<long>(value);
      } else if (field == 3 && type == 2) {
        version = bytes.substr(0, 12) == "brain.Event:";
      } else if (field == 5 && type == 2) {
        FieldReader summary(bytes);
        std::string_view value_bytes;
        while (summary.Next(&field, &type, &value, &value_bytes)) {
          if (field != 1 || type != 2) continue;
          FieldReader v(value_bytes);
          EventScalar s;
          bool has_value = false;
          std::string_view tag;
          while (v.Next(&field, &type, &value, &tag)) {
            if (field == 1 && type == 2) s.tag = std::string(tag);
            if (field == 2 && type == 5) {
              const auto bits = static_cast<std::uint32_t>(value);
              std::memcpy(&s.value, &bits, sizeof s.value);
              has_value = true;
            }
          }
          if (!v.ok()) return bad(at, "a summary value is malformed");
          if (has_value) found.push_back(std::move(s));
        }
        if (!summary.ok()) return bad(at, "its summary is malformed");
      }
    }
    if (!fields.ok()) return bad(at, "not an event");
    if (index == 0 && !version) return bad(at, "the first event does not name the file version");
    if (index > 0) {
      if (step < previous_step) return bad(at, fmt::format("step {} after step {}", step, previous_step));
      if (step > last_step) break;
      previous_step = step;
    }
    for (EventScalar& s : found) {
      s.wall_time = wall_time;
      s.step = step;
      scalars->push_back(std::move(s));
    }
    kept->append(text.substr(at, 12 + length + 4));
    at += 12 + length + 4;
  }
  return Status::Ok();
}

}  // namespace bpql::deep
