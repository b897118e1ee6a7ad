"""bpql.train, bpql.resume and bpql.load_agent: training on Python environments through the C++
trainer, against the built-in tasks and the run folder's own records."""
import math
import os
import warnings

import numpy as np
import pytest

import bpql
from conftest import has_gymnasium

pytestmark = pytest.mark.skipif(not getattr(bpql._bpql, "has_deep", False), reason="built without the deep side")

# A run small enough for a test: 600 agent steps, evaluations at 300 and 600 of two episodes.
TINY = dict(warmup=100, update_after=100, update_every=50, eval_every=300, eval_episodes=2, log_every=100,
            hidden=[16, 16], batch=32, replay=10000)


class BuiltInThroughPython:
    """A built-in task seen only through Python (bpql.make with no delay): the trainer must
    see exactly what it sees when it steps the task itself."""

    def __init__(self, name="pendulum"):
        self._env = bpql.make(name)
        self.observation_space = self._env.observation_space
        self.action_space = self._env.action_space
        self.max_episode_steps = self._env.max_episode_steps
        self.name = name

    def reset(self, seed=None, options=None):
        return self._env.reset(seed=seed)

    def step(self, action):
        return self._env.step(action)

    def __deepcopy__(self, memo):
        return BuiltInThroughPython(self.name)


class NumpyPendulum:
    """Gymnasium's Pendulum-v1 written in numpy: a user's own environment."""

    max_episode_steps = 200

    def __init__(self):
        self.observation_space = bpql.Box(-np.inf, np.inf, shape=(3,))
        self.action_space = bpql.Box(-2.0, 2.0, shape=(1,))
        self._rng = np.random.default_rng()
        self._state = np.zeros(2)

    def reset(self, seed=None, options=None):
        if seed is not None:
            self._rng = np.random.default_rng(seed)
        self._state = self._rng.uniform([-np.pi, -1.0], [np.pi, 1.0])
        return self._observe(), {}

    def _observe(self):
        th, thdot = self._state
        return np.array([np.cos(th), np.sin(th), thdot])

    def step(self, action):
        th, thdot = self._state
        u = float(np.clip(action[0], -2.0, 2.0))
        angle = (th + np.pi) % (2 * np.pi) - np.pi
        cost = angle ** 2 + 0.1 * thdot ** 2 + 0.001 * u ** 2
        thdot = np.clip(thdot + (3 * 10.0 / 2 * np.sin(th) + 3.0 * u) * 0.05, -8.0, 8.0)
        self._state = np.array([th + thdot * 0.05, thdot])
        return self._observe(), -cost, False, False, {}


def read(path):
    with open(path, "rb") as f:
        return f.read()


# The columns of a run folder's CSVs that hold wall times (they differ from run to run).
WALL_TIME_COLUMNS = ("wall_time_s", "steps_per_second")


def deterministic(path):
    """A CSV of a run folder without its wall-time columns (everything else byte for byte)."""
    lines = read(path).decode().split("\n")
    header = lines[0].split(",")
    keep = [i for i, name in enumerate(header) if name not in WALL_TIME_COLUMNS]
    return "\n".join(",".join(line.split(",")[i] for i in keep) if line else line for line in lines)


@pytest.mark.parametrize("name", ["pendulum", "cartpole"])
def test_a_python_environment_trains_exactly_as_the_builtin_task(tmp_path, name):
    # Same seeds, actions, observations, rewards and flags: the same curve and losses, byte for
    # byte (continuous Box and Discrete action spaces).
    python_run = bpql.train(BuiltInThroughPython(name), obs_delay=1, action_delay=1, steps=600,
                            out=tmp_path / "python", **TINY)
    builtin_run = bpql.train(name, obs_delay=1, action_delay=1, steps=600, out=tmp_path / "builtin", **TINY)
    assert read(tmp_path / "python" / "eval.csv") == read(tmp_path / "builtin" / "eval.csv")
    for f in ("losses.csv", "episodes.csv"):
        assert deterministic(tmp_path / "python" / f) == deterministic(tmp_path / "builtin" / f), f
    assert np.array_equal(python_run.evals, builtin_run.evals)
    assert python_run.evals.shape == (2, 5)
    assert python_run.final["step"] == 600
    import json
    assert json.loads(read(tmp_path / "python" / "config.json"))["env"] == "python:BuiltInThroughPython"
    # The registration lasts for the call only.
    assert "python:BuiltInThroughPython" not in bpql.environment_names()


