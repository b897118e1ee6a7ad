// Command-line parsing shared by the subcommands.
#pragma once

#include <boost/program_options.hpp>
#include <string>
#include <vector>

#include "bpql/support/status.hpp"

namespace bpql::cli {

/// Prints "bpql NAME: message" on stderr and returns the exit status for `status`: 2 for bad
/// input or a refused request (InvalidArgument, ResourceExhausted), 3 for a non-finite result
/// (NonFinite), 1 for any other failure.
int ReportFailure(const char* name, const Status& status);

/// Parses `args` against `desc` (and `positional`, if given) into `vm`. On a parse error
/// prints the one-line message "bpql NAME: what (bpql NAME --help lists the options)" on
/// stderr and returns false; the caller then exits with status 2.
bool ParseCommandLine(const char* name, const boost::program_options::options_description& desc,
                      const std::vector<std::string>& args, boost::program_options::variables_map* vm,
                      const boost::program_options::positional_options_description* positional = nullptr);

}  // namespace bpql::cli
