// bpql: the command-line front end. Thin: the commands, their options and the one exit path
// are the bpql_cli library (commands.hpp); all work is in the libraries (bpql_exact, and
// bpql_deep for train and plot, which a build with BPQL_DEEP=OFF leaves out).
#include <string>
#include <vector>

#include "bpql/support/allocation.hpp"
#include "commands.hpp"

int main(int argc, char** argv) {
  // Freed work arrays stay in the heap for the next phase (see allocation.hpp).
  bpql::KeepFreedMemoryInHeap();
  return bpql::cli::RunCommandLine(std::vector<std::string>(argv + 1, argv + argc));
}
