// A Status from the library as the Python exception that matches it: ValueError (bad input),
// MemoryError (a request refused up front with its estimate) or RuntimeError (a failure while
// running), with the library's one-line message.
#pragma once

#include <pybind11/pybind11.h>

#include <stdexcept>

#include "bpql/support/status.hpp"

namespace bpql::python {

/// Raises the Python exception that matches `status` (nothing when it is ok).
inline void ThrowIfError(const Status& status) {
  if (status.ok()) return;
  switch (status.code()) {
    case StatusCode::kInvalidArgument:
      throw pybind11::value_error(status.message());
    case StatusCode::kResourceExhausted:
      PyErr_SetString(PyExc_MemoryError, status.message().c_str());
      throw pybind11::error_already_set();
    default:
      throw std::runtime_error(status.message());
  }
}

}  // namespace bpql::python
