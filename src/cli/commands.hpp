// Subcommands of the `bpql` executable, and the one path from a command's outcome to the
// process exit status.
//
// A command reads its options, does its work through the libraries and returns the outcome
// as a Status; `ReportFailure` is the only place that turns an outcome into an exit status
// (ExitStatus) and prints a failure. The statuses, as README.md and docs/reliability.md
// promise them: 0 success, 2 bad input or a request refused up front (a size that would not
// fit), 1 a failure while running, 3 a result that came out NaN or infinite.
#pragma once

#include <string>
#include <vector>

#include "bpql/support/status.hpp"

namespace bpql::cli {

inline constexpr int kExitOk = 0;
inline constexpr int kExitFailure = 1;
inline constexpr int kExitBadInput = 2;
inline constexpr int kExitNonFinite = 3;

/// The exit status of an outcome: kExitOk for ok; kExitBadInput for InvalidArgument (bad
/// input) and ResourceExhausted (a request refused because it would not fit); kExitNonFinite
/// for NonFinite; kExitFailure for every other failure (NotConverged, NumericalError,
/// IoError). Total: every StatusCode has exactly one status.
int ExitStatus(const Status& status);

/// The one exit path of a command: when `status` is a failure, prints the one line
/// "bpql NAME: message" on stderr (the message made printable: it may quote file names and
/// file contents, which must never drive the terminal); returns ExitStatus(status). Prints
/// nothing for ok.
int ReportFailure(const char* name, const Status& status);

struct Command {
  const char* name;
  const char* summary;
  /// Takes the arguments after the command's name; returns the exit status, always from
  /// ReportFailure applied to the command's Status.
  int (*run)(const std::vector<std::string>& args);
};

int RunVerify(const std::vector<std::string>& args);
int RunLearn(const std::vector<std::string>& args);
int RunSweep(const std::vector<std::string>& args);
int RunTrain(const std::vector<std::string>& args);
int RunPlot(const std::vector<std::string>& args);
int RunEval(const std::vector<std::string>& args);
int RunReport(const std::vector<std::string>& args);

/// The table of subcommands, in the order `bpql --help` lists them (train, eval and plot only
/// in a build with the deep side, BPQL_DEEP).
const std::vector<Command>& Commands();

/// The whole command line after the program's name: no word prints the usage on stderr
/// (status 2); --help, -h or help print it on stdout (status 0); a command's name runs that
/// command; anything else is an unknown command (status 2, one line). An exception that
/// escapes a command (an allocation that failed, a library's error) ends it with one line
/// "bpql NAME: what" and status 1 (a failure while running), never with std::terminate.
int RunCommandLine(const std::vector<std::string>& words);

}  // namespace bpql::cli
