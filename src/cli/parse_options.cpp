#include "parse_options.hpp"

#include "bpql/file_io.hpp"
#include "commands.hpp"

#include <cstdio>

namespace po = boost::program_options;

namespace bpql::cli {

bool ParseCommandLine(const char* name, const po::options_description& desc, const std::vector<std::string>& args,
                      po::variables_map* vm, const po::positional_options_description* positional) {
  try {
    po::command_line_parser parser(args);
    parser.options(desc);
    if (positional != nullptr) parser.positional(*positional);
    po::store(parser.run(), *vm);
    po::notify(*vm);
  } catch (const po::error& e) {
    std::fprintf(stderr, "bpql %s: %s (bpql %s --help lists the options)\n", name, e.what(), name);
    return false;
  }
  return true;
}

int ReportFailure(const char* name, const Status& status) {
  // Messages quote file names and file contents: never let them drive the terminal.
  std::fprintf(stderr, "bpql %s: %s\n", name, PrintableText(status.message()).c_str());
  const bool bad_input = status.code() == StatusCode::kInvalidArgument || status.code() == StatusCode::kResourceExhausted;
  if (bad_input) return kExitBadInput;
  return status.code() == StatusCode::kNonFinite ? kExitNonFinite : kExitFailure;
}

}  // namespace bpql::cli
