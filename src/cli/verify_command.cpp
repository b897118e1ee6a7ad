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
#include "bpql/verify/verify_settings.hpp"
#if BPQL_PETSC
#include "bpql/verify/petsc_runtime.hpp"
#endif
#include "commands.hpp"
#include "option_rows.hpp"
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

// The options of `bpql verify`: the MDP's source (problem_options.hpp) and the table of
// verify's settings (bpql/verify/verify_settings.hpp), the one Python's bpql.verify reads.
struct VerifyArgs {
  ProblemArgs problem;
  VerifySettings settings;
  MadupiteExport madupite;
};

// The command's options, their defaults and help.
void AddVerifyOptions(po::options_description& desc, const VerifyArgs& a) {
  AddProblemOptions(desc, a.problem, ProblemRowSet::kSource);
  AddOptionRows(VerifySettingRows(), a.settings, &desc);
  AddHelpOption(&desc);
}

// Every option read and checked, in the table's order, before anything else happens; then the
// command line's own checks (its output folders, SLEPc in this build).
Status CheckVerifyArgs(const po::variables_map& vm, VerifyArgs& a) {
  BPQL_RETURN_IF_ERROR(ApplyProblemOptions(vm, ProblemRowSet::kSource, &a.problem));
  BPQL_RETURN_IF_ERROR(ApplyOptionRows(VerifySettingRows(), vm, &a.settings));
  BPQL_RETURN_IF_ERROR(CheckOptionRanges(VerifySettingRows(), a.settings));
  BPQL_RETURN_IF_ERROR(ResolveVerifySettings(true, &a.settings));
  a.problem.delay = a.settings.delay;
  a.problem.policy = a.settings.policy;
  const VerifySettings& s = a.settings;
  for (const auto& [dir, option] : {std::pair{s.petsc_out, "--petsc-out"}, std::pair{s.export_madupite, "--export-madupite"}}) {
    std::error_code error;
    if (Given(vm, option + 2) && (!std::filesystem::is_directory(dir, error) || ::access(dir.c_str(), W_OK) != 0))
      return Status::InvalidArgument(fmt::format("{}: '{}' is not a writable directory", option, PrintableText(dir)));
  }
#if BPQL_PETSC
  if (s.options.petsc_modulus == PetscModulus::kSlepc && !PetscEngineHasSlepc())
    return Status::InvalidArgument(kNoSlepcMessage);
#endif
  a.madupite.dir = s.export_madupite;
  a.madupite.int_bits = s.export_madupite_int == 64 ? PetscIntBits::k64 : PetscIntBits::k32;
  return Status::Ok();
}

// Everything up to the engine's first collective call, checked by each rank on its own: the
// request (options, MDP, policy, weights) and the outputs (rank 0, `writer`, alone writes them).
Status PrepareVerifyRequest(const po::variables_map& vm, bool writer, VerifyArgs& a, VerifyRequest* request_out,
                            FiniteMdp* mdp_out, RowMatrix* policy_out) {
  VerifyRequest& request = *request_out;
  FiniteMdp& mdp = *mdp_out;
  RowMatrix& policy = *policy_out;
  const VerifySettings& s = a.settings;
  const bool petsc = s.options.engine == VerifyEngine::kPetsc;
  // The request is built as its inputs arrive, each refused as soon as it is known: the
  // options now, the MDP (its augmented space, the engine, the memory estimate) once loaded,
  // the policy and the weights last (bpql/verify/verify_request.hpp).
  BPQL_RETURN_IF_ERROR(VerifyRequest::Create(s.options, &request));
  // Outputs are checked before the work, not after it, and two of them may not be one file.
  std::vector<NamedOutput> named;
  for (const auto& [path, option] : {std::pair{s.json, "--json"}, std::pair{s.write_mdp, "--write-mdp"},
                                     std::pair{s.write_policy, "--write-policy"}})
    if (Given(vm, option + 2)) named.push_back({option, path});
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
  if (s.aux_delay_given) BPQL_RETURN_IF_ERROR(CheckAuxDelayRequest(request, s.aux_delay, s.aux_dense_limit));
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
  request.set_progress(writer && (s.progress == 1 || (s.progress == 2 && space.size() >= 1000000 && ::isatty(2))));
  request.set_timing_lines(writer);
  // The petsc engine keeps its results split across the ranks (rank 0 gathers them piece by
  // piece as it writes the document), and a policy generated row by row (uniform, softmax)
  // is generated by the engine, each rank its own rows in its layout; files, lifted policies
  // and --write-policy take the whole policy on every rank.
  request.set_split_results(petsc);
  GeneratedPolicy generated;
  bool policy_generated = false;
  if (petsc && s.write_policy.empty()) BPQL_RETURN_IF_ERROR(ProblemGeneratedPolicy(a.problem, &generated, &policy_generated));
  if (!policy_generated) BPQL_RETURN_IF_ERROR(LoadProblemPolicy(a.problem, mdp, space, &policy));
  if (request.options().weight_kind == WeightKind::kFile) {
    Eigen::VectorXd file_weights;
    BPQL_RETURN_IF_ERROR(ReadWeightsFile(s.weights, space.size(), &file_weights));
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
  if (vm.count("help")) {
    std::cout << desc << "\nExit status: 0 success, 2 bad input or a request refused up front, 1 a failure while running,\n3 a result that is not finite (NaN or infinite).\n";
    return Status::Ok();
  }
  BPQL_RETURN_IF_ERROR(CheckVerifyArgs(vm, a));
  // The request's count for the whole command: the engines, and the JSON writers after them.
  const ScopedParallelThreads command_threads(a.settings.options.threads);
  // The petsc engine's runtime (MPI through PETSc) lives until the command returns, on every
  // rank; only rank 0 writes outputs (and ReportFailure prints from rank 0 only).
  PetscSession petsc_session;
  const bool petsc = a.settings.options.engine == VerifyEngine::kPetsc;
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
  const VerifySettings& s = a.settings;
  if (!s.petsc_out.empty()) BPQL_RETURN_IF_ERROR(petsc_session.WriteVectors(result, s.petsc_out, &petsc_files));
  if (!writer) return petsc_session.Serve(result);  // rank 0 asks for our rows as it writes
  Status written = WriteVerifyOutputs(request, mdp, result, policy, s.json, s.write_mdp, s.write_policy, s.quiet,
                                      s.aux_delay_given, s.aux_delay, s.aux_dense_limit, a.madupite);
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
