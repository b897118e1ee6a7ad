// bpql: command-line front end. Thin: parsing and printing here, all work in the libraries
// (bpql_exact; bpql_deep for train and plot, which a build with BPQL_DEEP=OFF leaves out).
#include <cstdio>
#include <exception>
#include <new>
#include <string>
#include <vector>

#include "bpql/support/allocation.hpp"
#include "bpql/support/file_io.hpp"
#include "commands.hpp"

namespace bpql::cli {

const std::vector<Command>& Commands() {
  static const std::vector<Command> commands = {
      {"verify", "exact tabular quantities of a CDMDP and checks of the paper's theory", RunVerify},
      {"learn", "tabular BPQL or a baseline in the CDMDP simulator, against the exact answers", RunLearn},
      {"sweep", "every learner's return against the delay, beside the exact optimum", RunSweep},
#if BPQL_DEEP
      {"train", "train a deep agent (BPQL and baselines) in a delayed environment", RunTrain},
      {"plot", "learning curves of training runs on one PNG (gnuplot)", RunPlot},
#endif
  };
  return commands;
}

}  // namespace bpql::cli

namespace {

void PrintUsage(std::FILE* out) {
  std::fprintf(out,
               "bpql: belief projection-based RL for environments with delayed feedback\n\n"
               "usage: bpql COMMAND [OPTIONS]    (bpql COMMAND --help for its options)\n\ncommands:\n");
  for (const auto& c : bpql::cli::Commands()) std::fprintf(out, "  %-10s %s\n", c.name, c.summary);
}

}  // namespace

int main(int argc, char** argv) {
  // Freed work arrays stay in the heap for the next phase (see allocation.hpp).
  bpql::KeepFreedMemoryInHeap();
  if (argc < 2) {
    PrintUsage(stderr);
    return bpql::cli::kExitBadInput;
  }
  const std::string name = argv[1];
  if (name == "--help" || name == "-h" || name == "help") {
    PrintUsage(stdout);
    return bpql::cli::kExitOk;
  }
  std::vector<std::string> args(argv + 2, argv + argc);
  for (const auto& c : bpql::cli::Commands()) {
    if (name != c.name) continue;
    // The commands report failures as Status; whatever still escapes as an exception (an
    // allocation that failed, a library's error) ends the run here with one line and status 1,
    // never with std::terminate's abort (status 134).
    try {
      return c.run(args);
    } catch (const std::bad_alloc&) {
      std::fprintf(stderr, "bpql %s: out of memory\n", c.name);
    } catch (const std::exception& e) {
      std::fprintf(stderr, "bpql %s: %s\n", c.name, bpql::PrintableText(e.what()).c_str());
    } catch (...) {
      std::fprintf(stderr, "bpql %s: unexpected error\n", c.name);
    }
    return bpql::cli::kExitFailure;
  }
  std::fprintf(stderr, "bpql: unknown command '%s' (bpql --help lists them)\n", bpql::PrintableText(name).c_str());
  return bpql::cli::kExitBadInput;
}
