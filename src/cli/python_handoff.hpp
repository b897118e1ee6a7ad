// Runs trained on a Gymnasium task (config.json's env "python:gymnasium:ID") are made again only
// by Python: `bpql eval` and `bpql train --resume` hand them to the interpreter beside the bpql
// executable, which runs python/bpql/_command_line.py.
#pragma once

#include <string>
#include <vector>

#include "bpql/support/status.hpp"

namespace bpql::cli {

/// The Gymnasium id of the run in `run_dir` when its config.json records one
/// ("python:gymnasium:ID"), else empty (also when config.json cannot be read: the command
/// itself then reports why).
std::string GymnasiumTaskOfRun(const std::string& run_dir);

/// Replaces this process with `PYTHON -m bpql._command_line WORDS...`: the interpreter named by
/// the environment variable BPQL_PYTHON, else the python3 beside this executable (a venv's
/// bin/, where pip puts both). The words are passed as arguments, never through a shell. Returns
/// only on failure: InvalidArgument naming the run and the task when no interpreter is found,
/// IoError with the reason when it cannot be started.
[[nodiscard]] Status HandRunToPython(const std::string& run_dir, const std::string& task,
                                     const std::vector<std::string>& words);

}  // namespace bpql::cli
