// Two-way parallelism for the matrix products of the MLP: one persistent worker thread that
// takes half of each product (by output rows) while the calling thread does the other half.
//
// Off by default (one thread). SetMlpThreads(2) turns it on for the whole process; results
// are deterministic for a given setting, but may differ in the last bits between settings
// (the halves are blocked differently from the whole product).
#pragma once

namespace bpql::deep {

/// One polite iteration of a spin-wait (x86 `pause`: lets the core's other work and the
/// memory system breathe); a no-op elsewhere.
inline void CpuRelax() {
#if defined(__x86_64__) || defined(__i386__)
  __builtin_ia32_pause();
#endif
}

/// 1 (default) or 2 threads for Mlp products. Call it outside updates. It also sets Eigen's
/// own thread count to 1 (which matters only when compiled with OpenMP), so that this split
/// is the only parallelism.
void SetMlpThreads(int threads);
/// The current setting.
int MlpThreads();

/// A non-owning, non-allocating reference to a callable taking the part index.
struct PartFunction {
  void* object;
  void (*call)(void*, int);
};

/// Runs part(0) on the worker and part(1) on the caller when two threads are on (both on the
/// caller otherwise) and returns when both are done.
void RunInTwoParts(PartFunction part);

/// Convenience overload for any callable `f(int)`; allocation-free.
template <typename F>
void RunInTwoParts(F& f) {
  RunInTwoParts(PartFunction{&f, [](void* o, int i) { (*static_cast<F*>(o))(i); }});
}

}  // namespace bpql::deep
