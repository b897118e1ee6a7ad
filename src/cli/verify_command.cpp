// bpql verify: parse options, build the VerifyRequest, run bpql::RunVerify, print the report,
// write the JSON.
#include <boost/program_options.hpp>
#include <fmt/format.h>

#include <unistd.h>

#include <cstdio>
#include <filesystem>
#include <string>
#include <utility>
#include <vector>
#include <iostream>

#include "bpql/support/file_io.hpp"
#include "bpql/io/mdp_io.hpp"
#include "bpql/io/petsc_binary.hpp"
#include "bpql/support/parallel.hpp"
#include "bpql/verify/aux_delay_verify.hpp"
#include "bpql/verify/verify.hpp"
#if BPQL_PETSC
#include "bpql/verify/petsc_runtime.hpp"
#endif
#include "commands.hpp"
#include "parse_options.hpp"
#include "problem_options.hpp"

namespace po = boost::program_options;

namespace bpql::cli {

namespace {


using PetscFiles = std::vector<std::pair<std::string, std::string>>;  // (temporary, final) names

// The PETSc runtime for one command (a no-op in a build without BPQL_PETSC, where
// --engine petsc is refused by the request itself): started on demand, stopped on return.
class PetscSession {
 public:
  PetscSession() = default;
  PetscSession(const PetscSession&) = delete;
  PetscSession& operator=(const PetscSession&) = delete;
#if BPQL_PETSC
  ~PetscSession() {
    if (started_) StopPetscRuntime();
  }
  Status Start() {
    BPQL_RETURN_IF_ERROR(StartPetscRuntime());
    started_ = true;
    return Status::Ok();
  }
  int rank() const { return started_ ? PetscRank() : 0; }
  // Split results: the other ranks serve their rows until rank 0 is done writing.
  Status Serve(const VerifyResult& result) const { return ServeSplitResult(result); }
  Status End(Status outcome) const {
    EndSplitResult(outcome);
    return outcome;
  }
  Status WriteVectors(const VerifyResult& result, const std::string& dir, PetscFiles* files) const {
    return WritePetscVectors(result, dir, files);
  }
  Status CommitVectors(const PetscFiles& files, bool keep) const { return CommitPetscVectors(files, keep); }
  Status Agree(const Status& local, std::uint64_t digest) const { return AgreeAcrossRanks(local, digest); }

