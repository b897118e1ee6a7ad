// The command line's side of the options tables (bpql/support/option_table.hpp): every
// command registers its options by iterating its tables, and reads them back through the
// tables' own parsers, so that a setting has one name, default, range and message in both
// doors.
#pragma once

#include <boost/program_options.hpp>
#include <fmt/format.h>

#include <span>
#include <string>
#include <type_traits>
#include <variant>
#include <vector>

#include "bpql/support/option_table.hpp"

namespace bpql::cli {

/// Whether `option` was given on the command line (not merely defaulted).
inline bool Given(const boost::program_options::variables_map& vm, const char* option) {
  return vm.count(option) > 0 && !vm[option].defaulted();
}

/// Adds -h/--help, which every command has.
inline void AddHelpOption(boost::program_options::options_description* desc) {
  desc->add_options()("help,h", "show this help");
}

/// Registers `rows` in `desc`: a switch, or its text (turned into the field by
/// ApplyOptionRows once parsed). The help shows each default as OptionText writes it from
/// `config`, which holds the command's defaults.
template <typename Config>
void AddOptionRows(std::span<const OptionRow<Config>> rows, const Config& config,
                   boost::program_options::options_description* desc) {
  namespace po = boost::program_options;
  for (const OptionRow<Config>& o : rows) {
    po::value_semantic* value = nullptr;
    if (o.form == OptionForm::kSwitch) {
      value = po::bool_switch();
    } else {
      auto* typed = po::value<std::string>();
      if (o.show_default) typed->default_value(OptionText(o, config));
      if (o.value_name != nullptr) typed->value_name(o.value_name);
      value = typed;
    }
    desc->add_options()(o.name, value, o.help);
  }
}

/// Registers the aliases of a table (each takes its text: the rows' parsers read it).
inline void AddAliasOptions(std::span<const OptionAlias> aliases, boost::program_options::options_description* desc) {
  for (const OptionAlias& alias : aliases)
    desc->add_options()(alias.name, boost::program_options::value<std::string>(), alias.help);
}

/// A command's positional arguments (run folders): every word that is not an option, in
/// order, under `name`; `positional` takes them all (`count` -1) or the first `count`.
inline void AddPositionalArguments(const char* name, const char* help, int count,
                                   boost::program_options::options_description* desc,
                                   boost::program_options::positional_options_description* positional) {
  desc->add_options()(name, boost::program_options::value<std::vector<std::string>>(), help);
  positional->add(name, count);
}

/// After parsing: the switches, and the options given as text, into `config` with the
/// tables' messages (a default stays the field's own value, bit for bit; a kWord row is read
/// from its default word too, so that "auto" is resolved). Ranges are checked by the caller
/// (CheckOptionRanges), after every option is in.
template <typename Config>
[[nodiscard]] Status ApplyOptionRows(std::span<const OptionRow<Config>> rows,
                                     const boost::program_options::variables_map& vm, Config* config) {
  for (const OptionRow<Config>& o : rows) {
    if (o.form == OptionForm::kSwitch) {
      const bool given = vm[o.name].template as<bool>();
      std::visit(
          [&](auto field) {
            if constexpr (!std::is_same_v<decltype(field), OptionEnumField<Config>>)
              if constexpr (std::is_same_v<std::decay_t<decltype(field(*config))>, bool>)
                field(*config) = given ? o.switch_value : !o.switch_value;
          },
          o.field);
    } else if ((o.form == OptionForm::kWord && vm.count(o.name) > 0) || Given(vm, o.name)) {
      BPQL_RETURN_IF_ERROR(ParseOptionText(o, vm[o.name].template as<std::string>(), config));
      if (o.given != nullptr) o.given(*config) = Given(vm, o.name);  // a default word is not "given"
    }
  }
  return Status::Ok();
}

}  // namespace bpql::cli
