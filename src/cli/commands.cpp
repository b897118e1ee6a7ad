#include "commands.hpp"

#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <exception>
#include <new>
#include <thread>

#include "bpql/support/exit_status.hpp"
#include "bpql/support/file_io.hpp"
#include "bpql/support/version.hpp"

namespace bpql::cli {

int ExitStatus(const Status& status) { return CommandExitStatus(status); }

namespace {

// The rank an MPI launcher (mpirun, mpiexec) gave this process, from its environment (Open MPI,
// PMIx, MPICH's PMI), or 0 when not launched by one. Known before MPI starts, so that a refusal
// found on every rank alike is printed once, by rank 0.
int LaunchRank() {
  for (const char* name : {"OMPI_COMM_WORLD_RANK", "PMIX_RANK", "PMI_RANK"})
    if (const char* value = std::getenv(name); value != nullptr && *value != '\0') return std::atoi(value);
  return 0;
}

}  // namespace

int ReportFailure(const char* name, const Status& status) {
  if (!status.ok()) {
    if (LaunchRank() == 0) {
      std::fprintf(stderr, "bpql %s: %s\n", name, PrintableText(status.message()).c_str());
    } else {
      // Open MPI aborts the whole job, killing the other ranks, when one exits non-zero; a
      // rank other than 0 that exited first could take rank 0's one-line message with it
      // (seen with 3 ranks on 2 cores). Let rank 0 print and exit first.
      std::this_thread::sleep_for(std::chrono::milliseconds(500));
    }
  }
  return ExitStatus(status);
}

const std::vector<Command>& Commands() {
  static const std::vector<Command> commands = {
      {"verify", "exact tabular quantities of a CDMDP and checks of the paper's theory", RunVerify},
      {"learn", "tabular BPQL or a baseline in the CDMDP simulator, against the exact answers", RunLearn},
      {"sweep", "every learner's return against the delay, beside the exact optimum", RunSweep},
#if BPQL_DEEP
      {"train", "train a deep agent (BPQL and baselines) in a delayed environment", RunTrain},
      {"eval", "evaluate a training run's saved agent with the run's protocol", RunEval},
      {"plot", "learning curves of training runs on one PNG (gnuplot)", RunPlot},
      {"report", "agents compared over tasks and seeds: IQM with bootstrap intervals", RunReport},
#endif
  };
  return commands;
}

namespace {

void PrintUsage(std::FILE* out) {
  std::fprintf(out,
               "bpql: belief projection-based RL for environments with delayed feedback\n\n"
               "usage: bpql COMMAND [OPTIONS]    (bpql COMMAND --help for its options)\n"
               "       bpql --version\n\ncommands:\n");
  for (const auto& c : Commands()) std::fprintf(out, "  %-10s %s\n", c.name, c.summary);
}

}  // namespace

int RunCommandLine(const std::vector<std::string>& words) {
  if (words.empty()) {
    PrintUsage(stderr);
    return kExitBadInput;
  }
  const std::string& name = words.front();
  if (name == "--help" || name == "-h" || name == "help") {
    PrintUsage(stdout);
    return kExitOk;
  }
  if (name == "--version" || name == "-V") {
    // The Python package of the same build reports the same version (bpql.__version__).
    std::printf("bpql %s (git %s)\n", BuildVersion(), BuildCommit());
    return kExitOk;
  }
  const std::vector<std::string> args(words.begin() + 1, words.end());
  for (const auto& c : Commands()) {
    if (name != c.name) continue;
    // The commands report failures as Status; whatever still escapes as an exception is a
    // failure while running.
    try {
      return c.run(args);
    } catch (const std::bad_alloc&) {
      std::fprintf(stderr, "bpql %s: out of memory\n", c.name);
    } catch (const std::exception& e) {
      std::fprintf(stderr, "bpql %s: %s\n", c.name, PrintableText(e.what()).c_str());
    } catch (...) {
      std::fprintf(stderr, "bpql %s: unexpected error\n", c.name);
    }
    return kExitFailure;
  }
  std::fprintf(stderr, "bpql: unknown command '%s' (bpql --help lists them)\n", PrintableText(name).c_str());
  return kExitBadInput;
}

}  // namespace bpql::cli
