#include "agent_state.hpp"

#include <fstream>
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
  for (const auto& [name, net] : Networks(parts)) BPQL_RETURN_IF_ERROR(net->SaveFile(dir + "/" + name));
  const std::string path = dir + "/optimizer.bin";
  std::ofstream out(path, std::ios::binary);
  if (!out) return Status::IoError(path + ": cannot open for writing");
  for (const Adam* adam : Optimizers(parts)) BPQL_RETURN_IF_ERROR(adam->Save(out));
  out.write(reinterpret_cast<const char*>(parts.log_alpha->data()), sizeof(float));
  return out ? Status::Ok() : Status::IoError(path + ": write failed");
}

Status LoadAgentState(const std::string& dir, const AgentParts& parts) {
  for (const auto& [name, net] : Networks(parts)) {
    Mlp loaded;
    BPQL_RETURN_IF_ERROR(loaded.LoadFile(dir + "/" + name));
    if (loaded.sizes() != net->sizes())
      return Status::InvalidArgument(dir + "/" + name + ": layer sizes do not match this agent");
    *net = std::move(loaded);
  }
  const std::string path = dir + "/optimizer.bin";
  std::ifstream in(path, std::ios::binary);
  if (!in) return Status::IoError(path + ": cannot open");
  for (Adam* adam : Optimizers(parts)) BPQL_RETURN_IF_ERROR(adam->Load(in));
  in.read(reinterpret_cast<char*>(parts.log_alpha->data()), sizeof(float));
  return in ? Status::Ok() : Status::InvalidArgument(path + ": truncated");
}

}  // namespace bpql::deep
