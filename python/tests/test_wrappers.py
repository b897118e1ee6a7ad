"""bpql.wrappers against the real Gymnasium (issue 31): every option passes Gymnasium's checker;
the delayed stream is the true one, the right number of steps late (property tests over lags,
seeds and action delays); equal seeds give equal streams; the wrappers around a built-in task
give bpql.make's stream bit for bit; vector and single environments give the same streams; the
built-in tasks are registered. Skipped where Gymnasium is not installed (test_no_gymnasium.py
covers that venv; conftest.py refuses to skip here where the venv declares Gymnasium)."""
import warnings

import numpy as np
import pytest

gym = pytest.importorskip("gymnasium", reason="Gymnasium is not installed here")
from gymnasium.utils.env_checker import check_env  # noqa: E402  (after the skip: they need Gymnasium)

import bpql  # noqa: E402
from bpql import wrappers as W  # noqa: E402


class Recorder(gym.Wrapper):
    """The undelayed truth: every observation, reward and applied action of the inner env."""

    def reset(self, **kwargs):
        observation, info = self.env.reset(**kwargs)
        self.observations, self.rewards, self.actions = [np.array(observation)], [], []
        return observation, info

    def step(self, action):
        observation, reward, terminated, truncated, info = self.env.step(action)
        self.observations.append(np.array(observation))
        self.rewards.append(float(reward))
        self.actions.append(np.array(action))
        return observation, reward, terminated, truncated, info


def _checked(env):
    with warnings.catch_warnings():
        # The checker's advice (unbounded boxes, wrapped envs) is not a failure.
        warnings.simplefilter("ignore", UserWarning)
        check_env(env, skip_render_check=True)


CONSTANT_OPTIONS = [dict(obs_delay=2), dict(action_delay=3), dict(obs_delay=1, action_delay=2),
                    dict(obs_delay=2, action_delay=1, augmented_observation=True), dict(obs_delay=3, filler="random"),
                    dict(obs_delay=0)]
RANDOM_OPTIONS = [dict(delay="uniform:0:3"), dict(delay=(1, 4), action_delay=1), dict(delay="probs:0.2,0,0.3,0.5"),
                  dict(delay=[0.5, 0.5], hold_probability=0.3), dict(delay="uniform:0:2", update_period=3),
                  dict(delay="uniform:0:3", mode="conservative", augmented_observation=True),
                  dict(delay="uniform:1:3", action_delay=2, augmented_observation=True, filler="random")]


@pytest.mark.parametrize("task", ["Pendulum-v1", "CartPole-v1"])
@pytest.mark.parametrize("options", CONSTANT_OPTIONS)
def test_every_constant_delay_option_passes_gymnasiums_checker(task, options):
    _checked(W.ConstantDelay(gym.make(task), **options))


@pytest.mark.parametrize("task", ["Pendulum-v1", "CartPole-v1"])
@pytest.mark.parametrize("options", RANDOM_OPTIONS)
def test_every_random_delay_option_passes_gymnasiums_checker(task, options):
    _checked(W.RandomObservationDelay(gym.make(task), **options))


def test_every_registered_task_passes_the_checker_and_is_bpql_make():
    ids = bpql._gym.registered_ids()
    assert "bpql/HalfCheetah-v0" in ids and "bpql/Pendulum-v0" in ids and len(ids) == len(bpql.environment_names())
    for env_id, name in ids.items():
        env = gym.make(env_id, obs_delay=2, action_delay=1)
        _checked(env.unwrapped)
        direct = bpql.make(name, obs_delay=2, action_delay=1)
        a, _ = env.reset(seed=3)
        b, _ = direct.reset(seed=3)
        np.testing.assert_array_equal(a, b)
        for _ in range(20):
            action = direct.action_space.sample()
            ra, rb = env.step(action), direct.step(action)
            np.testing.assert_array_equal(ra[0], rb[0])
            assert ra[1:4] == rb[1:4], env_id
            if ra[2] or ra[3]:
                break


def _drive(env, seed, steps, action_seed):
    """Runs `env` from reset(seed) with random actions; the agent's stream."""
    rng = np.random.default_rng(action_seed)
    observation, info = env.reset(seed=seed)
    stream = [(observation, 0.0, False, False, info)]
    actions = []
    for _ in range(steps):
        space = env.action_space
        action = (int(rng.integers(space.n)) if isinstance(space, gym.spaces.Discrete)
                  else rng.uniform(space.low, space.high).astype(space.dtype))
        actions.append(action)
        out = env.step(action)
        stream.append(out)
        if out[2] or out[3]:
            break
    return stream, actions


