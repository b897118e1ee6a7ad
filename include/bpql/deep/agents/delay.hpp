// Transitional: the delay wrapper, the temporary buffer and the replay memory now have a header
// each. Include the one you need; this header only forwards to them for files not yet changed
// (src/deep/training/trainer.cpp, tests/deep/training/train_memory_test.cpp) and goes away
// once they include the new headers.
#pragma once

#include "bpql/deep/agents/delayed_environment.hpp"
#include "bpql/deep/agents/replay_memory.hpp"
#include "bpql/deep/agents/temporary_buffer.hpp"