def random_returns(env, episodes, seed):
    rng = np.random.default_rng(seed)
    returns = []
    for e in range(episodes):
        env.reset(seed=seed + e)
        total, done, steps = 0.0, False, 0
        while not done:
            _, r, terminated, truncated, _ = env.step(rng.uniform(-2.0, 2.0, size=1))
            total += r
            steps += 1
            done = terminated or truncated or steps >= env.max_episode_steps
        returns.append(total)
    return np.array(returns)


def test_a_pure_python_pendulum_learns_to_beat_random(tmp_path):
    # BPQL with an observation delay of 1 on a numpy pendulum: a few thousand steps lift the
    # mean return well above a uniformly random policy's (about -1200 on Pendulum-v1).
    random = random_returns(NumpyPendulum(), 10, 123).mean()
    assert random < -900
    run = bpql.train(NumpyPendulum, obs_delay=1, steps=6000, seed=1, out=tmp_path / "run", warmup=1000,
                     update_after=1000, update_every=1, eval_every=3000, eval_episodes=10, hidden=[64, 64])
    assert run.final["mean"] > random + 300, (run.final, random)
    assert os.path.isdir(tmp_path / "run" / "checkpoint")


def test_load_agent_reproduces_the_checkpoints_evaluation(tmp_path):
    run = bpql.train("pendulum", obs_delay=2, action_delay=1, steps=600, out=tmp_path / "run", **TINY)
    last = run.evals[-1]  # eval.csv holds the same row, rounded for reading
    assert np.allclose(np.loadtxt(tmp_path / "run" / "eval.csv", delimiter=",", skiprows=1)[-1], last, rtol=1e-5)
    agent = bpql.load_agent(tmp_path / "run")
    assert (agent.algorithm, agent.delay, agent.checkpoint_step, agent.augmented_dim) == ("bpql", 3, 600, 3 + 3)
    assert agent.config["obs_delay"] == 2 and agent.config["env"] == "pendulum"
    point = agent.evaluate()
    assert [point[k] for k in ("step", "mean", "std", "min", "max")] == list(last)  # exactly
    # The same episodes by hand, through bpql.make and the augmented state it reports.
    returns = []
    for e in range(2):
        env = bpql.make("pendulum", obs_delay=2, action_delay=1)
        _, info = env.reset(seed=agent.evaluation_seed(e))
        done = False
        while not done:
            action = agent.act(info["augmented_state"])
            assert action.shape == (1,) and abs(action[0]) <= 2.0
            _, _, terminated, truncated, info = env.step(action)
            done = terminated or truncated
        returns.append(env.true_return)  # the evaluation's measure: the true task's return
    assert min(returns) == last[3] and max(returns) == last[4]
    # act is deterministic by default; sampling differs and restarts with its seed.
    state = np.array([1.0, 0.0, 0.5, 0.3, -0.2, 1.9])
    assert np.array_equal(agent.act(state), agent.act(state))
    assert np.array_equal(agent.act(state, deterministic=False, seed=4), agent.act(state, deterministic=False, seed=4))
    with pytest.raises(ValueError, match="expected 6 values"):
        agent.act(np.zeros(5))
    with pytest.raises(ValueError, match="entry 4 \\(pending action 2 of 3\\)"):
        agent.act(np.array([1.0, 0.0, 0.5, 0.3, math.nan, 0.0]))
    with pytest.raises(ValueError, match="config.json"):
        bpql.load_agent(tmp_path / "nothing-here")


def test_resume_of_a_python_run_continues_it_exactly(tmp_path):
    bpql.train(NumpyPendulum, obs_delay=1, steps=600, out=tmp_path / "whole", **TINY)
    bpql.train(NumpyPendulum, obs_delay=1, steps=350, out=tmp_path / "part", **TINY)
    with pytest.raises(ValueError, match="Python environment 'python:NumpyPendulum'"):
        bpql.resume(tmp_path / "part", steps=600)
    resumed = bpql.resume(tmp_path / "part", env=NumpyPendulum, steps=600)
    assert resumed.final["step"] == 600
    for f in ("eval.csv", "config.json"):
        assert read(tmp_path / "whole" / f) == read(tmp_path / "part" / f), f
    for f in ("losses.csv", "episodes.csv"):
        assert deterministic(tmp_path / "whole" / f) == deterministic(tmp_path / "part" / f), f
    agent = bpql.load_agent(tmp_path / "part", env=NumpyPendulum)
    assert agent.evaluate()["mean"] == pytest.approx(resumed.final["mean"], abs=0)


