#include "bpql/support/allocation.hpp"

#include <cstdlib>  // defines __GLIBC__ where glibc is the C library

#if defined(__GLIBC__)
#include <malloc.h>
#endif

namespace bpql {

void KeepFreedMemoryInHeap() {
#if defined(__GLIBC__)
  // Both: the mmap threshold alone would put large blocks in the heap but trim them off its
  // top again at free.
  mallopt(M_MMAP_THRESHOLD, 1 << 30);
  mallopt(M_TRIM_THRESHOLD, 1 << 30);
#endif
}

}  // namespace bpql
