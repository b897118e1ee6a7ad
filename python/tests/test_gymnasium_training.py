"""Training on Gymnasium's own tasks by id (issue 31, item 3): bpql.train("Pendulum-v1") makes the
environment with gymnasium.make; the run folder names it, so that resume and load_agent need no
env; the agent acts on one augmented state or a batch, and predict() is Stable-Baselines3's call;
the agent driven through bpql.wrappers.ConstantDelay gets the run's own evaluation returns."""
import numpy as np
import pytest

gym = pytest.importorskip("gymnasium", reason="Gymnasium is not installed here")

import bpql  # noqa: E402  (after the skip: they need Gymnasium)
from bpql import wrappers as W  # noqa: E402


def _random_returns(env, episodes, seed):
    rng = np.random.default_rng(seed)
    returns = []
    for e in range(episodes):
        env.reset(seed=seed + e)
        env.action_space.seed(seed + e)
        total, done = 0.0, False
        while not done:
            _, reward, terminated, truncated, _ = env.step(env.action_space.sample())
            total += reward
            done = terminated or truncated
        returns.append(total)
    return float(np.mean(returns))


@pytest.fixture(scope="module")
def pendulum_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("gym") / "run"
    run = bpql.train("Pendulum-v1", obs_delay=3, steps=6000, seed=1, out=out, warmup=1000, update_after=1000,
                     update_every=1, eval_every=3000, eval_episodes=5, hidden=[64, 64])
    return run, out


def test_bpql_learns_gymnasiums_pendulum_with_delay_3_by_id(pendulum_run):
    run, out = pendulum_run
    # A uniformly random policy under the same delay: about -1200 (the delay does not change it).
    random = _random_returns(W.ConstantDelay(gym.make("Pendulum-v1"), 3), 10, 123)
    assert random < -900
    # Stated return: 6000 steps of BPQL lift the mean evaluation return 300 above random.
    assert run.final["mean"] > random + 300, (run.final, random)
    import json
    assert json.loads((out / "config.json").read_text())["env"] == "python:gymnasium:Pendulum-v1"


def test_load_agent_needs_no_env_and_acts_on_one_state_or_a_batch(pendulum_run):
    run, out = pendulum_run
    agent = bpql.load_agent(out)
    assert agent.delay == 3 and agent.augmented_dim == 3 + 3
    again = agent.evaluate()
    assert again["mean"] == pytest.approx(run.final["mean"], rel=1e-9, abs=1e-9)
    batch = np.random.default_rng(0).normal(size=(7, agent.augmented_dim))
    actions = agent.act(batch)
    assert actions.shape == (7, 1)
    for row, action in zip(batch, actions):
        np.testing.assert_array_equal(agent.act(row), action)
    predicted, state = agent.predict(batch, deterministic=True)
    assert state is None
    np.testing.assert_array_equal(predicted, actions)
    with pytest.raises(ValueError, match="empty batch"):
        agent.act(np.zeros((0, agent.augmented_dim)))


def test_the_agent_through_the_gymnasium_wrapper_gets_the_runs_evaluation(pendulum_run):
    # The run's evaluation protocol, replayed with Gymnasium's env behind ConstantDelay: the same
    # seeds, the augmented observation fed to predict(): the same returns.
    _, out = pendulum_run
    agent = bpql.load_agent(out)
    env = W.ConstantDelay(gym.make("Pendulum-v1"), 3, augmented_observation=True)
    returns = []
    for e in range(agent.config["eval_episodes"]):
        observation, _ = env.reset(seed=agent.evaluation_seed(e))
        total, done = 0.0, False
        while not done:
            action, _ = agent.predict(observation, deterministic=True)
            observation, reward, terminated, truncated, _ = env.step(action)
            total += reward
            done = terminated or truncated
        returns.append(total)
    assert np.mean(returns) == pytest.approx(agent.evaluate()["mean"], rel=1e-9)


def test_a_gymnasium_run_resumes_without_its_env(tmp_path):
    out = tmp_path / "run"
    settings = dict(warmup=100, update_after=100, update_every=50, eval_every=300, eval_episodes=1, log_every=100,
                    hidden=[16, 16])
    bpql.train("CartPole-v1", obs_delay=1, steps=300, out=out, **settings)
    resumed = bpql.resume(out, steps=600)
    assert resumed.final["step"] == 600
    # A discrete agent acts on a batch with indices, row for row as on one state.
    agent = bpql.load_agent(out)
    rng = np.random.default_rng(1)
    # Observations, then the pending action as its index (0 or 1).
    batch = np.hstack([rng.normal(size=(5, agent.observation_dim)),
                       rng.integers(2, size=(5, agent.delay)).astype(float)])
    actions = agent.act(batch)
    assert actions.shape == (5,) and actions.dtype.kind == "i"
    assert [agent.act(row) for row in batch] == actions.tolist()
    with pytest.raises(ValueError, match=rf"or a batch \(n, {agent.augmented_dim}\), got an array of shape \(5, 3\)"):
        agent.act(np.zeros((5, 3)))


def test_the_command_line_says_that_a_gymnasium_run_is_evaluated_from_python(cli, pendulum_run):
    import subprocess
    _, out = pendulum_run
    run = subprocess.run([cli, "eval", str(out)], capture_output=True, text=True)
    assert run.returncode == 2
    assert "'python:gymnasium:Pendulum-v1' is a Python environment (bpql.train's): only Python makes it again: " \
           "bpql.load_agent(RUN).evaluate(), bpql.resume(RUN)" in run.stderr, run.stderr
    assert run.stderr.count("\n") == 1, "one line"
