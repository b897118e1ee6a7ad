#include "agent_state.hpp"

#include <fstream>

namespace bpql::deep {

Status SaveAgentState(const std::string& dir, const std::vector<std::pair<std::string, const Mlp*>>& networks,
                      const std::vector<const Adam*>& optimizers, const Vector& log_alpha) {
  for (const auto& [name, net] : networks) BPQL_RETURN_IF_ERROR(net->SaveFile(dir + "/" + name));
  const std::string path = dir + "/optimizer.bin";
  std::ofstream out(path, std::ios::binary);
  if (!out) return Status::IoError(path + ": cannot open for writing");
  for (const Adam* adam : optimizers) BPQL_RETURN_IF_ERROR(adam->Save(out));
  out.write(reinterpret_cast<const char*>(log_alpha.data()), sizeof(float));
  return out ? Status::Ok() : Status::IoError(path + ": write failed");
}

Status LoadAgentState(const std::string& dir, const std::vector<std::pair<std::string, Mlp*>>& networks,
                      const std::vector<Adam*>& optimizers, Vector* log_alpha) {
  for (const auto& [name, net] : networks) {
    Mlp loaded;
    BPQL_RETURN_IF_ERROR(loaded.LoadFile(dir + "/" + name));
    if (loaded.sizes() != net->sizes())
      return Status::InvalidArgument(dir + "/" + name + ": layer sizes do not match this agent");
    *net = std::move(loaded);
  }
  const std::string path = dir + "/optimizer.bin";
  std::ifstream in(path, std::ios::binary);
  if (!in) return Status::IoError(path + ": cannot open");
  for (Adam* adam : optimizers) BPQL_RETURN_IF_ERROR(adam->Load(in));
  in.read(reinterpret_cast<char*>(log_alpha->data()), sizeof(float));
  return in ? Status::Ok() : Status::InvalidArgument(path + ": truncated");
}

}  // namespace bpql::deep