@pytest.mark.parametrize("seed", [0, 1, 7])
@pytest.mark.parametrize("obs_delay, action_delay", [(0, 0), (3, 0), (0, 2), (2, 3)])
def test_a_constant_delay_shows_the_true_stream_exactly_that_many_steps_late(seed, obs_delay, action_delay):
    truth = Recorder(gym.make("Pendulum-v1", max_episode_steps=60))
    env = W.ConstantDelay(truth, obs_delay, action_delay, filler=np.array([0.5], dtype=np.float32))
    stream, actions = _drive(env, seed, 200, seed + 100)
    d = obs_delay + action_delay
    for j, (observation, reward, terminated, truncated, info) in enumerate(stream):
        np.testing.assert_array_equal(observation, truth.observations[j])  # y_j
        assert info["packet"] == j and info["observation_age"] == obs_delay
        if j > 0:
            assert reward == truth.rewards[j - 1]
        # The augmented state: y_j, then the d actions chosen since, oldest first (fillers first).
        chosen = [np.array([0.5])] * d + [np.asarray(a, dtype=float).reshape(-1) for a in actions[:j]]
        expected = np.concatenate([truth.observations[j]] + chosen[j:j + d]) if d else truth.observations[j]
        np.testing.assert_allclose(info["augmented_state"], expected, rtol=0, atol=0)
    # The agent's episode ends with the true one's last packet: 60 true steps (d_o of them blind),
    # d_o more agent steps without true ones.
    assert stream[-1][3] and len(truth.rewards) == 60 and len(stream) - 1 == 60
    # Each true step applied the action chosen action_delay steps before it (the fillers first).
    for i, applied in enumerate(truth.actions):
        np.testing.assert_array_equal(applied, _applied_at(i, obs_delay, action_delay, actions,
                                                           np.array([0.5], dtype=np.float32)))


def _applied_at(i, obs_delay, action_delay, actions, filler):
    """The action the true environment takes at its step i: the first action_delay + obs_delay
    are fillers (the pipe's, then the blind steps'), then the agent's c_j at i = j + d."""
    j = i - obs_delay - action_delay
    return filler if j < 0 else actions[j]


@pytest.mark.parametrize("seed", [0, 3, 11, 42])
@pytest.mark.parametrize("options", [dict(delay="uniform:0:4"), dict(delay="probs:0.6,0.1,0,0.3", action_delay=2),
                                     dict(delay=(2, 5), hold_probability=0.25),
                                     dict(delay="uniform:0:3", update_period=2)])
def test_a_random_delay_shows_true_observations_never_older_than_d_and_never_going_back(seed, options):
    truth = Recorder(gym.make("Pendulum-v1", max_episode_steps=80))
    env = W.RandomObservationDelay(truth, **options)
    stream, _ = _drive(env, seed, 400, seed)
    big_d = env.max_delay
    last = -1
    total = 0.0
    for t, (observation, reward, terminated, truncated, info) in enumerate(stream):
        k = info["packet"]
        np.testing.assert_array_equal(observation, truth.observations[k])
        assert k >= last, "the agent never goes back to an older packet"
        # Read only once it has arrived, and never later than D steps (but for holds/periods).
        clock = k + info["observation_age"]
        assert env.arrivals[k] <= clock
        if "hold_probability" not in options and "update_period" not in options:
            assert info["observation_age"] <= big_d
        if t > 0 and "hold_probability" not in options and "update_period" not in options:
            # The freshest: the newest packet that has arrived by now (reset returns y_0 itself,
            # once it has arrived, as the constant delay does).
            assert k == max(i for i, arrival in enumerate(env.arrivals) if arrival <= clock)
        total += reward
        if t > 0:
            assert reward == pytest.approx(sum(truth.rewards[last:k]), abs=1e-12)
        last = k
    # Every true reward reaches the agent once: the returns agree.
    assert stream[-1][2] or stream[-1][3]
    assert total == pytest.approx(sum(truth.rewards), rel=1e-12)


def test_the_drawn_delays_follow_the_requested_distribution():
    # Pearson's chi-square at the 0.999 quantile (fixed seeds) over the packets of 40 episodes.
    probs = np.array([0.1, 0.4, 0.0, 0.5])
    env = W.RandomObservationDelay(gym.make("Pendulum-v1", max_episode_steps=200), probs)
    counts = np.zeros(4)
    for episode in range(40):
        _drive(env, episode, 400, episode)
        for k, arrival in enumerate(env.arrivals):
            counts[arrival - k] += 1
    assert counts[2] == 0, "a delay of probability 0 never occurs"
    support = probs > 0
    expected = counts.sum() * probs[support]
    chi2 = float(((counts[support] - expected) ** 2 / expected).sum())
    assert chi2 < 13.82, (counts, chi2)  # chi-square(2) at 0.999