class Boom(Exception):
    pass


class Exploding(NumpyPendulum):
    def __init__(self, at=150):
        super().__init__()
        self.at, self.calls = at, 0

    def step(self, action):
        self.calls += 1
        if self.calls == self.at:
            raise Boom("exploded on purpose")
        return super().step(action)


def test_an_exception_in_the_environment_stops_the_run_and_is_raised_again(tmp_path):
    with pytest.raises(Boom, match="exploded on purpose"):
        bpql.train(Exploding(), obs_delay=1, steps=600, out=tmp_path / "run", **TINY)
    # The folder keeps its last good resume point (step 0): resuming with a sound
    # environment finishes the run.
    resumed = bpql.resume(tmp_path / "run", env=NumpyPendulum, steps=600)
    assert resumed.final["step"] == 600


class WrongShape(NumpyPendulum):
    def reset(self, seed=None, options=None):
        obs, info = super().reset(seed)
        return obs[:2], info


class OldApi(NumpyPendulum):
    def step(self, action):
        obs, r, term, trunc, info = super().step(action)
        return obs, r, term or trunc, info


class NanReward(NumpyPendulum):
    def step(self, action):
        obs, r, term, trunc, info = super().step(action)
        return obs, math.nan, term, trunc, info


@pytest.mark.parametrize("env,message", [
    (WrongShape, "reset\\(\\) returned an observation of 2 values; its observation space has 3"),
    (OldApi, "step\\(\\) returned 4 values"),
    (NanReward, "reward nan"),
])
def test_a_misbehaving_environment_is_named_in_the_error(tmp_path, env, message):
    with pytest.raises((ValueError, RuntimeError), match=message):
        bpql.train(env, obs_delay=1, steps=300, **TINY)


def test_settings_are_checked_as_the_cli_checks_them(tmp_path):
    with pytest.raises(TypeError, match="unknown setting 'learning_rate'"):
        bpql.train("pendulum", steps=300, learning_rate=0.1)
    # Messages name the keyword the caller typed, never the command line's option (issue 29).
    with pytest.raises(ValueError, match=r"^lr: ") as refused:
        bpql.train("pendulum", steps=300, lr=-1.0)
    assert "--" not in str(refused.value)
    with pytest.raises(ValueError, match=r"^algo: "):
        bpql.train("pendulum", algo="ppo", steps=300)
    with pytest.raises(ValueError, match="unknown environment 'no-such-task'"):
        bpql.train("no-such-task", steps=300)
    with pytest.raises(ValueError, match="time limit"):
        class NoLimit(NumpyPendulum):
            max_episode_steps = None
        bpql.train(NoLimit, steps=300)
    with pytest.raises(ValueError, match="finite bounds"):
        class Unbounded(NumpyPendulum):
            def __init__(self):
                super().__init__()
                self.action_space = bpql.Box(-np.inf, np.inf, shape=(1,))
        bpql.train(Unbounded, steps=300)
    with pytest.raises(MemoryError, match="needs about .* MiB"):
        bpql.train("pendulum", steps=300, memory_limit=1000)
    bpql.train("pendulum", steps=300, out=tmp_path / "run", **dict(TINY, eval_every=300))
    with pytest.raises(ValueError, match="overwrite"):
        bpql.train("pendulum", steps=300, out=tmp_path / "run", **dict(TINY, eval_every=300))
    assert bpql.train("pendulum", steps=3e2, out=tmp_path / "run", overwrite=True,
                      **dict(TINY, eval_every=300)).final["step"] == 300
    # The names RL users know, as on the command line; a Gymnasium id is Gymnasium's task where
    # Gymnasium is installed, else (as before it was) the built-in task it names, with a warning.
    settings = {k: v for k, v in TINY.items() if k not in ("batch", "replay")}
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", UserWarning)
        bpql.train("Pendulum-v1", steps=300, out=tmp_path / "alias", batch_size=32, buffer_size=10000, tau=0.005,
                   **dict(settings, eval_every=300))
    import json
    config = json.loads(read(tmp_path / "alias" / "config.json"))
    assert (config["env"], config["batch_size"], config["replay_capacity"], config["polyak"]) == \
        ("python:gymnasium:Pendulum-v1" if has_gymnasium() else "pendulum", 32, 10000, 0.995)
    with pytest.raises(ValueError, match="tau 0.005 gives polyak 0.995"):
        bpql.train("pendulum", steps=300, polyak=0.005)
    with pytest.raises(ValueError, match=r"^tau: 0.6 is above 0.5"):
        bpql.train("pendulum", steps=300, tau=0.6)


