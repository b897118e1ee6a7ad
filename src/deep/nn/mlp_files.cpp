// The network's file format (BPQLMLP1): Save/Load to streams and checksummed files.
#include "bpql/deep/nn/mlp.hpp"

#include <cstring>
#include <filesystem>
#include <fstream>
#include <istream>
#include <ostream>

#include <fmt/format.h>

#include "bpql/deep/io/run_folder.hpp"
#include "nn/raw_io.hpp"

namespace bpql::deep {

using raw_io::FirstNonFinite;
using raw_io::ReadRaw;
using raw_io::WriteRaw;

namespace {
constexpr char kMlpMagic[8] = {'B', 'P', 'Q', 'L', 'M', 'L', 'P', '1'};
}  // namespace

Status Mlp::Save(std::ostream& out) const {
  // A network that has diverged is never written over a good one.
  if (const Eigen::Index bad = FirstNonFinite(params_); bad >= 0)
    return Status::NonFinite(fmt::format("network: parameter {} is {}", bad, params_[bad]));
  WriteRaw(out, kMlpMagic, 8);
  const std::int32_t n = static_cast<std::int32_t>(sizes_.size());
  WriteRaw(out, &n, 1);
  for (int s : sizes_) {
    const std::int32_t v = s;
    WriteRaw(out, &v, 1);
  }
  WriteRaw(out, params_.data(), static_cast<std::size_t>(params_.size()));
  return out ? Status::Ok() : Status::IoError("network: write failed");
}

Status Mlp::Load(std::istream& in, std::uint64_t max_bytes) {
  char magic[8];
  if (!ReadRaw(in, magic, 8) || std::memcmp(magic, kMlpMagic, 8) != 0)
    return Status::InvalidArgument("network: not a BPQLMLP1 file");
  std::int32_t n = 0;
  if (!ReadRaw(in, &n, 1) || n < 2 || n > 64) return Status::InvalidArgument("network: bad layer count");
  std::vector<int> sizes(static_cast<std::size_t>(n));
  for (auto& s : sizes) {
    std::int32_t v = 0;
    if (!ReadRaw(in, &v, 1) || v <= 0 || v > (1 << 20))
      return Status::InvalidArgument("network: bad layer size");
    s = v;
  }
  if (Status fits = CheckSizes(sizes); !fits.ok()) return Status::InvalidArgument("network: " + fits.message());
  // The parameter count from the sizes, in 64 bits, checked against what the file can hold
  // before anything is allocated from it.
  std::uint64_t count = 0;
  for (std::size_t l = 0; l + 1 < sizes.size(); ++l)
    count += static_cast<std::uint64_t>(sizes[l + 1]) * static_cast<std::uint64_t>(sizes[l]) + static_cast<std::uint64_t>(sizes[l + 1]);
  const std::uint64_t header = 12 + 4 * sizes.size();
  if (count > static_cast<std::uint64_t>(std::numeric_limits<int>::max()) || count * sizeof(float) + header > max_bytes)
    return Status::InvalidArgument(fmt::format("network: its layer sizes need {} parameters, more than the file holds", count));
  Mlp loaded(sizes);
  loaded.threads_ = threads_;  // a setting of this network, not of the file
  if (!ReadRaw(in, loaded.params_.data(), static_cast<std::size_t>(loaded.params_.size())))
    return Status::InvalidArgument("network: file ends before the parameters do");
  if (const Eigen::Index bad = FirstNonFinite(loaded.params_); bad >= 0)
    return Status::InvalidArgument(fmt::format("network: parameter {} is {}", bad, loaded.params_[bad]));
  *this = std::move(loaded);
  return Status::Ok();
}

Status Mlp::SaveFile(const std::string& path) const {
  return WriteChecksummedFile(path, [this](std::ostream& out) { return Save(out); });
}

Status Mlp::LoadFile(const std::string& path) {
  std::uint64_t bytes = 0;
  {
    std::error_code ec;
    bytes = std::filesystem::file_size(path, ec);
    if (ec) bytes = 0;
  }
  return ReadChecksummedFile(path, [this, bytes](std::istream& in) { return Load(in, bytes); });
}

}  // namespace bpql::deep
