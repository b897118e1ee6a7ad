#include "bpql/io/petsc_binary.hpp"

#include <fmt/format.h>

#include <algorithm>
#include <climits>
#include <cmath>
#include <cstring>
#include <filesystem>
#include <limits>
#include <memory>
#include <ostream>
#include <sstream>

#include "bpql/support/memory.hpp"

namespace bpql {

namespace {

int Width(PetscIntBits bits) { return bits == PetscIntBits::k64 ? 8 : 4; }

// Big-endian PetscInt of `width` bytes at `offset` (the caller has checked the length).
std::int64_t IntAt(std::string_view bytes, std::uint64_t offset, int width) {
  const auto* p = reinterpret_cast<const unsigned char*>(bytes.data() + offset);
  if (width == 4) {
    const std::uint32_t u = (std::uint32_t{p[0]} << 24) | (std::uint32_t{p[1]} << 16) | (std::uint32_t{p[2]} << 8) | p[3];
    return static_cast<std::int32_t>(u);
  }
  std::uint64_t u = 0;
  for (int k = 0; k < 8; ++k) u = (u << 8) | p[k];
  return static_cast<std::int64_t>(u);
}

double DoubleAt(std::string_view bytes, std::uint64_t offset) {
  const std::int64_t bits = IntAt(bytes, offset, 8);
  double value;
  std::memcpy(&value, &bits, sizeof value);
  return value;
}

// What the four header PetscInts say at one width, and whether the file's length fits them.
struct Header {
  int width = 4;
  bool class_id = false;  // the first PetscInt is MAT_FILE_CLASSID
  std::int64_t first = 0, rows = 0, cols = 0, nz = 0;
  std::string problem;    // why the file does not fit this width (empty: it fits)
};

Header ReadHeader(std::string_view bytes, int width) {
  Header h;
  h.width = width;
  const std::uint64_t size = bytes.size();
  if (size < static_cast<std::uint64_t>(4 * width)) {
    h.problem = fmt::format("{} bytes are shorter than a header ({} bytes at {}-bit PetscInt)", size, 4 * width,
                            8 * width);
    if (size >= static_cast<std::uint64_t>(width)) h.class_id = IntAt(bytes, 0, width) == kPetscMatClassId;
    return h;
  }
  h.first = IntAt(bytes, 0, width);
  h.class_id = h.first == kPetscMatClassId;
  h.rows = IntAt(bytes, width, width);
  h.cols = IntAt(bytes, 2 * width, width);
  h.nz = IntAt(bytes, 3 * width, width);
  const std::string at = fmt::format(" ({}-bit PetscInt)", 8 * width);
  if (h.rows < 0) h.problem = fmt::format("header: rows {} is negative{}", h.rows, at);
  else if (h.cols < 0) h.problem = fmt::format("header: cols {} is negative{}", h.cols, at);
  else if (h.nz < -1) h.problem = fmt::format("header: nonzeros {} is negative{}", h.nz, at);
  if (!h.problem.empty()) return h;
  // The length the header implies, with overflow checked: a header claiming 10^12 nonzeros
  // (or 2^62) is refused here, by the file's length, before anything is sized from it.
  const auto w = static_cast<std::uint64_t>(width);
  std::uint64_t expected = 0, part = 0;
  bool overflow = false;
  if (h.nz == -1) {
    overflow = __builtin_mul_overflow(static_cast<std::uint64_t>(h.rows), static_cast<std::uint64_t>(h.cols), &part) ||
               __builtin_mul_overflow(part, std::uint64_t{8}, &part) || __builtin_add_overflow(part, 4 * w, &expected);
  } else {
    std::uint64_t values = 0;
    overflow = __builtin_mul_overflow(static_cast<std::uint64_t>(h.rows), w, &part) ||
               __builtin_mul_overflow(static_cast<std::uint64_t>(h.nz), w + 8, &values) ||
               __builtin_add_overflow(part, values, &part) || __builtin_add_overflow(part, 4 * w, &expected);
  }
  if (overflow) expected = std::numeric_limits<std::uint64_t>::max();
  if (expected != size) {
    const auto implied = static_cast<double>(expected);
    h.problem = h.nz == -1
                    ? fmt::format("{} bytes, but the dense header ({} x {}, {}-bit PetscInt) implies {:.17g}: {}", size,
                                  h.rows, h.cols, 8 * width, implied, expected > size ? "truncated" : "trailing bytes")
                    : fmt::format("{} bytes, but the header ({} x {}, {} nonzeros, {}-bit PetscInt) implies {:.17g}: {}",
                                  size, h.rows, h.cols, h.nz, 8 * width, implied,
                                  expected > size ? "truncated" : "trailing bytes");
  }
  return h;
}

// Picks the file's width: the one whose class id and length fit; refuses ambiguity.
Status ChooseHeader(std::string_view bytes, const std::string& source, Header* header) {
  const Header h32 = ReadHeader(bytes, 4), h64 = ReadHeader(bytes, 8);
  const bool fits32 = h32.class_id && h32.problem.empty(), fits64 = h64.class_id && h64.problem.empty();
  if (fits32 && fits64)
    return Status::InvalidArgument(fmt::format(
        "{}: ambiguous: the header and length fit both 32-bit and 64-bit PetscInt ({} x {} and {} x {}); "
        "rewrite it with the other width",
        source, h32.rows, h32.cols, h64.rows, h64.cols));
  if (fits32 || fits64) {
    *header = fits32 ? h32 : h64;
    return Status::Ok();
  }
  if (h64.class_id) return Status::InvalidArgument(fmt::format("{}: {}", source, h64.problem));
  if (h32.class_id) return Status::InvalidArgument(fmt::format("{}: {}", source, h32.problem));
  if (bytes.size() < 4)
    return Status::InvalidArgument(fmt::format("{}: {} bytes: not a PETSc binary Mat file (no class id)", source,
                                               bytes.size()));
  const std::int64_t id32 = IntAt(bytes, 0, 4);
  const std::int64_t id64 = bytes.size() >= 8 ? IntAt(bytes, 0, 8) : 0;
  if (id32 == kPetscVecClassId || id64 == kPetscVecClassId)
    return Status::InvalidArgument(fmt::format("{}: class id {}: a PETSc Vec file, not a Mat", source, kPetscVecClassId));
  return Status::InvalidArgument(fmt::format(
      "{}: class id: the first PetscInt is {} (32-bit) / {} (64-bit), not MAT_FILE_CLASSID {}: not a PETSc binary Mat",
      source, id32, id64, kPetscMatClassId));
}

MemoryEstimate ParsedMatrixMemory(const Header& h, const std::string& source) {
  const double entries = h.nz == -1 ? static_cast<double>(h.rows) * static_cast<double>(h.cols)
                                    : static_cast<double>(h.nz);
  MemoryEstimate e;
  e.bytes = SaturatedBytes(8.0 * (static_cast<double>(h.rows) + 1.0) + 16.0 * entries);
  e.breakdown = fmt::format("reading {}: {} x {}, {:.4g} entries", source, h.rows, h.cols, entries);
  return e;
}

Status ParseWithHeader(std::string_view bytes, const std::string& source, const Header& h, PetscBinaryMatrix* out) {
  PetscBinaryMatrix m;
  m.rows = h.rows;
  m.cols = h.cols;
  m.int_bits = h.width == 8 ? PetscIntBits::k64 : PetscIntBits::k32;
  const std::uint64_t w = h.width;
  std::uint64_t offset = 4 * w;
  m.row_starts.assign(static_cast<std::size_t>(h.rows) + 1, 0);
  if (h.nz == -1) {
    m.dense_form = true;
    const std::size_t total = static_cast<std::size_t>(h.rows) * static_cast<std::size_t>(h.cols);
    m.columns.resize(total);
    m.values.resize(total);
    for (std::int64_t r = 0; r < h.rows; ++r) {
      m.row_starts[r + 1] = (r + 1) * h.cols;
      for (std::int64_t c = 0; c < h.cols; ++c) {
        const std::size_t k = static_cast<std::size_t>(r * h.cols + c);
        m.columns[k] = c;
        m.values[k] = DoubleAt(bytes, offset);
        offset += 8;
        if (!std::isfinite(m.values[k]))
          return Status::InvalidArgument(
              fmt::format("{}: row {}, column {}: value {} is not finite", source, r, c, m.values[k]));
      }
    }
    *out = std::move(m);
    return Status::Ok();
  }
  for (std::int64_t r = 0; r < h.rows; ++r) {
    const std::int64_t count = IntAt(bytes, offset, h.width);
    offset += w;
    if (count < 0)
      return Status::InvalidArgument(fmt::format("{}: row {}: entry count {} is negative", source, r, count));
    if (count > h.cols)
      return Status::InvalidArgument(
          fmt::format("{}: row {}: entry count {} is more than the {} columns", source, r, count, h.cols));
    if (count > h.nz - m.row_starts[r])
      return Status::InvalidArgument(fmt::format(
          "{}: row {}: the row entry counts add up to more than the header's {} nonzeros", source, r, h.nz));
    m.row_starts[r + 1] = m.row_starts[r] + count;
  }
  if (m.row_starts[h.rows] != h.nz)
    return Status::InvalidArgument(fmt::format("{}: the row entry counts add up to {}, not the header's {} nonzeros",
                                               source, m.row_starts[h.rows], h.nz));
  m.columns.resize(static_cast<std::size_t>(h.nz));
  m.values.resize(static_cast<std::size_t>(h.nz));
  const std::uint64_t values_at = offset + static_cast<std::uint64_t>(h.nz) * w;
  for (std::int64_t r = 0; r < h.rows; ++r) {
    for (std::int64_t k = m.row_starts[r]; k < m.row_starts[r + 1]; ++k) {
      const std::int64_t c = IntAt(bytes, offset + static_cast<std::uint64_t>(k) * w, h.width);
      if (c < 0 || c >= h.cols)
        return Status::InvalidArgument(fmt::format("{}: row {}, entry {}: column {} is out of range 0..{}", source, r,
                                                   k - m.row_starts[r], c, h.cols - 1));
      if (k > m.row_starts[r] && c <= m.columns[k - 1])
        return Status::InvalidArgument(fmt::format(
            "{}: row {}, entry {}: column {} after column {} (column indices must increase within a row)", source, r,
            k - m.row_starts[r], c, m.columns[k - 1]));
      m.columns[k] = c;
      const double v = DoubleAt(bytes, values_at + static_cast<std::uint64_t>(k) * 8);
      if (!std::isfinite(v))
        return Status::InvalidArgument(fmt::format("{}: row {}, column {}: value {} is not finite", source, r, c, v));
      m.values[k] = v;
    }
  }
  *out = std::move(m);
  return Status::Ok();
}

// Big-endian output through a small buffer.
class BigEndianWriter {
 public:
  BigEndianWriter(std::ostream& out, int width) : out_(out), width_(width) {}
  ~BigEndianWriter() { Flush(); }
  void Int(std::int64_t value) {
    const auto u = static_cast<std::uint64_t>(value);
    for (int k = width_ - 1; k >= 0; --k) Byte(static_cast<unsigned char>(u >> (8 * k)));
  }
  void Double(double value) {
    std::uint64_t u;
    std::memcpy(&u, &value, sizeof u);
    for (int k = 7; k >= 0; --k) Byte(static_cast<unsigned char>(u >> (8 * k)));
  }
  void Flush() {
    out_.write(buffer_, used_);
    used_ = 0;
  }

