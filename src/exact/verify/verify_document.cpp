// The bpql-verify/1 document of a VerifyResult (verify.hpp; ../shared/spec): as a tree, and
// streamed to a file with its arrays written piece by piece (split results included).
#include "bpql/verify/verify.hpp"

#include <fmt/format.h>

#include <cmath>
#include <string>
#include <vector>

#include "bpql/io/mdp_io.hpp"
#include "bpql/support/file_io.hpp"
#include "bpql/support/json_stream.hpp"

namespace bpql {

namespace {

nlohmann::json VectorJson(const Eigen::VectorXd& v) {
  nlohmann::json a = nlohmann::json::array();
  for (Eigen::Index i = 0; i < v.size(); ++i) a.push_back(v[i]);
  return a;
}

template <typename Matrix>
nlohmann::json MatrixJson(const Matrix& x) {
  nlohmann::json rows = nlohmann::json::array();
  for (Eigen::Index i = 0; i < x.rows(); ++i) {
    nlohmann::json row = nlohmann::json::array();
    for (Eigen::Index k = 0; k < x.cols(); ++k) {
      const double v = x(i, k);
      if (std::isfinite(v)) row.push_back(v);
      else row.push_back(nullptr);
    }
    rows.push_back(std::move(row));
  }
  return rows;
}

nlohmann::json NumberOrNull(double v) { return std::isfinite(v) ? nlohmann::json(v) : nlohmann::json(nullptr); }

}  // namespace

namespace {

// Every key of the document but its arrays.
nlohmann::json VerifyScalarsJson(const FiniteMdp& mdp, const VerifyResult& r) {
  nlohmann::json doc;
  doc["format"] = "bpql-verify/1";
  doc["mdp_name"] = mdp.name;
  doc["num_states"] = r.space.num_states();
  doc["num_actions"] = r.space.num_actions();
  doc["delay"] = r.space.delay();
  doc["discount"] = r.gamma;
  doc["alpha"] = r.alpha;
  doc["augmented_states"] = r.space.size();
  doc["weights"] = r.weight_source;
  doc["irreducible"] = r.stationary.irreducible;
  doc["residual_w_norm"] = r.residual_w_norm;
  doc["projection_w_error"] = r.projection_w_error;
  doc["contraction"] = {{"gamma", r.gamma},
                        {"modulus", NumberOrNull(r.contraction.modulus)},
                        {"spectral_radius", r.contraction.spectral_radius},
                        {"bounded", r.contraction.bounded}};
  // Additions beyond the contract's minimum.
  doc["q_residual_w_norm"] = r.q_residual_w_norm;
  nlohmann::json phases = nlohmann::json::object();
  for (const auto& [name, seconds] : r.phase_seconds) phases[name] = seconds;
  doc["diagnostics"] = {
      {"seconds_by_phase", phases},
      {"engine", r.engine},
      {"modulus_exact", r.modulus_exact},
      {"modulus_method", r.modulus_method},
      {"modulus_power_iterations", r.modulus_iterations},
      {"modulus_last_relative_change", r.modulus_change},
      {"seconds_modulus", r.seconds_modulus},
      {"krylov_iterations", {{"stationary", r.krylov_iterations_stationary}, {"values", r.krylov_iterations_values},
                             {"beta_q_projected", r.krylov_iterations_beta_q}}},
      {"stationary_method", SolveMethodName(r.stationary.method_used)},
      {"stationary_residual_l1", r.stationary.residual_l1},
      {"closed_classes", r.stationary.classes.num_closed_classes()},
      {"transient_states", r.stationary.classes.num_transient},
      {"value_method", SolveMethodName(r.augmented.method_used)},
      {"value_bellman_residual", r.augmented.bellman_residual},
      {"gram_rank", r.gram.rank},
      {"gram_condition", NumberOrNull(r.gram.condition)},
      {"beta_values_iterations", r.beta_values.iterations},
      {"beta_values_iteration_converged", r.beta_values.converged},
      {"beta_values_iteration_difference", NumberOrNull(r.beta_values.max_difference)},
      {"beta_q_iterations", r.beta_q_projected.iterations},
      {"beta_q_iteration_converged", r.beta_q_projected.converged},
      {"beta_q_iteration_difference", NumberOrNull(r.beta_q_projected.max_difference)},
      {"beta_q_sampled_residual", r.beta_q_sampled.bellman_residual},
      {"seconds_total", r.seconds_total},
      {"seconds_beta_q_sampled", r.seconds_sampled}};
  return doc;
}

// A j-sized array of split results, gathered piece by piece (VerifyResult::split_rows) and
// written as WriteJsonNumbers (width 1) or WriteJsonRows (width m) write the whole array.
void WriteSplitArray(std::ostream& out, const VerifyResult& r, int which, int width) {
  fmt::memory_buffer buf;
  buf.push_back('[');
  bool first = true;
  r.split_rows(r, which, [&](const double* data, std::int64_t rows) {
    for (std::int64_t i = 0; i < rows; ++i) {
      if (!first) {
        if (width == 1) buf.push_back(',');
        else buf.append(std::string_view(",\n"));
      }
      first = false;
      if (width > 1) buf.push_back('[');
      for (int k = 0; k < width; ++k) {
        if (k > 0) buf.push_back(',');
        AppendJsonNumber(data[i * width + k], &buf);
      }
      if (width > 1) buf.push_back(']');
      if (buf.size() > (1 << 16)) {
        out.write(buf.data(), static_cast<std::streamsize>(buf.size()));
        buf.clear();
      }
    }
  });
  buf.push_back(']');
  out.write(buf.data(), static_cast<std::streamsize>(buf.size()));
}

// The arrays of the document, in the order they are written.
std::vector<JsonMemberWriter> VerifyArrayWriters(const VerifyResult& r) {
  const auto numbers = [](const Eigen::VectorXd& v) { return [&v](std::ostream& o) { WriteJsonNumbers(o, v); }; };
  const auto rows = [](const auto& x) { return [&x](std::ostream& o) { WriteJsonRows(o, x); }; };
  std::vector<JsonMemberWriter> writers = {{"beta_values", numbers(r.beta_values.direct)},
                                           {"beta_values_least_squares", numbers(r.beta_values_least_squares)},
                                           {"beta_q_projected", rows(r.beta_q_projected.direct)},
                                           {"beta_q_sampled", rows(r.beta_q_sampled.q)},
                                           {"beta_q_sampled_weight", rows(r.beta_q_sampled.weight)}};
  if (r.rows_split && r.split_rows != nullptr) {
    const int m = r.space.num_actions();
    const auto split = [&r](int which, int width) {
      return [&r, which, width](std::ostream& o) { WriteSplitArray(o, r, which, width); };
    };
    writers.emplace_back("stationary", split(VerifyResult::kSplitStationary, 1));
    writers.emplace_back("augmented_values", split(VerifyResult::kSplitValues, 1));
    writers.emplace_back("augmented_q", split(VerifyResult::kSplitQ, m));
  } else {
    writers.emplace_back("stationary", numbers(r.stationary.distribution));
    writers.emplace_back("augmented_values", numbers(r.augmented.values));
    writers.emplace_back("augmented_q", rows(r.augmented.q));
  }
  return writers;
}

}  // namespace

nlohmann::json VerifyResultToJson(const FiniteMdp& mdp, const VerifyResult& r) {
  nlohmann::json doc = VerifyScalarsJson(mdp, r);
  doc["stationary"] = VectorJson(r.stationary.distribution);
  doc["augmented_values"] = VectorJson(r.augmented.values);
  doc["augmented_q"] = MatrixJson(r.augmented.q);
  doc["beta_values"] = VectorJson(r.beta_values.direct);
  doc["beta_q_projected"] = MatrixJson(r.beta_q_projected.direct);
  doc["beta_q_sampled"] = MatrixJson(r.beta_q_sampled.q);
  doc["beta_values_least_squares"] = VectorJson(r.beta_values_least_squares);
  doc["beta_q_sampled_weight"] = MatrixJson(r.beta_q_sampled.weight);
  return doc;
}

Status StageVerifyResult(StagedOutputs* outputs, const std::string& path, const FiniteMdp& mdp, const VerifyResult& r) {
  BPQL_RETURN_IF_ERROR(CheckVerifyResultFinite(r));
  // Captured by value: standard output is written only at Commit.
  return outputs->Stage(path, [head = VerifyScalarsJson(mdp, r), tail = VerifyArrayWriters(r)](std::ostream& out) {
    WriteJsonObject(out, head, tail);
  });
}

Status StageVerifyResult(StagedOutputs* outputs, const std::string& path, const FiniteMdp& mdp, const VerifyResult& r,
                         const nlohmann::json& additions) {
  BPQL_RETURN_IF_ERROR(CheckVerifyResultFinite(r));
  nlohmann::json head = VerifyScalarsJson(mdp, r);
  for (const auto& [key, value] : additions.items()) head[key] = value;
  return outputs->Stage(path, [head = std::move(head), tail = VerifyArrayWriters(r)](std::ostream& out) {
    WriteJsonObject(out, head, tail);
  });
}

Status WriteVerifyResultFile(const std::string& path, const FiniteMdp& mdp, const VerifyResult& r) {
  StagedOutputs outputs;
  BPQL_RETURN_IF_ERROR(StageVerifyResult(&outputs, path, mdp, r));
  return outputs.Commit();
}

}  // namespace bpql
