#include "agents/agent_state.hpp"

#include <fmt/format.h>

#include "bpql/deep/io/run_folder.hpp"

#include <cmath>
#include <istream>
#include <ostream>
#include <utility>
#include <vector>

namespace bpql::deep {

namespace {
// The checkpoint layout: network files in this order, then the optimisers in this order.
std::vector<std::pair<std::string, Mlp*>> Networks(const AgentParts& p) {
  std::vector<std::pair<std::string, Mlp*>> networks = {{"actor.bin", p.actor},
                                                        {"critic1.bin", p.q1},
                                                        {"critic2.bin", p.q2},
                                                        {"critic1_target.bin", p.q1_target},
                                                        {"critic2_target.bin", p.q2_target}};
  if (p.model != nullptr) networks.emplace_back("model.bin", p.model);
  return networks;
}
std::vector<Adam*> Optimizers(const AgentParts& p) {
  std::vector<Adam*> optimizers = {p.adam_actor, p.adam_q1, p.adam_q2, p.adam_alpha};
  if (p.adam_model != nullptr) optimizers.push_back(p.adam_model);
  return optimizers;
}
}  // namespace

Status SaveAgentState(const std::string& dir, const AgentParts& parts) {
  // Test hook (run_folder.hpp): a diverged actor, to check that it is refused below.
  if (FaultPoison("nan-params")) parts.actor->params()[0] = std::nanf("");
  for (const auto& [name, net] : Networks(parts)) BPQL_RETURN_IF_ERROR(net->SaveFile(dir + "/" + name));
  return WriteChecksummedFile(dir + "/optimizer.bin", [&parts](std::ostream& out) {
    for (const Adam* adam : Optimizers(parts)) BPQL_RETURN_IF_ERROR(adam->Save(out));
    const float log_alpha = (*parts.log_alpha)[0];
    if (!std::isfinite(log_alpha)) return Status::NonFinite(fmt::format("log alpha is {}", log_alpha));
    out.write(reinterpret_cast<const char*>(&log_alpha), sizeof(float));
    return out ? Status::Ok() : Status::IoError("write failed");
  });
}

Status LoadAgentState(const std::string& dir, const AgentParts& parts) {
  // Everything is read aside first: a refused file replaces nothing.
  std::vector<Mlp> networks;
  for (const auto& [name, net] : Networks(parts)) {
    Mlp loaded;
    loaded.set_threads(net->threads());  // the agent's setting, not the file's
    BPQL_RETURN_IF_ERROR(loaded.LoadFile(dir + "/" + name));
    if (loaded.sizes() != net->sizes())
      return Status::InvalidArgument(dir + "/" + name + ": layer sizes do not match this agent");
    networks.push_back(std::move(loaded));
  }
  std::vector<Adam> optimizers;
  for (const Adam* adam : Optimizers(parts)) optimizers.push_back(*adam);
  float log_alpha = 0.0f;
  const Status read = ReadChecksummedFile(dir + "/optimizer.bin", [&](std::istream& in) {
    for (Adam& adam : optimizers) BPQL_RETURN_IF_ERROR(adam.Load(in));
    in.read(reinterpret_cast<char*>(&log_alpha), sizeof(float));
    if (!in) return Status::InvalidArgument("truncated");
    if (!std::isfinite(log_alpha)) return Status::InvalidArgument(fmt::format("log alpha is {}", log_alpha));
    return Status::Ok();
  });
  BPQL_RETURN_IF_ERROR(read);
  std::size_t k = 0;
  for (const auto& [name, net] : Networks(parts)) *net = std::move(networks[k++]);
  k = 0;
  for (Adam* adam : Optimizers(parts)) *adam = std::move(optimizers[k++]);
  (*parts.log_alpha)[0] = log_alpha;
  return Status::Ok();
}

}  // namespace bpql::deep
