// Status: the outcome of a fallible operation, with a one-line message.
//
// Numerical and I/O code in this library reports failure through Status rather than
// exceptions (as in Ceres Solver). A Status is either ok or carries a code and a message
// that names what was wrong, e.g. "mdp.json: transitions[3]: probability -0.1 is negative".
#pragma once

#include <string>
#include <utility>

namespace bpql {

enum class StatusCode {
  kOk = 0,
  kInvalidArgument,    // bad input: file content, option value, sizes that do not match
  kResourceExhausted,  // the request would not fit in memory or overflow an index
  kNotConverged,       // an iterative method stopped before reaching its tolerance
  kNumericalError,     // a factorisation or solve failed
  kIoError,            // a file could not be read or written
  kNonFinite,          // a result (or a training loss) came out NaN or infinite: a failure, never a report
  kCancelled,          // the caller asked a long run to stop (a Ctrl-C in Python); what it wrote stays resumable
};

class [[nodiscard]] Status {
 public:
  Status() = default;
  Status(StatusCode code, std::string message) : code_(code), message_(std::move(message)) {}

  static Status Ok() { return Status(); }
  static Status InvalidArgument(std::string m) { return {StatusCode::kInvalidArgument, std::move(m)}; }
  static Status ResourceExhausted(std::string m) { return {StatusCode::kResourceExhausted, std::move(m)}; }
  static Status NotConverged(std::string m) { return {StatusCode::kNotConverged, std::move(m)}; }
  static Status NumericalError(std::string m) { return {StatusCode::kNumericalError, std::move(m)}; }
  static Status IoError(std::string m) { return {StatusCode::kIoError, std::move(m)}; }
  static Status NonFinite(std::string m) { return {StatusCode::kNonFinite, std::move(m)}; }
  static Status Cancelled(std::string m) { return {StatusCode::kCancelled, std::move(m)}; }

  bool ok() const { return code_ == StatusCode::kOk; }
  StatusCode code() const { return code_; }
  const std::string& message() const { return message_; }

 private:
  StatusCode code_ = StatusCode::kOk;
  std::string message_;
};

}  // namespace bpql

// Returns early from the enclosing function when `expr` is not ok.
#define BPQL_RETURN_IF_ERROR(expr)            \
  do {                                        \
    ::bpql::Status bpql_status_ = (expr);     \
    if (!bpql_status_.ok()) return bpql_status_; \
  } while (0)