 private:
  void Byte(unsigned char b) {
    buffer_[used_++] = static_cast<char>(b);
    if (used_ == sizeof buffer_) Flush();
  }
  std::ostream& out_;
  int width_;
  char buffer_[1 << 16];
  std::streamsize used_ = 0;
};

Status CheckFits(PetscIntBits bits, std::int64_t rows, std::int64_t cols, std::int64_t nz, const std::string& what) {
  if (bits == PetscIntBits::k32 && std::max({rows, cols, nz}) > std::numeric_limits<std::int32_t>::max())
    return Status::InvalidArgument(fmt::format(
        "{}: {} x {} with {} nonzeros does not fit 32-bit PetscInt (largest 2147483647): write 64-bit indices", what,
        rows, cols, nz));
  return Status::Ok();
}

}  // namespace

Status ParsePetscBinaryMatrix(std::string_view bytes, const std::string& source, std::uint64_t memory_limit_bytes,
                              PetscBinaryMatrix* matrix) {
  Header h;
  BPQL_RETURN_IF_ERROR(ChooseHeader(bytes, source, &h));
  BPQL_RETURN_IF_ERROR(ParsedMatrixMemory(h, source).Check(memory_limit_bytes));
  return ParseWithHeader(bytes, source, h, matrix);
}

Status ReadPetscBinaryMatrix(const std::string& path, std::uint64_t memory_limit_bytes, PetscBinaryMatrix* matrix) {
  std::string bytes;
  BPQL_RETURN_IF_ERROR(ReadRegularFile(path, &bytes));
  return ParsePetscBinaryMatrix(bytes, path, memory_limit_bytes, matrix);
}

Status PetscBinaryMatrixBytes(const PetscBinaryMatrix& matrix, std::string* bytes) {
  const std::int64_t nz = matrix.row_starts.empty() ? 0 : matrix.row_starts.back();
  BPQL_RETURN_IF_ERROR(CheckFits(matrix.int_bits, matrix.rows, matrix.cols, nz, "PETSc binary matrix"));
  std::ostringstream out;
  {
    BigEndianWriter w(out, Width(matrix.int_bits));
    w.Int(kPetscMatClassId);
    w.Int(matrix.rows);
    w.Int(matrix.cols);
    w.Int(nz);
    for (std::int64_t r = 0; r < matrix.rows; ++r) w.Int(matrix.row_starts[r + 1] - matrix.row_starts[r]);
    for (std::int64_t k = 0; k < nz; ++k) w.Int(matrix.columns[k]);
    for (std::int64_t k = 0; k < nz; ++k) w.Double(matrix.values[k]);
  }
  *bytes = std::move(out).str();
  return Status::Ok();
}

Status ParseMadupiteMode(const std::string& text, const std::string& option, MadupiteMode* mode) {
  std::string lower = text;
  std::transform(lower.begin(), lower.end(), lower.begin(), [](unsigned char c) { return std::tolower(c); });
  if (lower == "maxreward") *mode = MadupiteMode::kMaxReward;
  else if (lower == "mincost") *mode = MadupiteMode::kMinCost;
  else return Status::InvalidArgument(fmt::format("{}: '{}' is not maxreward or mincost", option, text));
  return Status::Ok();
}

Status ReadMadupiteMdp(const std::string& prob_path, const std::string& cost_path, MadupiteMode mode, double discount,
                       std::uint64_t memory_limit_bytes, FiniteMdp* mdp) {
  if (!(discount > 0.0 && discount < 1.0))
    return Status::InvalidArgument(fmt::format("--discount: {} is not in (0, 1)", discount));
  std::string prob_bytes, cost_bytes;
  BPQL_RETURN_IF_ERROR(ReadRegularFile(prob_path, &prob_bytes));
  BPQL_RETURN_IF_ERROR(ReadRegularFile(cost_path, &cost_bytes));
  Header hp, hg;
  BPQL_RETURN_IF_ERROR(ChooseHeader(prob_bytes, prob_path, &hp));
  BPQL_RETURN_IF_ERROR(ChooseHeader(cost_bytes, cost_path, &hg));
  // The shapes of madupite's layout, from the headers alone.
  if (hp.cols == 0 || hp.rows == 0 || hp.rows % hp.cols != 0)
    return Status::InvalidArgument(fmt::format(
        "{}: {} x {}: the transition tensor must be (n·m) x n (rows a positive multiple of the columns)", prob_path,
        hp.rows, hp.cols));
  const std::int64_t n = hp.cols, m = hp.rows / hp.cols;
  if (n > (1 << 30) || m > (1 << 30))
    return Status::InvalidArgument(
        fmt::format("{}: {} states and {} actions: more than 2^30", prob_path, n, m));
  const std::int64_t p_entries = hp.nz == -1 ? hp.rows * hp.cols : hp.nz;
  if (p_entries < hp.rows)
    return Status::InvalidArgument(fmt::format(
        "{}: {} nonzeros cannot give each of the {} (s, a) rows a law", prob_path, p_entries, hp.rows));
  if (p_entries > std::numeric_limits<int>::max())
    return Status::InvalidArgument(
        fmt::format("{}: {} nonzeros: more than a 32-bit sparse index holds", prob_path, p_entries));
  if (hg.rows != n || hg.cols != m)
    return Status::InvalidArgument(fmt::format(
        "{}: {} x {}: the stage costs must be n x m = {} x {} (from {})", cost_path, hg.rows, hg.cols, n, m, prob_path));
  // The whole MDP, estimated before any of it is allocated: both parsed matrices, the entry
  // list and the m sparse matrices it becomes (twice while they are built), the rewards.
  const double pe = static_cast<double>(p_entries), cells = static_cast<double>(n) * static_cast<double>(m);
  MemoryEstimate estimate;
  estimate.bytes = SaturatedBytes(static_cast<double>(ParsedMatrixMemory(hp, prob_path).bytes + ParsedMatrixMemory(hg, cost_path).bytes) +
                                  pe * (16.0 + 2.0 * 12.0) + 8.0 * static_cast<double>(m) * static_cast<double>(n + 1) +
                                  8.0 * cells + 8.0 * static_cast<double>(n));
  estimate.breakdown = fmt::format("reading madupite MDP {}: {} states, {} actions, {:.4g} transition entries",
                                   prob_path, n, m, pe);
  BPQL_RETURN_IF_ERROR(estimate.Check(memory_limit_bytes));
  PetscBinaryMatrix p, g;
  BPQL_RETURN_IF_ERROR(ParseWithHeader(prob_bytes, prob_path, hp, &p));
  prob_bytes = std::string();
  BPQL_RETURN_IF_ERROR(ParseWithHeader(cost_bytes, cost_path, hg, &g));
  cost_bytes = std::string();

  FiniteMdp out;
  out.name = fmt::format("madupite({}, {})", std::filesystem::path(prob_path).filename().string(),
                         std::filesystem::path(cost_path).filename().string());
  out.num_states = static_cast<int>(n);
  out.num_actions = static_cast<int>(m);
  out.discount = discount;
  std::vector<std::vector<Eigen::Triplet<double, int>>> triplets(m);
  for (std::int64_t r = 0; r < p.rows; ++r) {
    const int s = static_cast<int>(r / m), a = static_cast<int>(r % m);
    double sum = 0.0;
    for (std::int64_t k = p.row_starts[r]; k < p.row_starts[r + 1]; ++k) {
      const double v = p.values[k];
      if (v < 0.0)
        return Status::InvalidArgument(fmt::format("{}: row {} (s = {}, a = {}), column {}: probability {} is negative",
                                                   prob_path, r, s, a, p.columns[k], v));
      sum += v;
      if (v != 0.0) triplets[a].emplace_back(s, static_cast<int>(p.columns[k]), v);
    }
    if (std::abs(sum - 1.0) > kStochasticTolerance)
      return Status::InvalidArgument(fmt::format("{}: row {} (s = {}, a = {}): probabilities sum to {:.17g}, not 1 "
                                                 "(tolerance {:g})",
                                                 prob_path, r, s, a, sum, kStochasticTolerance));
  }
  p = PetscBinaryMatrix();
  out.transitions.assign(m, SparseRowMatrix(static_cast<int>(n), static_cast<int>(n)));
  for (std::int64_t a = 0; a < m; ++a) {
    out.transitions[a].setFromTriplets(triplets[a].begin(), triplets[a].end());
    out.transitions[a].makeCompressed();
    triplets[a] = {};
  }
  out.rewards = Eigen::MatrixXd::Zero(n, m);
  const double sign = mode == MadupiteMode::kMinCost ? -1.0 : 1.0;
  for (std::int64_t s = 0; s < n; ++s)
    for (std::int64_t k = g.row_starts[s]; k < g.row_starts[s + 1]; ++k)
      out.rewards(s, g.columns[k]) = sign * g.values[k];
  out.initial = Eigen::VectorXd::Constant(n, 1.0 / static_cast<double>(n));
  BPQL_RETURN_IF_ERROR(ValidateMdp(out, prob_path));
  *mdp = std::move(out);
  return Status::Ok();
}

MemoryEstimate EstimateMadupiteExport(const FiniteMdp& mdp, const AugmentedSpace& space, PetscIntBits int_bits) {
  const auto j = static_cast<double>(space.size());
  const double n = mdp.num_states, m = mdp.num_actions;
  double row_entries = 0.0;  // sum over (s, a) of the successors of row s of P_a
  for (int a = 0; a < mdp.num_actions; ++a) row_entries += static_cast<double>(mdp.transitions[a].nonZeros());
  // Every augmented (s̄, a) has the successors of (s, a_1): each (s, a_1) appears m^d / m
  // times among the windows (every window when d = 0), times the m actions.
  const double windows = static_cast<double>(space.num_windows());
  const double nz = space.delay() == 0 ? row_entries : row_entries * windows;
  const double w = Width(int_bits);
  MemoryEstimate e;
  e.bytes = SaturatedBytes(8.0 * j * n + 8.0 * j * m + 4.0 * w + j * m * w + nz * (w + 8.0) +
                           4.0 * w + j * w + j * m * (w + 8.0));
  e.breakdown = fmt::format("exporting the augmented MDP for madupite: {:.4g} states, {:.4g} transition entries", j, nz);
  return e;
}

Status StageMadupiteFiles(StagedOutputs* outputs, const std::string& prob_path, const std::string& cost_path,
                          const FiniteMdp& mdp, const AugmentedSpace& space, MadupiteMode mode, PetscIntBits int_bits,
                          std::uint64_t memory_limit_bytes) {
  BPQL_RETURN_IF_ERROR(EstimateMadupiteExport(mdp, space, int_bits).Check(memory_limit_bytes));
  const std::int64_t j = space.size(), m = mdp.num_actions;
  std::int64_t nz = 0;
  for (std::int64_t x = 0; x < j; ++x) {
    const int s = space.StateOf(x);
    const std::int64_t window = space.WindowOf(x);
    for (int a = 0; a < m; ++a) {
      const auto& p = mdp.P(space.EffectiveAction(window, a));
      nz += p.outerIndexPtr()[s + 1] - p.outerIndexPtr()[s];
    }
  }
  BPQL_RETURN_IF_ERROR(CheckFits(int_bits, j * m, j, nz, prob_path));
  BPQL_RETURN_IF_ERROR(CheckFits(int_bits, j, m, j * m, cost_path));
  const int width = Width(int_bits);
  // The writers may run at Commit (standard output, special files), so they hold what they
  // read by value, or the caller's `mdp`, which outlives Commit (see the contract).
  const FiniteMdp* model = &mdp;
  const AugmentedSpace aug = space;
  // P̄, streamed: rows s̄·m + a in order, each the successors of (s, a_1) in the window that
  // appends a. Column s'·m^d + next window increases with s' (Eigen keeps rows sorted).
  auto for_each_row = [model, aug, m, j](auto&& visit) {
    for (std::int64_t x = 0; x < j; ++x) {
      const int s = aug.StateOf(x);
      const std::int64_t window = aug.WindowOf(x);
      for (int a = 0; a < m; ++a) visit(s, model->P(aug.EffectiveAction(window, a)), aug.NextWindow(window, a));
    }
  };
  BPQL_RETURN_IF_ERROR(outputs->Stage(prob_path, [for_each_row, aug, width, j, m, nz](std::ostream& out) {
    BigEndianWriter w(out, width);
    w.Int(kPetscMatClassId);
    w.Int(j * m);
    w.Int(j);
    w.Int(nz);
    for_each_row([&w](int s, const SparseRowMatrix& p, std::int64_t) {
      w.Int(p.outerIndexPtr()[s + 1] - p.outerIndexPtr()[s]);
    });
    for_each_row([&w, &aug](int s, const SparseRowMatrix& p, std::int64_t next) {
      for (SparseRowMatrix::InnerIterator it(p, s); it; ++it) w.Int(aug.Index(static_cast<int>(it.col()), next));
    });
    for_each_row([&w](int s, const SparseRowMatrix& p, std::int64_t) {
      for (SparseRowMatrix::InnerIterator it(p, s); it; ++it) w.Double(it.value());
    });
  }));
  auto rewards = std::make_shared<const RowMatrix>(AugmentedRewards(mdp, BeliefMatrix(mdp, space)));
  const double sign = mode == MadupiteMode::kMinCost ? -1.0 : 1.0;
  return outputs->Stage(cost_path, [rewards, sign, width, j, m](std::ostream& out) {
    BigEndianWriter w(out, width);
    w.Int(kPetscMatClassId);
    w.Int(j);
    w.Int(m);
    w.Int(j * m);
    for (std::int64_t x = 0; x < j; ++x) w.Int(m);
    for (std::int64_t x = 0; x < j; ++x)
      for (std::int64_t a = 0; a < m; ++a) w.Int(a);
    for (std::int64_t x = 0; x < j; ++x)
      for (std::int64_t a = 0; a < m; ++a) w.Double(sign * (*rewards)(x, a));
  });
}

}  // namespace bpql
