// The settings of `bpql verify` and bpql.verify as one options table (bpql/support/
// option_table.hpp): the delay, the policy and every option of the request, with one
// default, range and message for both doors, and the outputs and report of the command line.
// The MDP's source (--mdp, --garnet, --toy, ...) is the command line's own: Python passes an
// MDP object.
#pragma once

#include <cstdint>
#include <span>
#include <string>

#include "bpql/support/option_table.hpp"
#include "bpql/verify/verify_request.hpp"

namespace bpql {

/// What a verify run is asked, as the doors give it: the texts and words before they are
/// turned into VerifyOptions (ResolveVerifySettings). The defaults are the table's.
struct VerifySettings {
  int delay = 2;
  std::string policy = "softmax:1:1";  // a name or a file; the door reads it (Python: a name or an array)
  std::string weights = "stationary";  // stationary, uniform, or a file (Python: an array)
  int engine = static_cast<int>(VerifyEngine::kAuto);
  int method = static_cast<int>(SolveMethod::kAuto);
  std::string threads;  // "auto" or a count; empty: OMP_NUM_THREADS when set, auto otherwise
  int aux_delay = 0;
  bool aux_delay_given = false;  // the auxiliary-delay objects are computed only when given
  std::int64_t aux_dense_limit = 2000;
  int petsc_operators = static_cast<int>(PetscOperators::kShell);
  bool petsc_operators_given = false;
  int petsc_modulus = static_cast<int>(PetscModulus::kPower);
  bool petsc_modulus_given = false;
  /// The rest of the request's numbers, their defaults VerifyOptions' own.
  VerifyOptions options;
  // The command line's outputs and report.
  std::string json, write_mdp, write_policy, petsc_out, export_madupite;
  int export_madupite_int = 32;
  int progress = 2;  // 0 no, 1 yes, 2 auto
  bool quiet = false;
};

/// The table, in the order of `bpql verify --help` (after the MDP's source).
std::span<const OptionRow<VerifySettings>> VerifySettingRows();

/// The checks across settings and the words turned into `settings->options` (delay, alpha,
/// engine, solve method, weights, threads, the petsc engine's choices), after every row's own
/// parse and range check (CheckOptionRanges): --aux-delay within 0..--delay, the petsc
/// options only with --engine petsc (and --engine petsc only where `with_petsc`, the command
/// line), a thread count or OMP_NUM_THREADS that parses. InvalidArgument naming the option as
/// the command line spells it. The options themselves are checked by VerifyRequest::Create.
[[nodiscard]] Status ResolveVerifySettings(bool with_petsc, VerifySettings* settings);

}  // namespace bpql