class Scaled(BuiltInThroughPython):
    """Two configurations of one class: the pendulum with its rewards scaled by `scale`."""

    def __init__(self, scale):
        super().__init__("pendulum")
        self.scale = scale

    def step(self, action):
        observation, reward, terminated, truncated, info = self._env.step(action)
        return observation, reward * self.scale, terminated, truncated, info

    def __deepcopy__(self, memo):
        return Scaled(self.scale)


def test_concurrent_runs_of_one_class_each_train_their_own_configuration(tmp_path):
    """Issue 29: a task was registered by its class name for the whole process, so two threads
    training Scaled(1) and Scaled(3) got each other's task (or "unknown environment" once the
    first call had unregistered it). Each run now carries its own; four threads, two
    configurations, give exactly the sequential results."""
    import threading
    small = dict(TINY, eval_every=150, warmup=50, update_after=50)
    sequential = {scale: bpql.train(Scaled(scale), steps=300, seed=2, **small).evals for scale in (1, 3)}
    assert not np.array_equal(sequential[1], sequential[3])
    results, errors = {}, []

    def run(k, scale):
        try:
            results[k] = bpql.train(Scaled(scale), steps=300, seed=2, out=tmp_path / f"run{k}", **small).evals
        except Exception as e:  # pragma: no cover - reported below
            errors.append(e)

    threads = [threading.Thread(target=run, args=(k, 1 if k % 2 == 0 else 3)) for k in range(4)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    assert not errors, errors
    for k in range(4):
        np.testing.assert_array_equal(results[k], sequential[1 if k % 2 == 0 else 3])
    # A loaded agent rebuilds its own task too: evaluations on two threads at once.
    agents = [bpql.load_agent(tmp_path / f"run{k}", env=lambda k=k: Scaled(1 if k % 2 == 0 else 3)) for k in range(2)]
    points = {}
    workers = [threading.Thread(target=lambda k=k: points.__setitem__(k, agents[k].evaluate())) for k in range(2)]
    for t in workers:
        t.start()
    for t in workers:
        t.join()
    for k in range(2):
        assert points[k]["mean"] == pytest.approx(results[k][-1][1], abs=0)


def test_a_ctrl_c_stops_a_run_on_a_built_in_task_and_leaves_it_resumable(tmp_path):
    # A SIGINT (what Ctrl-C sends) while the C++ trainer runs a built-in task: KeyboardInterrupt
    # at the next steps, and the folder resumes to the files of an uninterrupted run.
    import signal
    import threading
    settings = dict(TINY, eval_every=300)
    timer = threading.Timer(1.0, lambda: os.kill(os.getpid(), signal.SIGINT))
    timer.start()
    try:
        with pytest.raises(KeyboardInterrupt):
            bpql.train("pendulum", obs_delay=1, steps=10**7, out=tmp_path / "run", **settings)
    finally:
        timer.cancel()
    evals = np.loadtxt(tmp_path / "run" / "eval.csv", delimiter=",", skiprows=1, ndmin=2)
    assert 0 < len(evals) < 10**7 // 300, "stopped early, with evaluations written"
    steps = int(evals[-1, 0]) + 600
    resumed = bpql.resume(tmp_path / "run", steps=steps)
    fresh = bpql.train("pendulum", obs_delay=1, steps=steps, out=tmp_path / "fresh", **settings)
    assert resumed.final == fresh.final
    assert read(tmp_path / "run" / "eval.csv") == read(tmp_path / "fresh" / "eval.csv")