def test_the_conservative_reduction_and_a_point_mass_are_the_constant_delay():
    for seed in (0, 5):
        constant, _ = _drive(W.ConstantDelay(gym.make("CartPole-v1"), 3, 1), seed, 300, seed)
        for options in (dict(delay="uniform:0:3", mode="conservative"), dict(delay="probs:0,0,0,1"),
                        dict(delay=(3, 3))):
            other, _ = _drive(W.RandomObservationDelay(gym.make("CartPole-v1"), action_delay=1, **options), seed, 300,
                              seed)
            assert len(other) == len(constant), options
            for a, b in zip(constant, other):
                np.testing.assert_array_equal(a[0], b[0])
                assert a[1:4] == b[1:4]
                np.testing.assert_array_equal(a[4]["augmented_state"], b[4]["augmented_state"])


@pytest.mark.parametrize("wrapper, options", [(W.ConstantDelay, dict(obs_delay=2, filler="random")),
                                              (W.RandomObservationDelay, dict(delay="uniform:0:4", hold_probability=0.2))])
def test_equal_seeds_give_equal_streams_and_other_seeds_others(wrapper, options):
    def run(seed):
        return _drive(wrapper(gym.make("Pendulum-v1", max_episode_steps=50), **options), seed, 100, 9)[0]
    a, b, c = run(4), run(4), run(5)
    assert all(np.array_equal(x[0], y[0]) and x[1:4] == y[1:4] for x, y in zip(a, b)) and len(a) == len(b)
    assert any(not np.array_equal(x[0], y[0]) for x, y in zip(a, c))


@pytest.mark.parametrize("obs_delay, action_delay", [(0, 0), (2, 0), (0, 3), (3, 2)])
def test_the_wrapper_around_a_built_in_task_is_bpql_make_bit_for_bit(obs_delay, action_delay):
    inner = bpql.make("pendulum")
    wrapped = W.ConstantDelay(inner, obs_delay, action_delay, filler=inner.noop_action)
    direct = bpql.make("pendulum", obs_delay=obs_delay, action_delay=action_delay)
    for seed in (5, 6):
        a, ia = direct.reset(seed=seed)
        b, ib = wrapped.reset(seed=seed)
        np.testing.assert_array_equal(a, b)
        np.testing.assert_array_equal(ia["augmented_state"], ib["augmented_state"])
        rng = np.random.default_rng(seed)
        for _ in range(250):
            action = rng.uniform(-2, 2, size=1)
            ra, rb = direct.step(action), wrapped.step(action)
            np.testing.assert_array_equal(ra[0], rb[0])
            assert ra[1:4] == rb[1:4]
            np.testing.assert_array_equal(ra[4]["augmented_state"], rb[4]["augmented_state"])
            if ra[2] or ra[3]:
                break
        assert ra[3], "the episode ended at the task's time limit in both"


@pytest.mark.parametrize("wrapper, options, singles", [
    (W.ConstantDelay, dict(obs_delay=[0, 2, 5]), [dict(obs_delay=0), dict(obs_delay=2), dict(obs_delay=5)]),
    (W.RandomObservationDelay, dict(delay=["uniform:0:2", "uniform:1:4", "probs:0.5,0.5"], action_delay=1),
     [dict(delay="uniform:0:2", action_delay=1), dict(delay="uniform:1:4", action_delay=1),
      dict(delay="probs:0.5,0.5", action_delay=1)]),
])
def test_a_vector_of_delayed_envs_is_the_single_ones_side_by_side(wrapper, options, singles):
    def fn():
        return gym.make("Pendulum-v1", max_episode_steps=40)
    vector = W.make_vector(fn, 3, wrapper, **options)
    observations, infos = vector.reset(seed=10)
    envs = [wrapper(fn(), **kw) for kw in singles]
    firsts = [env.reset(seed=10 + i) for i, env in enumerate(envs)]
    for i, (observation, info) in enumerate(firsts):
        np.testing.assert_array_equal(observations[i], observation)
    rng = np.random.default_rng(0)
    for _ in range(35):  # within the first episodes (no autoreset yet)
        actions = rng.uniform(-2, 2, size=(3, 1)).astype(np.float32)
        vo, vr, vterm, vtrunc, vinfo = vector.step(actions)
        for i, env in enumerate(envs):
            o, r, term, trunc, info = env.step(actions[i])
            np.testing.assert_array_equal(vo[i], o)
            assert vr[i] == pytest.approx(r, abs=1e-6) and vterm[i] == term and vtrunc[i] == trunc
    vector.close()


