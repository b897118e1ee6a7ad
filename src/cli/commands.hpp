// Subcommands of the `bpql` executable. Each takes the arguments after its name and
// returns the process exit status: 0 success, 2 bad input or a refused request, 1 a
// failure while running, 3 a result that came out NaN or infinite.
#pragma once

#include <string>
#include <vector>

namespace bpql::cli {

inline constexpr int kExitOk = 0;
inline constexpr int kExitFailure = 1;
inline constexpr int kExitBadInput = 2;
inline constexpr int kExitNonFinite = 3;

struct Command {
  const char* name;
  const char* summary;
  int (*run)(const std::vector<std::string>& args);
};

int RunVerify(const std::vector<std::string>& args);
int RunLearn(const std::vector<std::string>& args);
int RunSweep(const std::vector<std::string>& args);
int RunTrain(const std::vector<std::string>& args);
int RunPlot(const std::vector<std::string>& args);

/// The table of subcommands, in the order `bpql --help` lists them.
const std::vector<Command>& Commands();

}  // namespace bpql::cli
