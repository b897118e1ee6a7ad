// PETSc's binary Mat format, read and written without PETSc, and madupite's two-file MDP
// layout on top of it (docs/madupite.md).
//
// A PETSc binary Mat file (what MatView writes to a binary viewer and MatLoad reads) is
// big-endian throughout: four PetscInts [MAT_FILE_CLASSID = 1211216, rows, cols, nz], then
//  - the AIJ form (nz >= 0): rows PetscInts (the entries of each row), nz PetscInts (the
//    column indices, row by row) and nz doubles (the values, in the same order). PETSc writes
//    a dense matrix this way too, with every entry stored (nz = rows·cols);
//  - the dense form (nz = -1, MATRIX_BINARY_FORMAT_DENSE, PETSc's native dense viewer
//    format): rows·cols doubles, row by row.
// A PetscInt is 32 bits in a default PETSc build (madupite's) and 64 bits in a 64-bit-index
// build (Debian's petsc64, where even the class id is 64 bits). The width is detected from the
// header: the class id is found at one width only, and the file's length must then equal
// exactly what the header's sizes and counts imply at that width. A file that fits both
// widths is refused as ambiguous, one that fits neither names the first entry that does not.
//
// madupite (github.com/madupite/madupite) stores an MDP as two such files: the transition
// tensor P, an (n·m) x n matrix whose row s·m + a is the law of the next state after action
// a in state s (Matrix::fromFile with MatrixCategory::Dynamics: n = cols, m = rows / n), and
// the stage cost matrix g, n x m (MatrixCategory::Cost; dense). The discount is not in the
// files (madupite's -discount_factor), nor is the sign: -mode MAXREWARD maximises g as a
// reward, -mode MINCOST minimises it as a cost.
#pragma once

#include <cstdint>
#include <string>
#include <string_view>
#include <vector>

#include "bpql/delay/augmented.hpp"
#include "bpql/mdp/mdp.hpp"
#include "bpql/support/file_io.hpp"
#include "bpql/support/status.hpp"

