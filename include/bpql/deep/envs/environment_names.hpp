// The names a task may be given by: the project's own ("pendulum", "HalfCheetah") and the
// Gymnasium ids of the tasks they follow ("Pendulum-v1", "HalfCheetah-v4"), in any case.
#pragma once

#include <string>

#include "bpql/support/status.hpp"

namespace bpql::deep {

/// Turns `name` into the name MakeEnvironment knows (env.hpp), in place: "Pendulum-v1",
/// "PENDULUM" -> "pendulum"; "MountainCarContinuous-v0" -> "mountaincar"; "CartPole-v1" ->
/// "cartpole"; "hopper", "Hopper-v4" -> "Hopper" (the MuJoCo tasks follow Gymnasium's v4
/// definitions). The v5 ids of HalfCheetah and Swimmer, whose v5 differs from v4 only in
/// options whose defaults keep v4's task, are accepted too; the other v5 ids and ids of
/// other versions (CartPole-v0: 200 steps) are refused (InvalidArgument) with what differs,
/// so that a run never silently trains another task than the one named. A name that is none
/// of these is left as it is, for MakeEnvironment's own message listing the tasks.
[[nodiscard]] Status CanonicalEnvironmentName(std::string* name);

}  // namespace bpql::deep
