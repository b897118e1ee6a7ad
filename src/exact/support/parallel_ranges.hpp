// Private: contiguous ranges of [0, total) run on the library's threads, for the operator
// trees (src/exact/operators/matrix_free.cpp) and the verify engines' elementwise passes.
#pragma once

#include <cstdint>

#include "bpql/support/parallel.hpp"

namespace bpql {

/// Runs f(begin, end) over ChunkCount(total, min_chunk, threads) contiguous ranges that cover
/// [0, total) exactly once (one empty range when total is 0), on up to `threads` threads
/// (bpql/support/parallel.hpp). The ranges depend on the arguments only, never on which
/// thread runs them. Requires total >= 0 and min_chunk >= 1.
template <typename F>
void ForRanges(std::int64_t total, std::int64_t min_chunk, int threads, const F& f) {
  const std::int64_t chunks = ChunkCount(total, min_chunk, threads);
  ParallelFor(chunks, threads, [&](std::int64_t c, int) { f(total * c / chunks, total * (c + 1) / chunks); });
}

/// Below this many items an elementwise pass stays on the caller (4 ranges of 2^14 items).
inline constexpr std::int64_t kElementwiseMinRange = std::int64_t{1} << 14;

/// ForRanges for the elementwise passes over j (or j x m) numbers between operator products:
/// ranges of at least kElementwiseMinRange items, on ParallelThreads() threads once `size`
/// exceeds four such ranges, on the caller alone below that.
template <typename F>
void ElementwiseFor(std::int64_t size, const F& f) {
  const int threads = size > 4 * kElementwiseMinRange ? ParallelThreads() : 1;
  ForRanges(size, kElementwiseMinRange, threads, f);
}

}  // namespace bpql
