"""Python arguments follow the command line's rules, in the caller's words (issue 29; the checks
are bpql/_args.py): an integer is never truncated from a float, a number is finite, a bool is
not a count, a pair of settings that are one is refused, and messages name the keyword."""
import math

import numpy as np
import pytest

import bpql

MDP = bpql.toy("two-state")


# The messages are the command line's (its options table), the option named as the keyword.
@pytest.mark.parametrize("kwargs, error, message", [
    (dict(delay=1.7), ValueError, r"^delay: '1\.7' is not a whole number"),
    (dict(delay=-1), ValueError, r"^delay: -1 is not >= 0"),
    (dict(delay=True), TypeError, r"^delay: expected an integer, got a bool"),
    (dict(delay=2**63), ValueError, r"^delay: 9223372036854775808 is not an integer in \[-2147483648, 2147483647\]"),
    (dict(delay=1, threads=1.9), ValueError, r"^threads: 1\.9 is not an integer"),
    (dict(delay=1, threads=0), ValueError, r"^threads: a thread count must be 'auto' or a whole number from 1 to 64"),
    (dict(delay=1, memory_limit=True), TypeError, r"^memory_limit: expected an integer, got a bool"),
    (dict(delay=1, memory_limit=0), ValueError, r"^memory_limit: '0' is not a positive size like 512M or 8G"),
    (dict(delay=1, memory_limit="lots"), ValueError, r"^memory_limit: 'lots' is not a positive size"),
    (dict(delay=1, alpha=math.nan), ValueError, r"^alpha: nan is not a finite number >= 0"),
    (dict(delay=1, alpha=math.inf), ValueError, r"^alpha: inf is not a finite number >= 0"),
    (dict(delay=1, engine=""), ValueError, r"^engine: the value is empty"),
    (dict(delay=1, engine="petsc"), ValueError, r"^engine: petsc runs from the command line"),
    (dict(delay=1, policy=""), ValueError, r"^policy: the value is empty"),
    (dict(delay=1, policy="softmax:1:1e-310"), ValueError, r"softmax temperature 1e-310 is not finite and >= 1e-300"),
    (dict(delay=2, aux_delay=0.5), ValueError, r"^aux_delay: '0\.5' is not a whole number"),
    (dict(delay=2, aux_delay=3), ValueError, r"^aux_delay: 3 is not in 0\.\.2 \(0 <= n <= delay\)"),
    (dict(delay=1, method="lu"), ValueError, r"^method must be auto, direct or iterative, not 'lu'"),
])
def test_verify_refuses_what_the_cli_refuses(kwargs, error, message):
    with pytest.raises(error, match=message):
        bpql.verify(MDP, **kwargs)


def test_integral_values_of_other_types_are_taken_as_they_are():
    # numpy integers and integral floats are integers (a count from a computation is one).
    a = bpql.verify(MDP, delay=np.int64(2), threads=2.0, memory_limit=np.uint32(10**9))
    b = bpql.verify(MDP, delay=2, threads=2, memory_limit=10**9)
    np.testing.assert_array_equal(a.beta_values, b.beta_values)


@pytest.mark.parametrize("call, message", [
    (lambda: bpql.garnet(5.5, 2, 2, 1), r"^n: 5\.5 is not an integer"),
    (lambda: bpql.garnet(5, 2, 2, -1), r"^seed: -1 is below 0"),
    (lambda: bpql.garnet(5, 2, 2, 1, gamma=math.nan), r"^gamma: nan is not finite"),
    (lambda: bpql.toy(""), r"^name: the value is empty"),
    (lambda: bpql.AugmentedSpace(2, 2, 1.5), r"^delay: 1\.5 is not an integer"),
    (lambda: bpql.softmax_policy(MDP, 1, 0, math.inf), r"^temperature: inf is not finite"),
    (lambda: bpql.belief_matrix(MDP, 0.5), r"^delay: 0\.5 is not an integer"),
    (lambda: bpql.learn(MDP, delay=1.5, steps=100), r"^delay: '1\.5' is not a whole number"),
    (lambda: bpql.learn(MDP, steps=100.5), r"^steps: '100\.5' is not a whole number"),
    (lambda: bpql.learn(MDP, steps=100, alpha=math.nan), r"^alpha: nan is not a finite number >= 0"),
    # The policy names of verify, learn and operators are read by one function (_policy_spec).
    (lambda: bpql.verify(MDP, delay=1, policy="softmax:1:x"), r"^policy: 'softmax:1:x' has no number as temperature"),
    (lambda: bpql.learn(MDP, delay=1, steps=100, policy="softmax:1:x"), r"^policy: 'softmax:1:x' has no number"),
    (lambda: bpql.operators(MDP, 1, policy="softmax:1:x"), r"^policy: 'softmax:1:x' has no number as temperature"),
    (lambda: bpql.operators(MDP, 1, policy="greedy"), r"^policy: 'greedy' is not uniform, softmax:SEED:TEMP"),
    (lambda: bpql.learn(MDP, delay=1, steps=100, policy="greedy"), r"^policy: 'greedy' is not uniform"),
])
def test_every_function_checks_its_arguments_in_their_names(call, message):
    with pytest.raises(ValueError, match=message):
        call()


def test_learn_results_are_read_only_like_verify_results():
    learned = bpql.learn(MDP, delay=1, steps=2000, policy="uniform", curve=True, curve_points=3)
    for array in (learned.policy, learned.beta_q, learned.visits):
        with pytest.raises(ValueError):
            array[0, 0] = 1.0
    exact = bpql.verify(MDP, delay=1)
    with pytest.raises(ValueError):
        exact.beta_values[0] = 1.0


deep = pytest.mark.skipif(not getattr(bpql._bpql, "has_deep", False), reason="built without the deep side")


@deep
@pytest.mark.parametrize("noise, message", [(math.inf, "actuator_noise: inf is not finite"),
                                            (math.nan, "actuator_noise: nan is not finite"),
                                            (-0.1, "actuator_noise: -0.1 is not at least 0.0")])
def test_make_refuses_non_finite_and_negative_noise(noise, message):
    with pytest.raises(ValueError, match=message):
        bpql.make("pendulum", actuator_noise=noise)


TINY = dict(warmup=100, update_after=100, update_every=50, eval_every=300, eval_episodes=2, log_every=100,
            hidden=[16, 16], batch=32, replay=10000)


@deep
def test_train_takes_total_timesteps_and_refuses_it_beside_steps():
    assert bpql.train("pendulum", total_timesteps=300, **TINY).final["step"] == 300
    with pytest.raises(ValueError, match="set the same setting: give one of them"):
        bpql.train("pendulum", steps=2000, total_timesteps=1000, **TINY)
    settings = {k: v for k, v in TINY.items() if k not in ("warmup", "update_after")}
    with pytest.raises(ValueError, match="warmup and learning_starts set the same setting|"
                                         "learning_starts and warmup set the same setting"):
        bpql.train("pendulum", steps=300, warmup=100, learning_starts=100, **settings)


@deep
@pytest.mark.parametrize("kwargs, message", [
    (dict(lr=-1.0), r"^lr: "),
    (dict(obs_delay=1.5), r"^obs_delay: '?1\.5'? "),
    (dict(threads=1.9), r"^threads must be 1, 2 or auto, not '1\.9'"),
    (dict(steps=2**63), r"^steps: "),
])
def test_train_messages_name_the_keyword(kwargs, message):
    with pytest.raises(ValueError, match=message) as refused:
        bpql.train("pendulum", **dict(dict(steps=300), **kwargs))
    assert "--" not in str(refused.value)