 private:
  bool started_ = false;
#else
  Status Start() { return Status::Ok(); }
  int rank() const { return 0; }
  Status Serve(const VerifyResult&) const { return Status::Ok(); }
  Status End(Status outcome) const { return outcome; }
  Status WriteVectors(const VerifyResult&, const std::string&, PetscFiles*) const { return Status::Ok(); }
  Status CommitVectors(const PetscFiles&, bool) const { return Status::Ok(); }
  Status Agree(const Status& local, std::uint64_t) const { return local; }
#endif
};

// What the ranks of one petsc run must agree on (AgreeAcrossRanks): the command line and the
// MDP it loaded, by FNV-1a over their bytes.
std::uint64_t RequestDigest(const std::vector<std::string>& argv, const FiniteMdp& mdp) {
  std::uint64_t h = 1469598103934665603ull;
  auto add = [&h](const void* data, std::size_t size) {
    const auto* p = static_cast<const unsigned char*>(data);
    for (std::size_t i = 0; i < size; ++i) h = (h ^ p[i]) * 1099511628211ull;
  };
  for (const std::string& word : argv) add(word.c_str(), word.size() + 1);
  add(&mdp.num_states, sizeof mdp.num_states);
  add(&mdp.num_actions, sizeof mdp.num_actions);
  add(&mdp.discount, sizeof mdp.discount);
  add(mdp.rewards.data(), sizeof(double) * static_cast<std::size_t>(mdp.rewards.size()));
  for (const SparseRowMatrix& p : mdp.transitions) {  // what was loaded (nothing after a failed read)
    add(p.outerIndexPtr(), sizeof(*p.outerIndexPtr()) * static_cast<std::size_t>(p.outerSize() + 1));
    add(p.innerIndexPtr(), sizeof(*p.innerIndexPtr()) * static_cast<std::size_t>(p.nonZeros()));
    add(p.valuePtr(), sizeof(double) * static_cast<std::size_t>(p.nonZeros()));
  }
  return h;
}

// --export-madupite DIR: the augmented MDP in madupite's two files, and its options.
struct MadupiteExport {
  std::string dir;  // empty: no export
  PetscIntBits int_bits = PetscIntBits::k32;
};

Status WriteVerifyOutputs(const VerifyRequest& request, const FiniteMdp& mdp, const VerifyResult& result,
                          const RowMatrix& policy, const std::string& json_path, const std::string& write_mdp,
                          const std::string& write_policy, bool quiet, bool with_aux, int aux_delay,
                          std::int64_t aux_dense_limit, const MadupiteExport& madupite);

// The options of `bpql verify`, as parsed: the words and texts before they are checked and
// turned into VerifyOptions (CheckVerifyArgs).
struct VerifyArgs {
  ProblemArgs problem;
  std::string weights = "stationary", json_path, method = "auto", memory_limit, write_mdp, write_policy,
              engine = "auto", progress = "auto", threads, petsc_out, petsc_operators = "shell",
              petsc_modulus = "power";
  double alpha = 0.0;
  int aux_delay = 0;
  bool with_aux = false;
  std::int64_t aux_dense_limit = 2000;
  MadupiteExport madupite;
  int madupite_bits = 32;
  VerifyOptions options;
  bool quiet = false, help = false;
};

// The command's options, their defaults and help, bound to `a`.
void AddVerifyOptions(po::options_description& desc, VerifyArgs& a) {
  AddProblemOptions(desc, a.problem, "two-state", 2, "softmax:1:1");
  desc.add_options()
      ("alpha", po::value(&a.alpha)->default_value(0.0), "soft-evaluation temperature alpha >= 0 (0: ordinary evaluation)")
      ("weights", po::value(&a.weights)->default_value("stationary")->value_name("W"),
       "weights of the projection: stationary (the hypothesis of Proposition 3.2), uniform, or FILE "
       "(a JSON array of j non-negative numbers)")
      ("json", po::value(&a.json_path)->value_name("OUT"), "write the bpql-verify/1 result to OUT (atomically)")
      ("method", po::value(&a.method)->default_value("auto"),
       "linear solves: auto (sparse LU up to --direct-limit augmented states, iterative beyond), direct, iterative")
      ("direct-limit", po::value(&a.options.solve.direct_limit)->default_value(a.options.solve.direct_limit),
       "largest j solved by sparse LU under --method auto")
      ("engine", po::value(&a.engine)->default_value("auto"),
       "explicit (forms B and P-bar; the reference), matrix-free (O(j) memory, Krylov solves, streamed "
       "beliefs, power-method modulus), petsc (the matrix-free computation over MPI ranks: mpirun -n K bpql "
       "verify --engine petsc ...; PETSc options in PETSC_OPTIONS; docs/distributed.md), or auto (matrix-free "
       "above --explicit-limit augmented states)")
      ("petsc-out", po::value(&a.petsc_out)->value_name("DIR"),
       "petsc engine: also write rho, the weights, V-bar and Q-bar as PETSc binary vectors (stationary.petsc, "
       "weights.petsc, augmented_values.petsc, augmented_q.petsc) into the existing directory DIR, for petsc4py "
       "(docs/distributed.md)")
      ("petsc-operators", po::value(&a.petsc_operators)->value_name("KIND"),
       "petsc engine: how P-bar, its transpose, B and B^T are applied: shell (matrix-free passes, the default) or "
       "assembled (distributed sparse matrices, PETSc MPIAIJ, built once: P-bar with b m entries a row, B with n; "
       "counted in the memory estimate; for comparison, docs/distributed.md)")
      ("petsc-modulus", po::value(&a.petsc_modulus)->default_value("power")->value_name("M"),
       "petsc engine: the W-norm modulus by the power method (power: a lower bound, --modulus-iterations) or as "
       "the largest singular value of D^1/2 A D^-1/2 by a SLEPc SVD (slepc: its residual test at the relative "
       "tolerance 1e-6, the value then ~1e-11 close; -svd_type, -svd_tol, -svd_monitor in PETSC_OPTIONS; docs/distributed.md)")
      ("threads", po::value(&a.threads)->value_name("N"),
       "threads of the matrix-free engine: auto (every CPU this process may use) or a count; "
       "default: OMP_NUM_THREADS when set, auto otherwise")
      ("explicit-limit", po::value(&a.options.explicit_limit)->default_value(a.options.explicit_limit),
       "largest j run by the explicit engine under --engine auto")
      ("krylov-tolerance", po::value(&a.options.krylov_tolerance)->default_value(a.options.krylov_tolerance, "1e-10"),
       "matrix-free engine: relative residual of every Krylov solve")
      ("modulus-iterations", po::value(&a.options.modulus_iterations)->default_value(a.options.modulus_iterations),
       "matrix-free engine: power-method cap for the W-norm modulus (stops earlier at a relative change of 1e-9)")
      ("tolerance", po::value(&a.options.iteration.tolerance)->default_value(a.options.iteration.tolerance, "1e-12"),
       "error tolerance of the projected iterations: stop when the step times gamma/(1-gamma) is below it (relative to the iterate)")
      ("max-iterations", po::value(&a.options.iteration.max_iterations)->default_value(a.options.iteration.max_iterations),
       "iteration cap of the projected iterations")
      ("aux-delay", po::value(&a.aux_delay)->value_name("N"),
       "also compute the auxiliary-delay objects for a critic on the N-delayed augmented state, 0 <= N <= --delay "
       "(docs/aux-delay.md; explicit engine only): adds the aux_delay object to the JSON and a few report lines")
      ("aux-dense-limit", po::value(&a.aux_dense_limit)->default_value(a.aux_dense_limit),
       "largest number of N-delayed states for which --aux-delay computes the (dense) contraction numbers")
      ("memory-limit", po::value(&a.memory_limit)->value_name("SIZE"),
       "refuse requests estimated above SIZE (e.g. 8G); default: the machine's available memory")
      ("write-mdp", po::value(&a.write_mdp)->value_name("FILE"), "also write the MDP as bpql-mdp/1")
      ("write-policy", po::value(&a.write_policy)->value_name("FILE"), "also write the augmented policy as bpql-policy/1")
      ("export-madupite", po::value(&a.madupite.dir)->value_name("DIR"),
       "also write the augmented MDP of --delay (n*m^d states; the MDP itself for --delay 0) in madupite's layout "
       "into the existing directory DIR: P.bin (transitions, PETSc binary (j*m) x j), g.bin (expected rewards, j x m) "
       "and madupite.options (-mode MAXREWARD -discount_factor GAMMA, for -options_file); docs/madupite.md")
      ("export-madupite-int", po::value(&a.madupite_bits)->default_value(32)->value_name("BITS"),
       "PetscInt width of --export-madupite: 32 (a default PETSc build, madupite's) or 64 (64-bit indices, Debian's petsc64)")
      ("progress", po::value<std::string>(&a.progress)->default_value("auto"),
       "phase-by-phase progress on stderr: yes, no, or auto (yes for a terminal and j >= 10^6)")
      ("quiet", po::bool_switch(&a.quiet), "no report on stdout")
      ("help,h", po::bool_switch(&a.help), "show this help");
}

// The checks of the options that need no MDP, in the order of the command line's messages;
// they fill a.options' engine, threads, PETSc choices and memory limit.
Status CheckVerifyArgs(const po::variables_map& vm, VerifyArgs& a) {
  a.problem.discount_given = vm.count("discount") > 0;
  a.with_aux = vm.count("aux-delay") > 0;
  if (a.with_aux && (a.aux_delay < 0 || a.aux_delay > a.problem.delay))
    return Status::InvalidArgument(
        fmt::format("--aux-delay: {} is not in 0..{} (0 <= n <= --delay)", a.aux_delay, a.problem.delay));
  if (!HasProblemSource(a.problem)) a.problem.toy = "two-state";

  if (!a.memory_limit.empty())
    BPQL_RETURN_IF_ERROR(ParseByteSize(a.memory_limit, "--memory-limit", &a.options.memory_limit_bytes));
  if (!a.threads.empty()) {
    int count = 0;
    BPQL_RETURN_IF_ERROR(ParseThreadCount(a.threads, "--threads", &count));
    a.options.threads = a.threads == "auto" ? 0 : count;
  } else {
    BPQL_RETURN_IF_ERROR(CheckThreadsEnvironment());  // it sets the count: checked as --threads is
  }
  BPQL_RETURN_IF_ERROR(ParseVerifyEngine(a.engine, "--engine", true, &a.options.engine));
  const bool petsc = a.options.engine == VerifyEngine::kPetsc;
  if (vm.count("petsc-out") > 0) {
    if (!petsc) return Status::InvalidArgument("--petsc-out: only with --engine petsc");
    std::error_code error;
    if (a.petsc_out.empty() || !std::filesystem::is_directory(a.petsc_out, error) || ::access(a.petsc_out.c_str(), W_OK) != 0)
      return Status::InvalidArgument(fmt::format("--petsc-out: '{}' is not a writable directory", a.petsc_out));
  }
  if (vm.count("petsc-operators") > 0) {
    if (!petsc) return Status::InvalidArgument("--petsc-operators: only with --engine petsc");
    if (a.petsc_operators == "assembled") a.options.petsc_operators = PetscOperators::kAssembled;
    else if (a.petsc_operators != "shell")
      return Status::InvalidArgument(
          fmt::format("--petsc-operators: '{}' is not shell or assembled", a.petsc_operators));
  }
  if (a.petsc_modulus != "power" && a.petsc_modulus != "slepc")
    return Status::InvalidArgument(fmt::format("--petsc-modulus: '{}' is not power or slepc", a.petsc_modulus));
  if (vm.count("petsc-modulus") > 0 && !vm["petsc-modulus"].defaulted() && !petsc)
    return Status::InvalidArgument("--petsc-modulus: only with --engine petsc");
  if (a.petsc_modulus == "slepc") {
#if BPQL_PETSC
    if (!PetscEngineHasSlepc()) return Status::InvalidArgument(kNoSlepcMessage);
#endif
    a.options.petsc_modulus = PetscModulus::kSlepc;
  }
  if (vm.count("export-madupite") > 0) {
    std::error_code error;
    if (a.madupite.dir.empty() || !std::filesystem::is_directory(a.madupite.dir, error) ||
        ::access(a.madupite.dir.c_str(), W_OK) != 0)
      return Status::InvalidArgument(fmt::format("--export-madupite: '{}' is not a writable directory", a.madupite.dir));
  }
  if (a.madupite_bits != 32 && a.madupite_bits != 64)
    return Status::InvalidArgument(fmt::format("--export-madupite-int: {} is not 32 or 64", a.madupite_bits));
  a.madupite.int_bits = a.madupite_bits == 64 ? PetscIntBits::k64 : PetscIntBits::k32;
  return Status::Ok();
}

// Everything up to the engine's first collective call, checked by each rank on its own: the
// request (options, MDP, policy, weights) and the outputs (rank 0, `writer`, alone writes them).
Status PrepareVerifyRequest(const po::variables_map& vm, bool writer, VerifyArgs& a, VerifyRequest* request_out,
                            FiniteMdp* mdp_out, RowMatrix* policy_out) {
  VerifyRequest& request = *request_out;
  FiniteMdp& mdp = *mdp_out;
  RowMatrix& policy = *policy_out;
  const bool petsc = a.options.engine == VerifyEngine::kPetsc;
  a.options.delay = a.problem.delay;
  a.options.alpha = a.alpha;
  const Status method = ParseSolveMethod(a.method, "--method", &a.options.solve.method);  // refused after the options
  a.options.stationary.method = a.options.solve.method;
  a.options.stationary.direct_limit = a.options.solve.direct_limit;
  a.options.weight_source = a.weights;
  a.options.weight_kind = ParseWeightKind(a.weights);
  // The request is built as its inputs arrive, each refused as soon as it is known: the
  // options now, the MDP (its augmented space, the engine, the memory estimate) once loaded,
  // the policy and the weights last (bpql/verify/verify_request.hpp).
  BPQL_RETURN_IF_ERROR(VerifyRequest::Create(std::move(a.options), &request));
  BPQL_RETURN_IF_ERROR(method);
  if (a.progress != "yes" && a.progress != "no" && a.progress != "auto")
    return Status::InvalidArgument(fmt::format("--progress: '{}' is not yes, no or auto", a.progress));
  // Outputs are checked before the work, not after it, and two of them may not be one file.
  std::vector<NamedOutput> named;
  for (const auto& [path, option] : {std::pair{a.json_path, "--json"}, std::pair{a.write_mdp, "--write-mdp"},
                                     std::pair{a.write_policy, "--write-policy"}})
    if (vm.count(option + 2)) named.push_back({option, path});
  if (!a.madupite.dir.empty())
    for (const char* name : {"P.bin", "g.bin", "madupite.options"})
      named.push_back({"--export-madupite", (std::filesystem::path(a.madupite.dir) / name).string()});
  // Rank 0 alone writes the outputs, so it alone checks them (the agreement tells the others).
  if (writer) BPQL_RETURN_IF_ERROR(CheckWritableOutputs(named));
  // A Garnet is refused before it is generated when the request as a whole will not fit.
  a.problem.memory_limit_bytes = request.options().memory_limit_bytes;
  a.problem.check_request = [&request](int n, int m, int b) { return request.CheckSize(n, m, b); };
  BPQL_RETURN_IF_ERROR(LoadProblemMdp(a.problem, &mdp));
  // Refuses oversized requests before building the policy (itself j x m).
  BPQL_RETURN_IF_ERROR(request.SetMdp(mdp));
  if (a.with_aux) BPQL_RETURN_IF_ERROR(CheckAuxDelayRequest(request, a.aux_delay, a.aux_dense_limit));
  const AugmentedSpace& space = request.space();
  if (!a.madupite.dir.empty()) {
    // The export is written while the result is alive: both estimates together.
    MemoryEstimate both = EstimateMadupiteExport(mdp, space, a.madupite.int_bits);
    both.bytes = SaturatedBytes(static_cast<double>(both.bytes) + static_cast<double>(request.memory().bytes));
    both.breakdown = request.memory().breakdown + "; then " + both.breakdown;
    BPQL_RETURN_IF_ERROR(both.Check(request.options().memory_limit_bytes));
    if (a.madupite.int_bits == PetscIntBits::k32 && space.size() * mdp.num_actions > 2147483647)
      return Status::InvalidArgument(fmt::format(
          "--export-madupite: {} x {} augmented (s, a) rows do not fit 32-bit PetscInt: give --export-madupite-int 64",
          space.size(), mdp.num_actions));
  }
  request.set_progress(writer && (a.progress == "yes" || (a.progress == "auto" && space.size() >= 1000000 && ::isatty(2))));
  request.set_timing_lines(writer);
  // The petsc engine keeps its results split across the ranks (rank 0 gathers them piece by
  // piece as it writes the document), and a policy generated row by row (uniform, softmax)
  // is generated by the engine, each rank its own rows in its layout; files, lifted policies
  // and --write-policy take the whole policy on every rank.
  request.set_split_results(petsc);
  GeneratedPolicy generated;
  bool policy_generated = false;
  if (petsc && a.write_policy.empty()) BPQL_RETURN_IF_ERROR(ProblemGeneratedPolicy(a.problem, &generated, &policy_generated));
  if (!policy_generated) BPQL_RETURN_IF_ERROR(LoadProblemPolicy(a.problem, mdp, space, &policy));
  if (request.options().weight_kind == WeightKind::kFile) {
    Eigen::VectorXd file_weights;
    BPQL_RETURN_IF_ERROR(ReadWeightsFile(a.weights, space.size(), &file_weights));
    request.set_file_weights(std::move(file_weights));
  }
  if (policy_generated) BPQL_RETURN_IF_ERROR(request.SetGeneratedPolicy(generated));
  else BPQL_RETURN_IF_ERROR(request.SetPolicy(policy));
  return Status::Ok();
}

// The whole command: prints its help or its report; the outcome goes to the one exit path.
Status VerifyCommand(const std::vector<std::string>& argv) {
  VerifyArgs a;
  po::options_description desc(
      "bpql verify: every exact tabular quantity of a constant-delay MDP (augmented chain, stationary\n"
      "distribution, belief projection, beta values, both beta Q fixed points, contraction) and the\n"
      "paper's checks on them.\n\nusage: bpql verify [OPTIONS]\n\noptions");
  AddVerifyOptions(desc, a);
  po::variables_map vm;
  BPQL_RETURN_IF_ERROR(ParseArguments("verify", desc, argv, &vm));
  if (a.help) {
    std::cout << desc << "\nExit status: 0 success, 2 bad input or a request refused up front, 1 a failure while running,\n3 a result that is not finite (NaN or infinite).\n";
    return Status::Ok();
  }
  BPQL_RETURN_IF_ERROR(CheckVerifyArgs(vm, a));
  // The request's count for the whole command: the engines, and the JSON writers after them.
  const ScopedParallelThreads command_threads(a.options.threads);
  // The petsc engine's runtime (MPI through PETSc) lives until the command returns, on every
  // rank; only rank 0 writes outputs (and ReportFailure prints from rank 0 only).
  PetscSession petsc_session;
  const bool petsc = a.options.engine == VerifyEngine::kPetsc;
  if (petsc) BPQL_RETURN_IF_ERROR(petsc_session.Start());
  const bool writer = petsc_session.rank() == 0;
  // Checked by each rank on its own and then agreed by all (AgreeAcrossRanks): a rank that
  // cannot read --mdp, or was given another --delay, stops every rank with its message
  // instead of leaving them waiting.
  VerifyRequest request;
  FiniteMdp mdp;
  RowMatrix policy;
  Status prepared = PrepareVerifyRequest(vm, writer, a, &request, &mdp, &policy);
  if (petsc) prepared = petsc_session.Agree(prepared, RequestDigest(argv, mdp));
  BPQL_RETURN_IF_ERROR(prepared);
  VerifyResult result;
  BPQL_RETURN_IF_ERROR(bpql::RunVerify(request, &result));
  // --petsc-out: written by all ranks together under temporary names, put in place by rank 0
  // once the other outputs are.
  PetscFiles petsc_files;
  if (!a.petsc_out.empty()) BPQL_RETURN_IF_ERROR(petsc_session.WriteVectors(result, a.petsc_out, &petsc_files));
  if (!writer) return petsc_session.Serve(result);  // rank 0 asks for our rows as it writes
  Status written = WriteVerifyOutputs(request, mdp, result, policy, a.json_path, a.write_mdp, a.write_policy, a.quiet,
                                      a.with_aux, a.aux_delay, a.aux_dense_limit, a.madupite);
  if (!petsc_files.empty()) {
    const Status committed = petsc_session.CommitVectors(petsc_files, written.ok());
    if (written.ok()) written = committed;
  }
  return petsc ? petsc_session.End(written) : written;
}

// Rank 0's part of the command after a successful run: every output, then the report.
Status WriteVerifyOutputs(const VerifyRequest& request, const FiniteMdp& mdp, const VerifyResult& result,
                          const RowMatrix& policy, const std::string& json_path, const std::string& write_mdp,
                          const std::string& write_policy, bool quiet, bool with_aux, int aux_delay,
                          std::int64_t aux_dense_limit, const MadupiteExport& madupite) {
  const AugmentedSpace& space = request.space();
  AuxDelayResult aux;
  if (with_aux) BPQL_RETURN_IF_ERROR(RunAuxDelay(request, result, aux_delay, aux_dense_limit, &aux));
  // All outputs appear together, or none does (a later one failing removes nothing, and
  // nothing is renamed into place before every one has been written).
  StagedOutputs outputs;
  if (!json_path.empty()) {
    if (with_aux)
      BPQL_RETURN_IF_ERROR(
          StageVerifyResult(&outputs, json_path, mdp, result, nlohmann::json{{"aux_delay", AuxDelayJson(aux)}}));
    else
      BPQL_RETURN_IF_ERROR(StageVerifyResult(&outputs, json_path, mdp, result));
  }
  if (!write_mdp.empty())
    BPQL_RETURN_IF_ERROR(outputs.Stage(write_mdp, MdpToJson(mdp).dump(1) + "\n"));
  if (!write_policy.empty())
    BPQL_RETURN_IF_ERROR(StagePolicyFile(&outputs, write_policy, space, policy));
  if (!madupite.dir.empty()) {
    const std::filesystem::path dir(madupite.dir);
    BPQL_RETURN_IF_ERROR(StageMadupiteFiles(&outputs, (dir / "P.bin").string(), (dir / "g.bin").string(), mdp, space,
                                            MadupiteMode::kMaxReward, madupite.int_bits,
                                            request.options().memory_limit_bytes));
    // A PETSc options file (madupite's mandatory options), for `-options_file DIR/madupite.options`.
    BPQL_RETURN_IF_ERROR(outputs.Stage(
        (dir / "madupite.options").string(),
        fmt::format("# bpql verify --export-madupite: the augmented MDP of delay {} ({} states, {} actions)\n"
                    "-mode MAXREWARD\n-discount_factor {:.17g}\n",
                    space.delay(), space.size(), space.num_actions(), mdp.discount)));
  }
  BPQL_RETURN_IF_ERROR(outputs.Commit());
  if (!quiet) std::fputs(VerifyReport(mdp, result).c_str(), stdout);
  if (!quiet && with_aux) std::fputs(AuxDelayReport(aux, result.gamma).c_str(), stdout);
  return Status::Ok();
}

}  // namespace

int RunVerify(const std::vector<std::string>& argv) { return ReportFailure("verify", VerifyCommand(argv)); }

}  // namespace bpql::cli
