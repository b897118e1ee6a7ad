"""The deep side's environments from Python: Gymnasium's API on every built-in task, and the
delayed feedback of Algorithm 1 checked against the undelayed task."""
import numpy as np
import pytest

import bpql

pytestmark = pytest.mark.skipif(not bpql._bpql.has_deep, reason="built without the deep side")


@pytest.mark.parametrize("name", bpql.environment_names() if bpql._bpql.has_deep else [])
def test_every_task_follows_gymnasiums_api(name):
    env = bpql.make(name)
    observation, info = env.reset(seed=3)
    assert observation.shape == env.observation_space.shape
    assert observation.dtype == np.float64
    assert np.array_equal(info["augmented_state"], observation)
    again, _ = env.reset(seed=3)
    np.testing.assert_array_equal(observation, again)  # reset(seed) is reproducible
    steps = 0
    while True:
        action = env.action_space.sample()
        assert env.action_space.contains(action)
        observation, reward, terminated, truncated, info = env.step(action)
        steps += 1
        assert observation.shape == env.observation_space.shape
        assert np.isfinite(observation).all() and np.isfinite(reward)
        assert isinstance(terminated, bool) and isinstance(truncated, bool)
        if terminated or truncated or steps >= 50:
            break
    assert steps <= env.max_episode_steps


@pytest.mark.parametrize("obs_delay,action_delay", [(0, 0), (1, 0), (0, 2), (2, 1), (3, 0)])
def test_delayed_observations_are_the_true_ones_d_steps_late(obs_delay, action_delay):
    d = obs_delay + action_delay
    delayed = bpql.make("pendulum", obs_delay=obs_delay, action_delay=action_delay)
    plain = bpql.make("pendulum")
    rng = np.random.default_rng(0)
    actions = [rng.uniform(-2, 2, size=1) for _ in range(12)]
    noop = np.zeros(1)
    # The true trajectory: d no-ops, then the agent's actions.
    y0, _ = plain.reset(seed=5)
    true_states = [y0]
    true_rewards = []
    for c in [noop] * d + actions:
        y, r, _, _, _ = plain.step(c)
        true_states.append(y)
        true_rewards.append(r)
    observation, info = delayed.reset(seed=5)
    np.testing.assert_array_equal(observation, true_states[0])
    np.testing.assert_array_equal(info["augmented_state"], np.concatenate([true_states[0]] + [noop] * d))
    for k, c in enumerate(actions):
        observation, reward, terminated, truncated, info = delayed.step(c)
        np.testing.assert_array_equal(observation, true_states[k + 1])
        assert reward == true_rewards[k]
        # s̄ = (y_{j-d}, c_{j-d}, ..., c_{j-1}) after choosing c_j = actions[k].
        chosen = [noop] * d + actions[:k + 1]
        np.testing.assert_array_equal(info["augmented_state"],
                                      np.concatenate([true_states[k + 1]] + chosen[len(chosen) - d:]))


def test_discrete_task_and_bad_actions():
    env = bpql.make("cartpole", obs_delay=1)
    assert env.action_space.n == 2
    env.reset(seed=0)
    with pytest.raises(ValueError, match="action"):
        env.step(2)
    env.step(1)
    pendulum = bpql.make("pendulum")
    with pytest.raises(RuntimeError, match="reset"):
        pendulum.step([0.0])
    pendulum.reset(seed=1)
    with pytest.raises(ValueError, match="expected 1 values"):
        pendulum.step([0.0, 1.0])
    with pytest.raises(ValueError, match="finite"):
        pendulum.step([np.nan])


def test_unknown_tasks_and_bad_delays_are_refused():
    with pytest.raises(ValueError, match="no-such-task"):
        bpql.make("no-such-task")
    with pytest.raises(ValueError, match="^obs_delay: -1 is below 0"):
        bpql.make("pendulum", obs_delay=-1)


def test_episode_end_arrives_with_the_feedback_and_then_requires_reset():
    env = bpql.make("cartpole", obs_delay=2)
    env.reset(seed=4)
    for _ in range(1000):
        _, _, terminated, truncated, _ = env.step(0)
        if terminated or truncated:
            break
    assert terminated or truncated
    with pytest.raises(RuntimeError, match="reset"):
        env.step(0)
    env.reset()
