// Reading and writing the contract's JSON formats: bpql-mdp/1, bpql-policy/1 and weight
// files. Every reader validates fully and names the file and offending entry on failure;
// writers replace their target atomically (temporary file, then rename).
#pragma once

#include <nlohmann/json.hpp>
#include <functional>
#include <ostream>
#include <string>

#include "bpql/delay/augmented.hpp"
#include "bpql/support/file_io.hpp"
#include "bpql/mdp/mdp.hpp"

namespace bpql {

/// Reads a bpql-mdp/1 file and validates it (ValidateMdp).
Status ReadMdpFile(const std::string& path, FiniteMdp* mdp);
/// Parses a bpql-mdp/1 document; `source` names it in messages.
Status ParseMdp(const nlohmann::json& doc, const std::string& source, FiniteMdp* mdp);
nlohmann::json MdpToJson(const FiniteMdp& mdp);

/// Reads a bpql-policy/1 file; its sizes and delay must match `space`.
Status ReadPolicyFile(const std::string& path, const AugmentedSpace& space, RowMatrix* policy);
Status ParsePolicy(const nlohmann::json& doc, const std::string& source, const AugmentedSpace& space,
                   RowMatrix* policy);
nlohmann::json PolicyToJson(const AugmentedSpace& space, const RowMatrix& policy);

/// Reads weights over augmented states: a JSON array of j non-negative finite numbers,
/// or an object {"weights": [...]}. Not all zero. They are normalised to sum 1.
Status ReadWeightsFile(const std::string& path, std::int64_t size, Eigen::VectorXd* weights);

/// Reads (ReadRegularFile) and parses a JSON file; errors name the file (and line/column for
/// syntax errors).
Status ReadJsonFile(const std::string& path, nlohmann::json* doc);
/// Stages a bpql-policy/1 file (as PolicyToJson, streamed) in `outputs`; `policy` must stay
/// alive until outputs->Commit().
[[nodiscard]] Status StagePolicyFile(StagedOutputs* outputs, const std::string& path, const AugmentedSpace& space,
                                     const RowMatrix& policy);
/// Writes a bpql-policy/1 file (as PolicyToJson, streamed) atomically.
Status WritePolicyFile(const std::string& path, const AugmentedSpace& space, const RowMatrix& policy);

}  // namespace bpql
