// StartPetscRuntime / StopPetscRuntime: PETSc's initialization around the petsc engine.
#include "bpql/verify/petsc_runtime.hpp"

#include <petscsys.h>
#include <petscvec.h>
#include <petscviewer.h>
#if BPQL_SLEPC
#include <slepcsys.h>
#endif

#include <fcntl.h>
#include <unistd.h>

#include <fmt/format.h>

#include <algorithm>
#include <cstdio>
#include <vector>

#include "bpql/verify/verify.hpp"

#include "verify/petsc_engine.hpp"
#include "verify/verify_engine.hpp"

namespace bpql {

namespace {
bool g_started_here = false;

// The split document's messages: rank 0 asks a rank for one array (kTagRequest: {which, 0},
// or {-1, outcome} at the end), the rank answers with its count of numbers (kTagCount) and
// then the numbers in chunks of at most kSplitChunkNumbers (kTagChunk).
constexpr int kTagRequest = 7301, kTagCount = 7302, kTagChunk = 7303;

// This rank's rows of array `which` of a split result: data, rows, numbers per row.
void SplitArray(const VerifyResult& r, int which, const double** data, std::int64_t* rows, int* width) {
  switch (which) {
    case VerifyResult::kSplitStationary:
      *data = r.stationary.distribution.data();
      *rows = r.stationary.distribution.size();
      *width = 1;
      return;
    case VerifyResult::kSplitValues:
      *data = r.augmented.values.data();
      *rows = r.augmented.values.size();
      *width = 1;
      return;
    default:
      *data = r.augmented.q.data();
      *rows = r.augmented.q.rows();
      *width = static_cast<int>(r.augmented.q.cols());
      return;
  }
}
}  // namespace

void PetscSplitRows(const VerifyResult& result, int which,
                    const std::function<void(const double* data, std::int64_t rows)>& piece) {
  const double* data = nullptr;
  std::int64_t rows = 0;
  int width = 1;
  SplitArray(result, which, &data, &rows, &width);
  const std::int64_t chunk_rows = std::max<std::int64_t>(1, kSplitChunkNumbers / width);
  for (std::int64_t at = 0; at < rows; at += chunk_rows) piece(data + at * width, std::min(chunk_rows, rows - at));
  std::vector<double> buffer;
  for (int rank = 1; rank < PetscRanks(); ++rank) {
    const std::int64_t request[2] = {which, 0};
    MPI_Send(request, 2, MPI_INT64_T, rank, kTagRequest, PETSC_COMM_WORLD);
    std::int64_t count = 0;
    MPI_Recv(&count, 1, MPI_INT64_T, rank, kTagCount, PETSC_COMM_WORLD, MPI_STATUS_IGNORE);
    const std::int64_t chunk = chunk_rows * width;
    buffer.resize(static_cast<std::size_t>(std::min(chunk, count)));
    for (std::int64_t at = 0; at < count; at += chunk) {
      const std::int64_t numbers = std::min(chunk, count - at);
      MPI_Recv(buffer.data(), static_cast<int>(numbers), MPI_DOUBLE, rank, kTagChunk, PETSC_COMM_WORLD,
               MPI_STATUS_IGNORE);
      piece(buffer.data(), numbers / width);
    }
  }
}

Status ServeSplitResult(const VerifyResult& result) {
  for (;;) {
    std::int64_t request[2] = {-1, 0};
    MPI_Recv(request, 2, MPI_INT64_T, 0, kTagRequest, PETSC_COMM_WORLD, MPI_STATUS_IGNORE);
    if (request[0] < 0) {
      const auto code = static_cast<StatusCode>(request[1]);
      return code == StatusCode::kOk ? Status::Ok() : Status(code, "reported by rank 0");
    }
    const double* data = nullptr;
    std::int64_t rows = 0;
    int width = 1;
    SplitArray(result, static_cast<int>(request[0]), &data, &rows, &width);
    const std::int64_t count = rows * width;
    MPI_Send(&count, 1, MPI_INT64_T, 0, kTagCount, PETSC_COMM_WORLD);
    const std::int64_t chunk = std::max<std::int64_t>(1, kSplitChunkNumbers / width) * width;
    for (std::int64_t at = 0; at < count; at += chunk)
      MPI_Send(data + at, static_cast<int>(std::min(chunk, count - at)), MPI_DOUBLE, 0, kTagChunk, PETSC_COMM_WORLD);
  }
}

void EndSplitResult(const Status& outcome) {
  const std::int64_t request[2] = {-1, static_cast<std::int64_t>(outcome.code())};
  for (int rank = 1; rank < PetscRanks(); ++rank)
    MPI_Send(request, 2, MPI_INT64_T, rank, kTagRequest, PETSC_COMM_WORLD);
}

Status WritePetscVectors(const VerifyResult& r, const std::string& dir,
                         std::vector<std::pair<std::string, std::string>>* files) {
  files->clear();
  const std::int64_t j = r.space.size(), m = r.space.num_actions();
  struct Item {
    const char* name;
    const double* data;
    std::int64_t local, global;
  };
  const Item items[] = {
      {"stationary", r.stationary.distribution.data(), r.stationary.distribution.size(), j},
      {"weights", r.weights.data(), r.weights.size(), j},
      {"augmented_values", r.augmented.values.data(), r.augmented.values.size(), j},
      {"augmented_q", r.augmented.q.data(), r.augmented.q.rows() * m, j * m},
  };
  long tag = static_cast<long>(::getpid());  // rank 0's: one temporary name for all ranks
  MPI_Bcast(&tag, 1, MPI_LONG, 0, PETSC_COMM_WORLD);
  Status status;
  for (const Item& item : items) {
    const std::string final_name = fmt::format("{}/{}.petsc", dir, item.name);
    const std::string temp = fmt::format("{}/.{}.petsc.tmp{}", dir, item.name, tag);
    files->emplace_back(temp, final_name);
    Vec v = nullptr;
    PetscViewer viewer = nullptr;
    // VecView is collective: every rank sees the same error code.
    PetscErrorCode error = VecCreateMPIWithArray(PETSC_COMM_WORLD, 1, static_cast<PetscInt>(item.local),
                                                 static_cast<PetscInt>(item.global), item.data, &v);
    if (error == 0) error = PetscViewerCreate(PETSC_COMM_WORLD, &viewer);
    if (error == 0) error = PetscViewerSetType(viewer, PETSCVIEWERBINARY);
    if (error == 0) error = PetscViewerFileSetMode(viewer, FILE_MODE_WRITE);
    if (error == 0) error = PetscViewerBinarySetSkipInfo(viewer, PETSC_TRUE);
    if (error == 0) error = PetscViewerFileSetName(viewer, temp.c_str());
    if (error == 0) error = VecView(v, viewer);
    PetscViewerDestroy(&viewer);
    VecDestroy(&v);
    if (error != 0) {
      status = Status::IoError(fmt::format("--petsc-out: cannot write {} (PETSc error {})", temp, static_cast<int>(error)));
      break;
    }
  }
  if (!status.ok()) {
    if (PetscRank() == 0) (void)CommitPetscVectors(*files, false);
    files->clear();
  }
  return status;
}

Status CommitPetscVectors(const std::vector<std::pair<std::string, std::string>>& files, bool keep) {
  Status status;
  for (const auto& [temp, final_name] : files) {
    if (!keep || !status.ok()) {
      std::remove(temp.c_str());
      continue;
    }
    const int fd = ::open(temp.c_str(), O_RDONLY);
    const bool synced = fd >= 0 && ::fsync(fd) == 0;
    if (fd >= 0) ::close(fd);
    if (!synced || std::rename(temp.c_str(), final_name.c_str()) != 0) {
      status = Status::IoError(fmt::format("--petsc-out: cannot put {} in place", final_name));
      std::remove(temp.c_str());
    }
  }
  if (keep && status.ok() && !files.empty()) {
    const std::string& any = files.front().second;
    const std::string dir = any.substr(0, any.rfind('/'));
    const int fd = ::open(dir.empty() ? "/" : dir.c_str(), O_RDONLY | O_DIRECTORY);
    if (fd >= 0) {
      ::fsync(fd);
      ::close(fd);
    }
  }
  return status;
}

void PetscOwnedRange(std::int64_t size, std::int64_t* first, std::int64_t* last) {
  const std::int64_t ranks = PetscRanks(), rank = PetscRank();
  const std::int64_t base = size / ranks, extra = size % ranks;
  *first = rank * base + std::min(rank, extra);
  *last = *first + base + (rank < extra ? 1 : 0);
}

Status StartPetscRuntime() {
  // No argc/argv: PETSc's (and SLEPc's) options come from PETSC_OPTIONS (and its option files).
#if BPQL_SLEPC
  // SLEPc once per process beside PETSc: SlepcInitialize starts PETSc as well when nobody has,
  // and SlepcFinalize then stops both (only SLEPc when PETSc was started by the caller).
  PetscBool initialized = PETSC_FALSE;
  SlepcInitialized(&initialized);
  if (!initialized) {
    if (SlepcInitializeNoArguments() != 0)
      return Status::IoError("--engine petsc: PETSc and SLEPc failed to start (SlepcInitialize)");
    g_started_here = true;
  }
#else
  PetscBool initialized = PETSC_FALSE;
  PetscInitialized(&initialized);
  if (!initialized) {
    if (PetscInitializeNoArguments() != 0) return Status::IoError("--engine petsc: PETSc failed to start (PetscInitialize)");
    g_started_here = true;
  }
#endif
  RegisterPetscEngine(&PetscEngineImplementation());
  return Status::Ok();
}

void StopPetscRuntime() {
  RegisterPetscEngine(nullptr);
  if (!g_started_here) return;
  g_started_here = false;
#if BPQL_SLEPC
  SlepcFinalize();
#else
  PetscFinalize();
#endif
}

Status AgreeAcrossRanks(const Status& local, std::uint64_t digest) {
  PetscBool initialized = PETSC_FALSE;
  PetscInitialized(&initialized);
  if (!initialized) return local;
  const int rank = PetscRank(), ranks = PetscRanks();
  // The lowest failing rank (ranks when none), and whether the digests agree (min == max).
  int failing = local.ok() ? ranks : rank;
  MPI_Allreduce(MPI_IN_PLACE, &failing, 1, MPI_INT, MPI_MIN, PETSC_COMM_WORLD);
  std::uint64_t low = digest, high = digest;
  MPI_Allreduce(MPI_IN_PLACE, &low, 1, MPI_UINT64_T, MPI_MIN, PETSC_COMM_WORLD);
  MPI_Allreduce(MPI_IN_PLACE, &high, 1, MPI_UINT64_T, MPI_MAX, PETSC_COMM_WORLD);
  if (failing == ranks) {
    if (low == high) return Status::Ok();
    return Status::InvalidArgument(
        "the MPI ranks were given different requests (their command lines or MDP files differ): give every rank the "
        "same command line and the same files");
  }
  // The failing rank's code and message, sent to every rank.
  int code = static_cast<int>(local.code());
  std::string message = rank == failing ? local.message() : std::string();
  long length = static_cast<long>(message.size());
  MPI_Bcast(&code, 1, MPI_INT, failing, PETSC_COMM_WORLD);
  MPI_Bcast(&length, 1, MPI_LONG, failing, PETSC_COMM_WORLD);
  message.resize(static_cast<std::size_t>(length));
  if (length > 0) MPI_Bcast(message.data(), static_cast<int>(length), MPI_CHAR, failing, PETSC_COMM_WORLD);
  if (failing != 0) message = fmt::format("rank {}: {}", failing, message);
  return Status(static_cast<StatusCode>(code), message);
}

int PetscRank() {
  PetscBool initialized = PETSC_FALSE;
  PetscInitialized(&initialized);
  if (!initialized) return 0;
  PetscMPIInt rank = 0;
  MPI_Comm_rank(PETSC_COMM_WORLD, &rank);
  return rank;
}

int PetscRanks() {
  PetscBool initialized = PETSC_FALSE;
  PetscInitialized(&initialized);
  if (!initialized) return 1;
  PetscMPIInt size = 1;
  MPI_Comm_size(PETSC_COMM_WORLD, &size);
  return size;
}

}  // namespace bpql
