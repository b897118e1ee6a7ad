// bpql::ReadPetscBinaryMatrix and bpql::ReadMadupiteMdp on mutated PETSc binary Mat files.
// An accepted matrix must be well-formed compressed rows and, in the AIJ form, written back to
// the same bytes; read as madupite's transition file beside a fixed cost file, an accepted MDP
// must pass ValidateMdp.
#include <cmath>

#include "bpql/io/petsc_binary.hpp"
#include "fuzz_common.hpp"

namespace bpql::fuzz {

namespace {

// madupite's P for n = 2 states and m = 2 actions: row s·m + a is the law after a in s.
PetscBinaryMatrix TwoStateTransitions(PetscIntBits bits) {
  PetscBinaryMatrix p;
  p.rows = 4;
  p.cols = 2;
  p.row_starts = {0, 2, 3, 5, 6};
  p.columns = {0, 1, 1, 0, 1, 0};
  p.values = {0.25, 0.75, 1.0, 0.5, 0.5, 1.0};
  p.int_bits = bits;
  return p;
}

// g: 2 x 2, every entry stored (PETSc's AIJ form of a dense matrix).
PetscBinaryMatrix TwoStateCosts() {
  PetscBinaryMatrix g;
  g.rows = 2;
  g.cols = 2;
  g.row_starts = {0, 2, 4};
  g.columns = {0, 1, 0, 1};
  g.values = {1.0, -0.5, 0.0, 2.0};
  return g;
}

std::string Bytes(const PetscBinaryMatrix& matrix) {
  std::string bytes;
  if (!PetscBinaryMatrixBytes(matrix, &bytes).ok()) FailProperty("a seed matrix cannot be written");
  return bytes;
}

const std::string& CostPath() {
  static const std::string path = WriteInput("g.petsc", Bytes(TwoStateCosts()));
  return path;
}

constexpr std::uint64_t kMemoryLimit = 64u << 20;  // bounds what a mutated header may ask for

}  // namespace

std::vector<std::string> Seeds() {
  return {Bytes(TwoStateTransitions(PetscIntBits::k32)), Bytes(TwoStateTransitions(PetscIntBits::k64)),
          Bytes(TwoStateCosts())};
}

}  // namespace bpql::fuzz

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  using namespace bpql;
  const std::string path = fuzz::WriteInput("P.petsc", data, size);
  PetscBinaryMatrix matrix;
  const Status status = ReadPetscBinaryMatrix(path, fuzz::kMemoryLimit, &matrix);
  fuzz::CheckReaderStatus(status, path);
  if (status.ok()) {
    if (matrix.rows < 0 || matrix.cols < 0 || matrix.row_starts.size() != static_cast<std::size_t>(matrix.rows) + 1 ||
        matrix.row_starts.front() != 0 || matrix.row_starts.back() != static_cast<std::int64_t>(matrix.columns.size()) ||
        matrix.columns.size() != matrix.values.size())
      fuzz::FailProperty("accepted a matrix whose rows do not add up");
    for (std::int64_t r = 0; r < matrix.rows; ++r)
      for (std::int64_t e = matrix.row_starts[r]; e < matrix.row_starts[r + 1]; ++e) {
        if (matrix.columns[e] < 0 || matrix.columns[e] >= matrix.cols) fuzz::FailProperty("accepted a column out of range");
        if (e > matrix.row_starts[r] && matrix.columns[e] <= matrix.columns[e - 1])
          fuzz::FailProperty("accepted columns that do not increase within a row");
        if (!std::isfinite(matrix.values[e])) fuzz::FailProperty("accepted a non-finite value");
      }
    if (!matrix.dense_form) {
      std::string again;
      if (!PetscBinaryMatrixBytes(matrix, &again).ok() || again != fuzz::ReadBack(path))
        fuzz::FailProperty("an accepted AIJ file is not written back to the same bytes");
    }
  }
  // The same bytes as madupite's transition file. Checked here, not counted by
  // CheckReaderStatus (the driver counts one answer per input); a refusal may name either
  // file, so it must name the folder that holds both.
  FiniteMdp mdp;
  const Status madupite = ReadMadupiteMdp(path, fuzz::CostPath(), MadupiteMode::kMinCost, 0.9, fuzz::kMemoryLimit, &mdp);
  if (!madupite.ok()) {
    const std::string& m = madupite.message();
    if (m.find('\n') != std::string::npos || m.find(fuzz::WorkDir()) == std::string::npos)
      fuzz::FailProperty("a madupite refusal must be one line naming a file; got: " + m);
  } else if (!ValidateMdp(mdp, path).ok()) {
    fuzz::FailProperty("accepted an MDP that ValidateMdp refuses");
  }
  return 0;
}
