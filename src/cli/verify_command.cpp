#include <cstdio>

#include "commands.hpp"

namespace bpql::cli {

int RunVerify(const std::vector<std::string>&) {
  std::fprintf(stderr, "bpql verify: not built yet\n");
  return kExitFailure;
}

}  // namespace bpql::cli
