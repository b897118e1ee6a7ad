#include "parse_options.hpp"

#include <fmt/format.h>

namespace po = boost::program_options;

namespace bpql::cli {

Status ParseArguments(const char* name, const po::options_description& desc, const std::vector<std::string>& args,
                      po::variables_map* vm, const po::positional_options_description* positional) {
  try {
    po::command_line_parser parser(args);
    parser.options(desc);
    if (positional != nullptr) parser.positional(*positional);
    const po::parsed_options parsed = parser.run();
    // Without a positional description the parser keeps positional words as options with no
    // name, which store() then drops without a word: a stray word would pass silently.
    if (positional == nullptr) {
      for (const po::option& o : parsed.options)
        if (o.position_key >= 0 || o.string_key.empty()) {
          const std::string word = o.original_tokens.empty() ? std::string() : o.original_tokens.front();
          return Status::InvalidArgument(fmt::format(
              "unexpected argument '{}' (bpql {} takes options only; --help lists them)", word, name));
        }
    }
    // An empty value ("--mdp ''", "--threads=") is a mistake, never "the default": refused
    // for every option that takes one, here once for all commands.
    for (const po::option& o : parsed.options)
      for (const std::string& value : o.value)
        if (value.empty()) {
          const std::string what = o.position_key >= 0 ? fmt::format("argument {}", o.position_key + 1)
                                                       : fmt::format("--{}", o.string_key);
          return Status::InvalidArgument(fmt::format("{}: the value is empty (bpql {} --help lists the options)", what, name));
        }
    po::store(parsed, *vm);
    po::notify(*vm);
  } catch (const po::error& e) {
    return Status::InvalidArgument(fmt::format("{} (bpql {} --help lists the options)", e.what(), name));
  }
  return Status::Ok();
}

}  // namespace bpql::cli
