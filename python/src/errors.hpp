// A Status from the library as the Python exception that matches it: ValueError (bad input),
// MemoryError (a request refused up front with its estimate) or RuntimeError (a failure while
// running), with the library's one-line message in the caller's words: the library names the
// command line's options ("--step-exponent"), Python callers typed keywords ("step_exponent").
#pragma once

#include <pybind11/pybind11.h>

#include <cctype>
#include <stdexcept>
#include <string>

#include "bpql/support/status.hpp"

namespace bpql::python {

/// `message` with every command-line option "--word-word" written as the keyword
/// "word_word" (a file name such as "run--1" or a negative number is left alone: an option
/// starts at a word boundary with a letter).
inline std::string InKeywords(const std::string& message) {
  std::string out;
  out.reserve(message.size());
  for (std::size_t i = 0; i < message.size();) {
    const bool at_word_start = i == 0 || !(std::isalnum(static_cast<unsigned char>(message[i - 1])) ||
                                           message[i - 1] == '-' || message[i - 1] == '_' || message[i - 1] == '/');
    if (at_word_start && message.compare(i, 2, "--") == 0 && i + 2 < message.size() &&
        std::islower(static_cast<unsigned char>(message[i + 2]))) {
      std::size_t j = i + 2;
      while (j < message.size() && (std::islower(static_cast<unsigned char>(message[j])) ||
                                    std::isdigit(static_cast<unsigned char>(message[j])) ||
                                    (message[j] == '-' && j + 1 < message.size() &&
                                     std::islower(static_cast<unsigned char>(message[j + 1])))))
        ++j;
      for (std::size_t k = i + 2; k < j; ++k) out += message[k] == '-' ? '_' : message[k];
      i = j;
      continue;
    }
    out += message[i++];
  }
  return out;
}

/// Raises the Python exception that matches `status` (nothing when it is ok).
inline void ThrowIfError(const Status& status) {
  if (status.ok()) return;
  const std::string message = InKeywords(status.message());
  switch (status.code()) {
    case StatusCode::kInvalidArgument:
      throw pybind11::value_error(message);
    case StatusCode::kResourceExhausted:
      PyErr_SetString(PyExc_MemoryError, message.c_str());
      throw pybind11::error_already_set();
    case StatusCode::kCancelled:  // a Ctrl-C that left no exception of its own to raise again
      PyErr_SetString(PyExc_KeyboardInterrupt, message.c_str());
      throw pybind11::error_already_set();
    default:
      throw std::runtime_error(message);
  }
}

}  // namespace bpql::python
