// Counts the calls to malloc, calloc and realloc of the whole test process (every thread),
// by interposing glibc's entry points in the test executable and forwarding to its internal
// allocator. free needs no wrapper: the blocks come from the same allocator. Eigen's
// aligned allocations and operator new both end in malloc, so "no allocation" is checkable.
#include <atomic>
#include <cstddef>

#include "test_util.hpp"

namespace {
std::atomic<long> g_malloc_calls{0};
}  // namespace

extern "C" {
void* __libc_malloc(std::size_t size);
void* __libc_calloc(std::size_t count, std::size_t size);
void* __libc_realloc(void* pointer, std::size_t size);

void* malloc(std::size_t size) {
  g_malloc_calls.fetch_add(1, std::memory_order_relaxed);
  return __libc_malloc(size);
}
void* calloc(std::size_t count, std::size_t size) {
  g_malloc_calls.fetch_add(1, std::memory_order_relaxed);
  return __libc_calloc(count, size);
}
void* realloc(void* pointer, std::size_t size) {
  g_malloc_calls.fetch_add(1, std::memory_order_relaxed);
  return __libc_realloc(pointer, size);
}
}

namespace bpql::testing {
long MallocCalls() { return g_malloc_calls.load(std::memory_order_relaxed); }
}  // namespace bpql::testing
