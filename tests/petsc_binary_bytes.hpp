// Edits of PETSc binary files for the malformed-input tests: PETSc's binary format is
// big-endian, so a test that corrupts one entry writes it big-endian at its byte offset.
#pragma once

#include <cstdint>
#include <cstring>
#include <string>

namespace bpql::testing {

/// `bytes` with the 4 bytes at `at` replaced by `v`, big-endian (a 32-bit PetscInt).
inline std::string WithBigEndian32(std::string bytes, std::size_t at, std::uint32_t v) {
  char big[4];
  for (int k = 0; k < 4; ++k) big[k] = static_cast<char>(v >> (8 * (3 - k)));
  return bytes.replace(at, 4, big, 4);  // bounds-checked (GCC 12 misreads indexed stores here)
}

/// `bytes` with the 8 bytes at `at` replaced by the double `v`, big-endian.
inline std::string WithBigEndianDouble(std::string bytes, std::size_t at, double v) {
  std::uint64_t u;
  std::memcpy(&u, &v, 8);
  char big[8];
  for (int k = 0; k < 8; ++k) big[k] = static_cast<char>(u >> (8 * (7 - k)));
  return bytes.replace(at, 8, big, 8);
}

}  // namespace bpql::testing
