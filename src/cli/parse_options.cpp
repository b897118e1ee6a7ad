#include "parse_options.hpp"

#include "bpql/support/file_io.hpp"
#include "commands.hpp"

#include <cstdio>

#include "bpql/support/file_io.hpp"

namespace po = boost::program_options;

namespace bpql::cli {

bool ParseCommandLine(const char* name, const po::options_description& desc, const std::vector<std::string>& args,
                      po::variables_map* vm, const po::positional_options_description* positional) {
  try {
    po::command_line_parser parser(args);
    parser.options(desc);
    if (positional != nullptr) parser.positional(*positional);
    const po::parsed_options parsed = parser.run();
    // Without a positional description the parser keeps positional words as options with no
    // name, which store() then drops without a word: a stray word (a typo, a value that lost
    // its option) would pass silently. Refuse it, naming it.
    if (positional == nullptr) {
      for (const po::option& o : parsed.options)
        if (o.position_key >= 0 || o.string_key.empty()) {
          const std::string word = o.original_tokens.empty() ? std::string() : o.original_tokens.front();
          std::fprintf(stderr, "bpql %s: unexpected argument '%s' (bpql %s takes options only; --help lists them)\n",
                       name, PrintableText(word).c_str(), name);
          return false;
        }
    }
    po::store(parsed, *vm);
    po::notify(*vm);
  } catch (const po::error& e) {
    std::fprintf(stderr, "bpql %s: %s (bpql %s --help lists the options)\n", name, PrintableText(e.what()).c_str(), name);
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