def test_bad_options_are_refused_naming_the_option():
    env = gym.make("Pendulum-v1")
    cases = [
        (lambda: W.ConstantDelay(env, obs_delay=-1), ValueError, "^obs_delay: -1 is below 0"),
        (lambda: W.ConstantDelay(env, action_delay=1.5), TypeError, "^action_delay: expected an integer"),
        (lambda: W.ConstantDelay(env, filler=[9.0]), ValueError, r"^filler: \[9.0\] is not in the action space"),
        (lambda: W.RandomObservationDelay(env, "uniform:3:1"), ValueError, r"^delay: uniform\(3, 1\) needs"),
        (lambda: W.RandomObservationDelay(env, "gauss:1"), ValueError, "^delay: 'gauss:1' is not uniform"),
        (lambda: W.RandomObservationDelay(env, [0.5, 0.4]), ValueError, "^delay: the probabilities sum to"),
        (lambda: W.RandomObservationDelay(env, [0.5, -0.5, 1.0]), ValueError, "^delay: p1 = -0.5"),
        (lambda: W.RandomObservationDelay(env, [0.5, 0.5, 0.0]), ValueError, "^delay: the last probability p2 is 0"),
        (lambda: W.RandomObservationDelay(env, 2, hold_probability=1.0), ValueError, r"^hold_probability: 1.0 is not in"),
        (lambda: W.RandomObservationDelay(env, 2, update_period=0), ValueError, "^update_period: 0 is below 1"),
        (lambda: W.RandomObservationDelay(env, 2, mode="fresh"), ValueError, "^mode: 'fresh' is not"),
        (lambda: W.RandomObservationDelay(env, 2, mode="conservative", hold_probability=0.1), ValueError,
         "^hold_probability and update_period: only with mode='freshest'"),
        (lambda: W.make_vector(lambda: env, 2, obs_delay=[1, 2, 3]), ValueError, "^obs_delay: 3 values for 2"),
    ]
    for make, error, message in cases:
        with pytest.raises(error, match=message):
            make()
    delayed = W.ConstantDelay(gym.make("Pendulum-v1"), 1)
    with pytest.raises(RuntimeError, match="before reset"):
        delayed.step(np.zeros(1, dtype=np.float32))


def test_more_augmented_actions_pad_in_front_of_the_same_pending_actions():
    plain = W.ConstantDelay(gym.make("Pendulum-v1"), 2, 1, filler="random")
    padded = W.ConstantDelay(gym.make("Pendulum-v1"), 2, 1, filler="random", augmented_actions=5,
                             augmented_observation=True)
    assert padded.observation_space.shape == (3 + 5,) and padded.augmented_actions == 5 and padded.delay == 3
    a, _ = _drive(plain, 1, 30, 2)
    b, _ = _drive(padded, 1, 30, 2)
    for x, y in zip(a, b):
        np.testing.assert_array_equal(y[0], y[4]["augmented_state"])
        # y, then 2 older actions, then the same 3 pending ones.
        np.testing.assert_array_equal(y[0][:3], x[4]["augmented_state"][:3])
        np.testing.assert_array_equal(y[0][-3:], x[4]["augmented_state"][-3:])
    with pytest.raises(ValueError, match="^augmented_actions: 2 is below 3"):
        W.ConstantDelay(gym.make("Pendulum-v1"), 2, 1, augmented_actions=2)


@pytest.mark.parametrize("wrapper, options", [(W.ConstantDelay, dict(obs_delay=5)),
                                              (W.RandomObservationDelay, dict(delay="uniform:0:6"))])
def test_a_long_episode_holds_only_the_packets_in_flight(wrapper, options):
    # The packets before the agent's current one are dropped as it goes (it never goes back):
    # a long episode's memory stays bounded, and the stream is the same.
    env = wrapper(Recorder(gym.make("Pendulum-v1", max_episode_steps=3000)), **options)
    stream, _ = _drive(env, 0, 3000, 0)
    assert len(stream) - 1 == 3000
    assert len(env._packets) <= 64 + 7 + 1  # private: the count of packets kept
    for observation, _, _, _, info in stream[-50:]:
        np.testing.assert_array_equal(observation, env.env.observations[info["packet"]])


def test_the_examples_of_docs_gymnasium_md_run(tmp_path, monkeypatch):
    # docs/gymnasium.md's Python blocks, in order, in one namespace (as a notebook would).
    import os
    import re
    page = os.path.join(os.path.dirname(__file__), "..", "..", "docs", "gymnasium.md")
    with open(page, encoding="utf-8") as f:
        blocks = re.findall(r"```python\n(.*?)```", f.read(), flags=re.S)
    assert len(blocks) >= 6
    monkeypatch.chdir(tmp_path)
    namespace = {}
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", UserWarning)
        for block in blocks:
            exec(compile(block, page, "exec"), namespace)
    assert namespace["actions"].shape == (2, 1) and namespace["agent"].delay == 3
    namespace["envs"].close()
