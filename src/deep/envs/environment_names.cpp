#include "bpql/deep/envs/environment_names.hpp"

#include <cctype>

namespace bpql::deep {

namespace {

// A task's spellings, lower case, and its name here.
struct NameRow {
  const char* spelling;
  const char* name;
};

constexpr NameRow kNames[] = {
    {"pendulum", "pendulum"},
    {"pendulum-v1", "pendulum"},
    {"mountaincar", "mountaincar"},
    {"mountaincarcontinuous", "mountaincar"},
    {"mountaincarcontinuous-v0", "mountaincar"},
    {"cartpole", "cartpole"},
    {"cartpole-v1", "cartpole"},
    {"invertedpendulum", "InvertedPendulum"},
    {"invertedpendulum-v4", "InvertedPendulum"},
    {"halfcheetah", "HalfCheetah"},
    {"halfcheetah-v4", "HalfCheetah"},
    {"halfcheetah-v5", "HalfCheetah"},
    {"hopper", "Hopper"},
    {"hopper-v4", "Hopper"},
    {"walker2d", "Walker2d"},
    {"walker2d-v4", "Walker2d"},
    {"swimmer", "Swimmer"},
    {"swimmer-v4", "Swimmer"},
    {"swimmer-v5", "Swimmer"},
    {"reacher", "Reacher"},
    {"reacher-v4", "Reacher"},
};

// Ids of other versions of the tasks, refused with what differs from the task here.
constexpr NameRow kOtherVersions[] = {
    {"cartpole-v0", "its episodes end after 200 steps; the task here is CartPole-v1's 500"},
    {"pendulum-v0", "the task here is Pendulum-v1"},
    {"invertedpendulum-v5", "v5 gives no healthy reward on the terminal step; the task here is InvertedPendulum-v4"},
    {"hopper-v5", "v5 gives no healthy reward on the terminal step; the task here is Hopper-v4"},
    {"walker2d-v5", "v5 gives both feet friction 0.9 (v4: 1.9 on the left); the task here is Walker2d-v4"},
    {"reacher-v5", "v5 measures the distance after the step (v4: before); the task here is Reacher-v4"},
};

std::string Lower(const std::string& s) {
  std::string lower = s;
  for (char& c : lower) c = static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
  return lower;
}

}  // namespace

Status CanonicalEnvironmentName(std::string* name) {
  const std::string lower = Lower(*name);
  for (const NameRow& r : kNames)
    if (lower == r.spelling) {
      *name = r.name;
      return Status::Ok();
    }
  for (const NameRow& r : kOtherVersions)
    if (lower == r.spelling) return Status::InvalidArgument("'" + *name + "' is not the task here: " + r.name);
  return Status::Ok();
}

}  // namespace bpql::deep
