// Raw little-endian reads and writes of the network and optimiser files (private to nn/),
// and the non-finite scan that keeps a diverged network from being written.
#pragma once

#include <cmath>
#include <cstddef>
#include <istream>
#include <ostream>

#include "bpql/deep/nn/mlp.hpp"

namespace bpql::deep::raw_io {

template <typename T>
void WriteRaw(std::ostream& out, const T* data, std::size_t n) {
  out.write(reinterpret_cast<const char*>(data), static_cast<std::streamsize>(n * sizeof(T)));
}
template <typename T>
bool ReadRaw(std::istream& in, T* data, std::size_t n) {
  in.read(reinterpret_cast<char*>(data), static_cast<std::streamsize>(n * sizeof(T)));
  return static_cast<bool>(in);
}

// The index of the first entry of `v` that is NaN or infinite, or -1.
inline Eigen::Index FirstNonFinite(const Vector& v) {
  for (Eigen::Index i = 0; i < v.size(); ++i)
    if (!std::isfinite(v[i])) return i;
  return -1;
}

}  // namespace bpql::deep::raw_io