namespace bpql {

/// MAT_FILE_CLASSID of petscmat.h: the first PetscInt of every binary Mat file.
inline constexpr std::int64_t kPetscMatClassId = 1211216;
/// VEC_FILE_CLASSID: a binary Vec file, named in the message when given for a Mat.
inline constexpr std::int64_t kPetscVecClassId = 1211214;

/// The width of PetscInt in a file: 4 bytes (a default PETSc build) or 8 (64-bit indices).
enum class PetscIntBits { k32 = 32, k64 = 64 };

/// A matrix of a PETSc binary file in compressed rows: row r holds the entries
/// [row_starts[r], row_starts[r + 1]) of `columns` and `values`. Read from the dense form, it
/// has every entry of every row (zeros included), as PETSc's AIJ form of a dense matrix does.
struct PetscBinaryMatrix {
  std::int64_t rows = 0, cols = 0;
  std::vector<std::int64_t> row_starts;  // rows + 1
  std::vector<std::int64_t> columns;
  std::vector<double> values;
  PetscIntBits int_bits = PetscIntBits::k32;  // the file's width (reading), or the one to write
  bool dense_form = false;                    // read from nz = -1
};

/// Parses the bytes of a PETSc binary Mat file; `source` (the file name) begins every message.
/// InvalidArgument, one line naming `source` and the offending entry, for: a file shorter
/// than a header, no Mat class id at either width (a Vec's is named), a header that fits both
/// widths, negative rows, cols or nz (other than nz = -1), a length that is not what the header
/// implies (truncated or trailing bytes, checked before anything is allocated), a negative row
/// count, row counts that do not add up to nz or exceed cols, a column index out of 0..cols-1
/// or not increasing within its row, a non-finite value. ResourceExhausted when the parsed
/// matrix would exceed `memory_limit_bytes` (0: the available memory), estimated first.
[[nodiscard]] Status ParsePetscBinaryMatrix(std::string_view bytes, const std::string& source,
                                            std::uint64_t memory_limit_bytes, PetscBinaryMatrix* matrix);
/// ReadRegularFile (its size cap, its refusals of folders and devices) then ParsePetscBinaryMatrix.
[[nodiscard]] Status ReadPetscBinaryMatrix(const std::string& path, std::uint64_t memory_limit_bytes,
                                           PetscBinaryMatrix* matrix);

/// The AIJ-form bytes of `matrix` at matrix.int_bits (the inverse of ParsePetscBinaryMatrix for
/// an AIJ file: parse, then write, gives the same bytes). InvalidArgument when a size, a count
/// or nz does not fit a 32-bit PetscInt (the message says to write 64-bit indices).
[[nodiscard]] Status PetscBinaryMatrixBytes(const PetscBinaryMatrix& matrix, std::string* bytes);

/// madupite's -mode: the files' g is a reward to maximise or a cost to minimise (g = -R).
enum class MadupiteMode { kMaxReward, kMinCost };
/// "maxreward" / "mincost" (either case, as madupite's MAXREWARD / MINCOST); InvalidArgument
/// naming `option` otherwise.
[[nodiscard]] Status ParseMadupiteMode(const std::string& text, const std::string& option, MadupiteMode* mode);

/// Reads madupite's two files as a FiniteMdp with discount `discount` (the files carry none)
/// and the uniform initial law (nor that), named "madupite(P file name, g file name)":
/// n = cols of P, m = rows of P / n, g must be n x m, rewards R = g (kMaxReward) or -g (kMinCost). Entries of P that are exactly 0 are left out
/// (a zero probability is no successor; PETSc's dense form stores them). Every refusal of
/// ParsePetscBinaryMatrix, and InvalidArgument naming the file for: rows of P not a multiple
/// of its cols, fewer entries than rows (a row without a law), n or m above 2^30, g not
/// n x m, a negative probability (its row, state, action and column), a row of P whose sum is
/// not 1 within kStochasticTolerance, a discount outside (0, 1). The memory of the whole MDP
/// is estimated and checked against `memory_limit_bytes` (0: available memory) from the
/// headers, before any of it is allocated.
[[nodiscard]] Status ReadMadupiteMdp(const std::string& prob_path, const std::string& cost_path, MadupiteMode mode,
                                     double discount, std::uint64_t memory_limit_bytes, FiniteMdp* mdp);

/// Memory (and disk) that writing the augmented MDP of `space` in madupite's layout takes:
/// the belief B (j x n) and R̄ (j x m) it is built from, and the two files' bytes.
MemoryEstimate EstimateMadupiteExport(const FiniteMdp& mdp, const AugmentedSpace& space, PetscIntBits int_bits);

/// Stages, in `outputs`, madupite's two files of the augmented MDP of `space` (the CDMDP with
/// delay space.delay(); j = n·m^d states, m actions; with d = 0 the MDP itself): `prob_path`,
/// P̄ as a (j·m) x j AIJ matrix, row s̄·m + a the law of the next augmented state
/// (s', a_2..a_d, a) with P_{a_1}(s, s'), columns increasing; and `cost_path`, R̄ = B R as a
/// j x m matrix in PETSc's AIJ form of a dense matrix (every entry), negated for kMinCost. The
/// optimum madupite finds for it (-discount_factor γ) is the optimal augmented value V̄* of
/// this toolkit (bpql::OptimalAugmentedPolicy). P̄ is written row by row as it is streamed, so
/// only B and R̄ are held. Checks EstimateMadupiteExport against `memory_limit_bytes` first;
/// InvalidArgument when 32-bit indices cannot hold j·m rows or the entry count. `mdp` must stay
/// alive until outputs->Commit() (the transitions are streamed from it).
[[nodiscard]] Status StageMadupiteFiles(StagedOutputs* outputs, const std::string& prob_path,
                                        const std::string& cost_path, const FiniteMdp& mdp,
                                        const AugmentedSpace& space, MadupiteMode mode, PetscIntBits int_bits,
                                        std::uint64_t memory_limit_bytes);

}  // namespace bpql
