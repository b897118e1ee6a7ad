// Process-wide allocator setting for large, repeated work arrays.
#pragma once

namespace bpql {

/// Keeps freed blocks of up to 1 GiB in glibc's heap for reuse, instead of unmapping them
/// and mapping the next one afresh. On this project's machines a page fault costs about 9 µs
/// per 4 KiB, so a fresh 24 MB vector costs ~54 ms before its first use: a quarter of
/// `bpql verify`'s time at j ≈ 3·10^6, and most of an update of the deep trainer whose
/// matrix-product workspaces would otherwise be mapped per product. Call it once, early in
/// the process (the `bpql` executable does); the price is that freed memory is returned to
/// the system only when 1 GiB or more is free at the top of the heap. No effect elsewhere than
/// glibc.
void KeepFreedMemoryInHeap();

}  // namespace bpql
