// Command-line parsing shared by the subcommands.
#pragma once

#include <boost/program_options.hpp>
#include <string>
#include <vector>

#include "bpql/support/status.hpp"
#include "commands.hpp"

namespace bpql::cli {

/// Parses `args` against `desc` (and `positional`, if given) into `vm` and runs the options'
/// notifiers. InvalidArgument, for the command `name`, with the message
/// "what (bpql NAME --help lists the options)" when an option is unknown, lacks its value or
/// has a value that does not parse (a malformed number, a list, a value out of its type's
/// range), or when a value is empty (`--mdp ""`: refused for every option and positional
/// argument, never read as "the default"); without `positional`, a stray word (a typo, a value
/// that lost its option) is
/// refused, named: "unexpected argument 'WORD' (bpql NAME takes options only; --help lists
/// them)". Prints nothing: the command returns the Status to ReportFailure.
[[nodiscard]] Status ParseArguments(const char* name, const boost::program_options::options_description& desc,
                                    const std::vector<std::string>& args, boost::program_options::variables_map* vm,
                                    const boost::program_options::positional_options_description* positional = nullptr);

}  // namespace bpql::cli
