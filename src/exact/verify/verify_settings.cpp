#include "bpql/verify/verify_settings.hpp"

#include <fmt/format.h>

namespace bpql {

namespace {

using F = OptionForm;
constexpr auto kCli = OptionDoors::kCommandLine;

constexpr OptionWord kEngineWords[] = {{"auto", static_cast<int>(VerifyEngine::kAuto)},
                                       {"explicit", static_cast<int>(VerifyEngine::kExplicit)},
                                       {"matrix-free", static_cast<int>(VerifyEngine::kMatrixFree)},
                                       {"petsc", static_cast<int>(VerifyEngine::kPetsc)}};
constexpr OptionWord kMethodWords[] = {{"auto", static_cast<int>(SolveMethod::kAuto)},
                                       {"direct", static_cast<int>(SolveMethod::kDirect)},
                                       {"iterative", static_cast<int>(SolveMethod::kIterative)}};
constexpr OptionWord kOperatorWords[] = {{"shell", static_cast<int>(PetscOperators::kShell)},
                                         {"assembled", static_cast<int>(PetscOperators::kAssembled)}};
constexpr OptionWord kModulusWords[] = {{"power", static_cast<int>(PetscModulus::kPower)},
                                        {"slepc", static_cast<int>(PetscModulus::kSlepc)}};
constexpr OptionWord kIntWords[] = {{"32", 32}, {"64", 64}};
constexpr OptionWord kProgressWords[] = {{"yes", 1}, {"no", 0}, {"auto", 2}};

// --threads: "auto" or a count (the count itself is taken when the settings are resolved).
Status CheckThreads(std::string* text) {
  if (text->empty()) return Status::Ok();
  int count = 0;
  return ParseThreadCount(*text, "a thread count", &count);
}

const OptionRow<VerifySettings> kRows[] = {
    {.name = "delay", .key = "delay", .field = OptionMember<&VerifySettings::delay>(), .help = "observation delay d >= 0",
     .low = 0},
    {.name = "policy", .form = F::kText, .field = OptionMember<&VerifySettings::policy>(),
     .help = "augmented policy: FILE (bpql-policy/1), uniform, softmax:SEED:TEMP (random logits / TEMP per "
             "augmented state), lifted:FILE (a delay-0 policy file lifted through the belief), or "
             "lifted-softmax:SEED:TEMP (a random policy on original states, lifted); Python: uniform, "
             "softmax:SEED:TEMP or a (j, m) array",
     .value_name = "SPEC"},
    {.name = "alpha", .key = "alpha", .form = F::kReal, .field = OptionMember<&VerifySettings::options, &VerifyOptions::alpha>(),
     .help = "soft-evaluation temperature alpha >= 0 (0: ordinary evaluation)", .low = 0},
    {.name = "weights", .form = F::kText, .field = OptionMember<&VerifySettings::weights>(),
     .help = "weights of the projection: stationary (the hypothesis of Proposition 3.2), uniform, or FILE "
             "(a JSON array of j non-negative numbers; Python: an array)",
     .value_name = "W"},
    {.name = "json", .form = F::kText, .field = OptionMember<&VerifySettings::json>(),
     .help = "write the bpql-verify/1 result to OUT (atomically)", .show_default = false, .value_name = "OUT",
     .doors = kCli},
    {.name = "method", .form = F::kWord, .field = OptionMember<&VerifySettings::method>(),
     .help = "linear solves: auto (sparse LU up to --direct-limit augmented states, iterative beyond), direct, "
             "iterative",
     .words = kMethodWords},
    {.name = "direct-limit", .field = OptionMember<&VerifySettings::options, &VerifyOptions::solve, &LinearSolveOptions::direct_limit>(),
     .help = "largest j solved by sparse LU under --method auto", .low = 0},
    {.name = "engine", .form = F::kWord, .field = OptionMember<&VerifySettings::engine>(),
     .help = "explicit (forms B and P-bar; the reference), matrix-free (O(j) memory, Krylov solves, streamed "
             "beliefs, power-method modulus), petsc (the matrix-free computation over MPI ranks: mpirun -n K bpql "
             "verify --engine petsc ...; PETSc options in PETSC_OPTIONS; docs/distributed.md), or auto (matrix-free "
             "above --explicit-limit augmented states)",
     .words = kEngineWords},
    {.name = "petsc-out", .form = F::kText, .field = OptionMember<&VerifySettings::petsc_out>(),
     .help = "petsc engine: also write rho, the weights, V-bar and Q-bar as PETSc binary vectors (stationary.petsc, "
             "weights.petsc, augmented_values.petsc, augmented_q.petsc) into the existing directory DIR, for "
             "petsc4py (docs/distributed.md)",
     .show_default = false, .value_name = "DIR", .doors = kCli},
    {.name = "petsc-operators", .form = F::kWord, .field = OptionMember<&VerifySettings::petsc_operators>(),
     .help = "petsc engine: how P-bar, its transpose, B and B^T are applied: shell (matrix-free passes, the default) "
             "or assembled (distributed sparse matrices, PETSc MPIAIJ, built once: P-bar with b m entries a row, B "
             "with n; counted in the memory estimate; for comparison, docs/distributed.md)",
     .words = kOperatorWords, .show_default = false, .value_name = "KIND",
     .given = OptionMember<&VerifySettings::petsc_operators_given>(), .doors = kCli},
    {.name = "petsc-modulus", .form = F::kWord, .field = OptionMember<&VerifySettings::petsc_modulus>(),
     .help = "petsc engine: the W-norm modulus by the power method (power: a lower bound, --modulus-iterations) or "
             "as the largest singular value of D^1/2 A D^-1/2 by a SLEPc SVD (slepc: its residual test at the "
             "relative tolerance 1e-6, the value then ~1e-11 close; -svd_type, -svd_tol, -svd_monitor in "
             "PETSC_OPTIONS; docs/distributed.md)",
     .words = kModulusWords, .value_name = "M", .given = OptionMember<&VerifySettings::petsc_modulus_given>(), .doors = kCli},
    {.name = "threads", .form = F::kText, .field = OptionMember<&VerifySettings::threads>(),
     .help = "threads of the matrix-free engine: auto (every CPU this process may use) or a count; default: "
             "OMP_NUM_THREADS when set, auto otherwise",
     .show_default = false, .value_name = "N", .canonical = CheckThreads},
    {.name = "explicit-limit", .field = OptionMember<&VerifySettings::options, &VerifyOptions::explicit_limit>(),
     .help = "largest j run by the explicit engine under --engine auto", .low = 0},
    {.name = "krylov-tolerance", .form = F::kReal, .field = OptionMember<&VerifySettings::options, &VerifyOptions::krylov_tolerance>(),
     .help = "matrix-free engine: relative residual of every Krylov solve", .low = 0, .high = 1, .low_open = true},
    {.name = "modulus-iterations", .field = OptionMember<&VerifySettings::options, &VerifyOptions::modulus_iterations>(),
     .help = "matrix-free engine: power-method cap for the W-norm modulus (stops earlier at a relative change of 1e-9)",
     .low = 1},
    {.name = "tolerance", .form = F::kReal,
     .field = OptionMember<&VerifySettings::options, &VerifyOptions::iteration, &ProjectedIterationOptions::tolerance>(),
     .help = "error tolerance of the projected iterations: stop when the step times gamma/(1-gamma) is below it "
             "(relative to the iterate)",
     .low = 0, .high = 1, .low_open = true},
    {.name = "max-iterations", .field = OptionMember<&VerifySettings::options, &VerifyOptions::iteration, &ProjectedIterationOptions::max_iterations>(),
     .help = "iteration cap of the projected iterations", .low = 1},
    {.name = "aux-delay", .field = OptionMember<&VerifySettings::aux_delay>(),
     .help = "also compute the auxiliary-delay objects for a critic on the N-delayed augmented state, 0 <= N <= "
             "--delay (docs/aux-delay.md; explicit engine only): adds the aux_delay object to the JSON and a few "
             "report lines",
     .low = 0, .show_default = false, .value_name = "N", .given = OptionMember<&VerifySettings::aux_delay_given>()},
    {.name = "aux-dense-limit", .field = OptionMember<&VerifySettings::aux_dense_limit>(),
     .help = "largest number of N-delayed states for which --aux-delay computes the (dense) contraction numbers",
     .low = 0},
    {.name = "memory-limit", .form = F::kByteSize, .field = OptionMember<&VerifySettings::options, &VerifyOptions::memory_limit_bytes>(),
     .help = "refuse requests estimated above SIZE (e.g. 8G); default: the machine's available memory",
     .show_default = false, .value_name = "SIZE"},
    {.name = "write-mdp", .form = F::kText, .field = OptionMember<&VerifySettings::write_mdp>(),
     .help = "also write the MDP as bpql-mdp/1", .show_default = false, .value_name = "FILE", .doors = kCli},
    {.name = "write-policy", .form = F::kText, .field = OptionMember<&VerifySettings::write_policy>(),
     .help = "also write the augmented policy as bpql-policy/1", .show_default = false, .value_name = "FILE",
     .doors = kCli},
    {.name = "export-madupite", .form = F::kText, .field = OptionMember<&VerifySettings::export_madupite>(),
     .help = "also write the augmented MDP of --delay (n*m^d states; the MDP itself for --delay 0) in madupite's "
             "layout into the existing directory DIR: P.bin (transitions, PETSc binary (j*m) x j), g.bin (expected "
             "rewards, j x m) and madupite.options (-mode MAXREWARD -discount_factor GAMMA, for -options_file); "
             "docs/madupite.md",
     .show_default = false, .value_name = "DIR", .doors = kCli},
    {.name = "export-madupite-int", .form = F::kWord, .field = OptionMember<&VerifySettings::export_madupite_int>(),
     .help = "PetscInt width of --export-madupite: 32 (a default PETSc build, madupite's) or 64 (64-bit indices, "
             "Debian's petsc64)",
     .words = kIntWords, .value_name = "BITS", .doors = kCli},
    {.name = "progress", .form = F::kWord, .field = OptionMember<&VerifySettings::progress>(),
     .help = "phase-by-phase progress on stderr: yes, no, or auto (yes for a terminal and j >= 10^6)",
     .words = kProgressWords, .doors = kCli},
    {.name = "quiet", .form = F::kSwitch, .field = OptionMember<&VerifySettings::quiet>(), .help = "no report on stdout",
     .doors = kCli},
};

}  // namespace

std::span<const OptionRow<VerifySettings>> VerifySettingRows() { return kRows; }

Status ResolveVerifySettings(bool with_petsc, VerifySettings* s) {
  VerifyOptions& o = s->options;
  if (s->aux_delay_given && s->aux_delay > s->delay)
    return Status::InvalidArgument(
        fmt::format("--aux-delay: {} is not in 0..{} (0 <= n <= --delay)", s->aux_delay, s->delay));
  o.delay = s->delay;
  o.engine = static_cast<VerifyEngine>(s->engine);
  if (o.engine == VerifyEngine::kPetsc && !with_petsc)
    return Status::InvalidArgument(
        "--engine: petsc runs from the command line, under mpirun (mpirun -n K bpql verify --engine petsc ...)");
  const bool petsc = o.engine == VerifyEngine::kPetsc;
  if (!s->petsc_out.empty() && !petsc) return Status::InvalidArgument("--petsc-out: only with --engine petsc");
  if (s->petsc_operators_given && !petsc) return Status::InvalidArgument("--petsc-operators: only with --engine petsc");
  if (s->petsc_modulus_given && !petsc) return Status::InvalidArgument("--petsc-modulus: only with --engine petsc");
  o.petsc_operators = static_cast<PetscOperators>(s->petsc_operators);
  o.petsc_modulus = static_cast<PetscModulus>(s->petsc_modulus);
  o.solve.method = static_cast<SolveMethod>(s->method);
  o.stationary.method = o.solve.method;
  o.stationary.direct_limit = o.solve.direct_limit;
  o.weight_source = s->weights;
  o.weight_kind = ParseWeightKind(s->weights);
  if (!s->threads.empty()) {
    int count = 0;
    BPQL_RETURN_IF_ERROR(ParseThreadCount(s->threads, "--threads", &count));
    o.threads = s->threads == "auto" ? 0 : count;
  } else {
    o.threads = ScopedParallelThreads::kProcessDefault;
    BPQL_RETURN_IF_ERROR(CheckThreadsEnvironment());  // it sets the count: checked as --threads is
  }
  return Status::Ok();
}

}  // namespace bpql
