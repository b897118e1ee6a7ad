#include "bpql/io/mdp_io.hpp"

#include <fmt/format.h>
#include <unistd.h>

#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <sstream>
#include <vector>

#include "bpql/support/json_stream.hpp"
#include "bpql/delay/policy.hpp"

namespace bpql {

using nlohmann::json;

Status ReadJsonFile(const std::string& path, json* doc) {
  std::string text;
  BPQL_RETURN_IF_ERROR(ReadRegularFile(path, &text));
  try {
    *doc = json::parse(text);
  } catch (const json::exception& e) {
    // nlohmann's message: "[json.exception.parse_error.101] parse error at line 1, column 2: ..."
    // (out_of_range.406 for numbers such as 1e999 that overflow a double).
    std::string what = e.what();
    auto at = what.find("] ");
    if (at != std::string::npos) at += 2;
    return Status::InvalidArgument(
        fmt::format("{}: malformed JSON: {}", path, at == std::string::npos ? what : what.substr(at)));
  }
  return Status::Ok();
}

namespace {

Status GetInt(const json& doc, const std::string& source, const char* key, int* value) {
  if (!doc.contains(key)) return Status::InvalidArgument(fmt::format("{}: missing key '{}'", source, key));
  const json& v = doc[key];
  if (!v.is_number_integer()) return Status::InvalidArgument(fmt::format("{}: {}: must be an integer", source, key));
  const auto x = v.get<std::int64_t>();
  if (x < 0 || x > (1 << 30)) return Status::InvalidArgument(fmt::format("{}: {}: {} is out of range", source, key, x));
  *value = static_cast<int>(x);
  return Status::Ok();
}

Status GetNumber(const json& v, const std::string& source, const std::string& where, double* value) {
  if (!v.is_number()) return Status::InvalidArgument(fmt::format("{}: {}: must be a number", source, where));
  *value = v.get<double>();
  if (!std::isfinite(*value)) return Status::InvalidArgument(fmt::format("{}: {}: is not finite", source, where));
  return Status::Ok();
}

Status CheckFormat(const json& doc, const std::string& source, const char* format) {
  if (!doc.is_object()) return Status::InvalidArgument(fmt::format("{}: top level must be a JSON object", source));
  if (!doc.contains("format") || !doc["format"].is_string() || doc["format"].get<std::string>() != format)
    return Status::InvalidArgument(fmt::format("{}: format: must be \"{}\"", source, format));
  return Status::Ok();
}

}  // namespace

Status ParseMdp(const json& doc, const std::string& source, FiniteMdp* mdp) {
  BPQL_RETURN_IF_ERROR(CheckFormat(doc, source, "bpql-mdp/1"));
  FiniteMdp out;
  if (doc.contains("name") && doc["name"].is_string()) out.name = doc["name"].get<std::string>();
  BPQL_RETURN_IF_ERROR(GetInt(doc, source, "num_states", &out.num_states));
  BPQL_RETURN_IF_ERROR(GetInt(doc, source, "num_actions", &out.num_actions));
  if (out.num_states == 0) return Status::InvalidArgument(fmt::format("{}: num_states: must be positive", source));
  if (out.num_actions == 0) return Status::InvalidArgument(fmt::format("{}: num_actions: must be positive", source));
  if (!doc.contains("discount")) return Status::InvalidArgument(fmt::format("{}: missing key 'discount'", source));
  BPQL_RETURN_IF_ERROR(GetNumber(doc["discount"], source, "discount", &out.discount));
  if (!(out.discount > 0.0 && out.discount < 1.0))
    return Status::InvalidArgument(fmt::format("{}: discount: {} is not in (0, 1)", source, out.discount));
  const int n = out.num_states, m = out.num_actions;
  // The declared sizes are checked against what the document holds before anything is sized
  // from them: a 300-byte file declaring 46341 states and actions must not allocate n·m.
  if (!doc.contains("rewards") || !doc["rewards"].is_array() || doc["rewards"].size() != static_cast<std::size_t>(n))
    return Status::InvalidArgument(fmt::format("{}: rewards: must be {} rows (num_states) of {} numbers (num_actions){}", source,
                                               n, m,
                                               doc.contains("rewards") && doc["rewards"].is_array()
                                                   ? fmt::format(", has {} rows", doc["rewards"].size())
                                                   : std::string()));
  for (int s = 0; s < n; ++s) {
    const json& row = doc["rewards"][s];
    if (!row.is_array() || row.size() != static_cast<std::size_t>(m))
      return Status::InvalidArgument(fmt::format("{}: rewards[{}]: must be {} numbers (num_actions)", source, s, m));
  }
  if (doc.contains("initial") && (!doc["initial"].is_array() || doc["initial"].size() != static_cast<std::size_t>(n)))
    return Status::InvalidArgument(fmt::format("{}: initial: must be {} numbers (num_states)", source, n));
  if (!doc.contains("transitions") || !doc["transitions"].is_array())
    return Status::InvalidArgument(fmt::format("{}: transitions: must be an array of [s, a, s_next, p]", source));
  // Every (s, a) row needs an entry, so fewer than n·m entries cannot be stochastic.
  if (doc["transitions"].size() < static_cast<std::size_t>(n) * static_cast<std::size_t>(m))
    return Status::InvalidArgument(fmt::format("{}: transitions: {} entries cannot give each of the {} x {} (s, a) rows a law",
                                               source, doc["transitions"].size(), n, m));
  std::vector<TransitionEntry> entries;
  const json& t = doc["transitions"];
  entries.reserve(t.size());
  for (std::size_t k = 0; k < t.size(); ++k) {
    const json& e = t[k];
    const std::string where = fmt::format("transitions[{}]", k);
    if (!e.is_array() || e.size() != 4)
      return Status::InvalidArgument(fmt::format("{}: {}: must be [s, a, s_next, p]", source, where));
    for (int c = 0; c < 3; ++c)
      if (!e[c].is_number_integer())
        return Status::InvalidArgument(fmt::format("{}: {}: s, a and s_next must be integers", source, where));
    const auto s = e[0].get<std::int64_t>(), a = e[1].get<std::int64_t>(), s2 = e[2].get<std::int64_t>();
    if (s < 0 || s >= n || s2 < 0 || s2 >= n)
      return Status::InvalidArgument(fmt::format("{}: {}: state out of range 0..{}", source, where, n - 1));
    if (a < 0 || a >= m)
      return Status::InvalidArgument(fmt::format("{}: {}: action {} out of range 0..{}", source, where, a, m - 1));
    double p;
    BPQL_RETURN_IF_ERROR(GetNumber(e[3], source, where, &p));
    if (p < 0.0) return Status::InvalidArgument(fmt::format("{}: {}: probability {} is negative", source, where, p));
    entries.push_back({static_cast<int>(s), static_cast<int>(a), static_cast<int>(s2), p});
  }
  SetTransitions(out, entries);
  out.rewards.resize(n, m);
  for (int s = 0; s < n; ++s) {
    const json& row = doc["rewards"][s];
    for (int a = 0; a < m; ++a)
      BPQL_RETURN_IF_ERROR(GetNumber(row[a], source, fmt::format("rewards[{}][{}]", s, a), &out.rewards(s, a)));
  }
  if (doc.contains("initial")) {
    const json& init = doc["initial"];
    out.initial.resize(n);
    for (int s = 0; s < n; ++s)
      BPQL_RETURN_IF_ERROR(GetNumber(init[s], source, fmt::format("initial[{}]", s), &out.initial[s]));
  } else {
    out.initial = Eigen::VectorXd::Constant(n, 1.0 / n);
  }
  BPQL_RETURN_IF_ERROR(ValidateMdp(out, source));
  *mdp = std::move(out);
  return Status::Ok();
}

Status ReadMdpFile(const std::string& path, FiniteMdp* mdp) {
  json doc;
  BPQL_RETURN_IF_ERROR(ReadJsonFile(path, &doc));
  return ParseMdp(doc, path, mdp);
}

json MdpToJson(const FiniteMdp& mdp) {
  json doc;
  doc["format"] = "bpql-mdp/1";
  doc["name"] = mdp.name;
  doc["num_states"] = mdp.num_states;
  doc["num_actions"] = mdp.num_actions;
  doc["discount"] = mdp.discount;
  json t = json::array();
  for (int s = 0; s < mdp.num_states; ++s)
    for (int a = 0; a < mdp.num_actions; ++a)
      for (SparseRowMatrix::InnerIterator it(mdp.P(a), s); it; ++it)
        t.push_back(json::array({s, a, static_cast<int>(it.col()), it.value()}));
  doc["transitions"] = std::move(t);
  json r = json::array();
  for (int s = 0; s < mdp.num_states; ++s) {
    json row = json::array();
    for (int a = 0; a < mdp.num_actions; ++a) row.push_back(mdp.rewards(s, a));
    r.push_back(std::move(row));
  }
  doc["rewards"] = std::move(r);
  doc["initial"] = std::vector<double>(mdp.initial.data(), mdp.initial.data() + mdp.initial.size());
  return doc;
}

Status ParsePolicy(const json& doc, const std::string& source, const AugmentedSpace& space, RowMatrix* policy) {
  BPQL_RETURN_IF_ERROR(CheckFormat(doc, source, "bpql-policy/1"));
  int n, m, d;
  BPQL_RETURN_IF_ERROR(GetInt(doc, source, "num_states", &n));
  BPQL_RETURN_IF_ERROR(GetInt(doc, source, "num_actions", &m));
  BPQL_RETURN_IF_ERROR(GetInt(doc, source, "delay", &d));
  if (n != space.num_states())
    return Status::InvalidArgument(fmt::format("{}: num_states: {} does not match the MDP's {}", source, n, space.num_states()));
  if (m != space.num_actions())
    return Status::InvalidArgument(fmt::format("{}: num_actions: {} does not match the MDP's {}", source, m, space.num_actions()));
  if (d != space.delay())
    return Status::InvalidArgument(fmt::format("{}: delay: {} does not match --delay {}", source, d, space.delay()));
  if (!doc.contains("probabilities") || !doc["probabilities"].is_array())
    return Status::InvalidArgument(fmt::format("{}: probabilities: must be an array of rows", source));
  const json& rows = doc["probabilities"];
  if (rows.size() != static_cast<std::size_t>(space.size()))
    return Status::InvalidArgument(fmt::format("{}: probabilities: {} rows, expected n*m^d = {}", source, rows.size(), space.size()));
  RowMatrix out(space.size(), m);
  for (std::int64_t i = 0; i < space.size(); ++i) {
    const json& row = rows[i];
    if (!row.is_array() || row.size() != static_cast<std::size_t>(m))
      return Status::InvalidArgument(fmt::format("{}: probabilities[{}]: must be {} numbers", source, i, m));
    for (int a = 0; a < m; ++a)
      BPQL_RETURN_IF_ERROR(GetNumber(row[a], source, fmt::format("probabilities[{}][{}]", i, a), &out(i, a)));
  }
  BPQL_RETURN_IF_ERROR(ValidatePolicy(out, space, source));
  *policy = std::move(out);
  return Status::Ok();
}

Status ReadPolicyFile(const std::string& path, const AugmentedSpace& space, RowMatrix* policy) {
  json doc;
  BPQL_RETURN_IF_ERROR(ReadJsonFile(path, &doc));
  return ParsePolicy(doc, path, space, policy);
}

json PolicyToJson(const AugmentedSpace& space, const RowMatrix& policy) {
  json doc;
  doc["format"] = "bpql-policy/1";
  doc["num_states"] = space.num_states();
  doc["num_actions"] = space.num_actions();
  doc["delay"] = space.delay();
  json rows = json::array();
  for (Eigen::Index i = 0; i < policy.rows(); ++i) {
    json row = json::array();
    for (Eigen::Index a = 0; a < policy.cols(); ++a) row.push_back(policy(i, a));
    rows.push_back(std::move(row));
  }
  doc["probabilities"] = std::move(rows);
  return doc;
}

Status StagePolicyFile(StagedOutputs* outputs, const std::string& path, const AugmentedSpace& space,
                       const RowMatrix& policy) {
  json head;
  head["format"] = "bpql-policy/1";
  head["num_states"] = space.num_states();
  head["num_actions"] = space.num_actions();
  head["delay"] = space.delay();
  // The header by value, the policy by reference (the caller keeps it until Commit).
  return outputs->Stage(path, [head, &policy](std::ostream& out) {
    WriteJsonObject(out, head, {{"probabilities", [&policy](std::ostream& o) { WriteJsonRows(o, policy); }}});
  });
}

Status WritePolicyFile(const std::string& path, const AugmentedSpace& space, const RowMatrix& policy) {
  StagedOutputs outputs;
  BPQL_RETURN_IF_ERROR(StagePolicyFile(&outputs, path, space, policy));
  return outputs.Commit();
}

Status ReadWeightsFile(const std::string& path, std::int64_t size, Eigen::VectorXd* weights) {
  json doc;
  BPQL_RETURN_IF_ERROR(ReadJsonFile(path, &doc));
  const json* arr = &doc;
  if (doc.is_object() && doc.contains("weights")) arr = &doc["weights"];
  if (!arr->is_array()) return Status::InvalidArgument(fmt::format("{}: weights: must be an array of numbers", path));
  if (arr->size() != static_cast<std::size_t>(size))
    return Status::InvalidArgument(fmt::format("{}: weights: {} entries, expected {} (one per augmented state)", path, arr->size(), size));
  Eigen::VectorXd w(size);
  for (std::int64_t i = 0; i < size; ++i) {
    BPQL_RETURN_IF_ERROR(GetNumber((*arr)[i], path, fmt::format("weights[{}]", i), &w[i]));
    if (w[i] < 0.0) return Status::InvalidArgument(fmt::format("{}: weights[{}]: {} is negative", path, i, w[i]));
  }
  // Scaled by the largest first, so weights near the largest double sum without overflow.
  const double largest = w.maxCoeff();
  if (!(largest > 0.0)) return Status::InvalidArgument(fmt::format("{}: weights: all zero", path));
  w /= largest;
  const double total = w.sum();
  *weights = w / total;
  if (!weights->allFinite() || !(weights->maxCoeff() > 0.0))
    return Status::InvalidArgument(fmt::format("{}: weights: cannot be normalised", path));
  return Status::Ok();
}

}  // namespace bpql
