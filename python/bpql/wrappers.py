"""Delays for any Gymnasium environment: ``gymnasium.Wrapper``\\ s that put the paper's constant
observation and action delays, or random observation delays, between an environment and its
agent, and their vector versions (docs/gymnasium.md). Needs Gymnasium (``pip install
bpql[gymnasium]``).

The timeline is the one of ``bpql.make`` and of the trainer (``DelayedEnvironment``, docs/
random-delays.md): the true environment takes one step per agent step; the feedback of a true
step (its observation, reward and flags) is a *packet*, numbered k = 0 (the reset's
observation y_0), 1, 2, ...; packet k is sent when the true environment has taken k steps and
reaches the agent some steps later. ``reset`` takes the *blind* steps until y_0 arrives (the
filler actions of Algorithm 1) and returns y_0; each ``step(c)`` applies the action due now (c
itself, or the one chosen ``action_delay`` steps before) and returns the newest packet the
agent has. The episode ends for the agent when the packet carrying the true episode's end
arrives, not when the true environment stops.
"""

import collections as _collections
import copy as _copy
import re as _re

import numpy as _np

try:
    import gymnasium as _gym
    from gymnasium import spaces as _spaces
except ImportError as _error:  # pragma: no cover - the no-Gymnasium venv checks this message
    raise ImportError("bpql.wrappers needs Gymnasium: pip install 'bpql[gymnasium]'") from _error

__all__ = ["ConstantDelay", "RandomObservationDelay", "make_vector", "delay_distribution"]

# The wrappers' own generator (random fillers, lags, holds) shares no stream with the
# environment's: a seed s gives it default_rng([s, _SALT]).
_SALT = 0x62_70_71_6C  # "bpql"


def delay_distribution(spec):
    """The probabilities (p_0, ..., p_D) of an observation delay ``spec``: ``"uniform:LOW:HIGH"``
    or ``"probs:p0,p1,...,pD"`` (the spellings of ``bpql train --obs-delay-dist``), a pair
    ``(low, high)`` (uniform on low..high), a list of probabilities, or an integer (a constant
    delay). ValueError naming the entry for anything else."""
    if isinstance(spec, (bool, _np.bool_)):
        raise TypeError("delay: expected a spec, got a bool")
    if isinstance(spec, (int, _np.integer)):
        if spec < 0:
            raise ValueError(f"delay: {spec} is negative")
        return _np.eye(int(spec) + 1)[-1]
    if isinstance(spec, str):
        match = _re.fullmatch(r"uniform:(\d+):(\d+)", spec)
        if match:
            return delay_distribution((int(match.group(1)), int(match.group(2))))
        if spec.startswith("probs:"):
            try:
                probs = [float(p) for p in spec[len("probs:"):].split(",")]
            except ValueError:
                raise ValueError(f"delay: '{spec}' has an entry that is not a number") from None
            return delay_distribution(probs)
        raise ValueError(f"delay: '{spec}' is not uniform:LOW:HIGH or probs:p0,...,pD")
    values = list(spec)
    if len(values) == 2 and all(isinstance(v, (int, _np.integer)) and not isinstance(v, bool) for v in values):
        low, high = (int(v) for v in values)
        if not 0 <= low <= high:
            raise ValueError(f"delay: uniform({low}, {high}) needs 0 <= low <= high")
        probs = _np.zeros(high + 1)
        probs[low:] = 1.0 / (high - low + 1)
        return probs
    probs = _np.asarray(values, dtype=float)
    if probs.ndim != 1 or probs.size == 0:
        raise ValueError("delay: the probabilities must be a non-empty list")
    for k, p in enumerate(probs):
        if not (_np.isfinite(p) and p >= 0):
            raise ValueError(f"delay: p{k} = {p} is not a finite number >= 0")
    if abs(probs.sum() - 1.0) > 1e-9:
        raise ValueError(f"delay: the probabilities sum to {probs.sum()!r}, not 1")
    if probs[-1] == 0:
        raise ValueError(f"delay: the last probability p{probs.size - 1} is 0 (D is the last delay that can occur)")
    return probs


def _filler_action(space, filler):
    if filler is None:  # the middle of a box (0 where the box holds it), action 0 of a Discrete
        if isinstance(space, _spaces.Discrete):
            return space.start
        if isinstance(space, _spaces.Box):
            return _np.clip(_np.zeros(space.shape), space.low, space.high).astype(space.dtype)
        raise ValueError(f"filler: give one for an action space {space} (neither Box nor Discrete)")
    if isinstance(filler, str):
        if filler != "random":
            raise ValueError(f"filler: '{filler}' is not 'random', None or an action")
        return filler
    action = _np.asarray(filler, dtype=space.dtype) if isinstance(space, _spaces.Box) else filler
    if action not in space:
        raise ValueError(f"filler: {filler!r} is not in the action space {space}")
    return action


def _action_vector(space, action):
    """An action in the augmented state's coordinates: a Box action as its values, a Discrete one
    as its index (as ``bpql.make``'s ``info["augmented_state"]`` has them)."""
    return _np.asarray(action, dtype=float).reshape(-1)


def _augmented_space(observation_space, action_space, length):
    if not (isinstance(observation_space, _spaces.Box) and len(observation_space.shape) == 1):
        raise ValueError(f"augmented_observation: needs a 1-d Box observation space, not {observation_space}")
    if isinstance(action_space, _spaces.Box):
        a_low, a_high = action_space.low.reshape(-1), action_space.high.reshape(-1)
    elif isinstance(action_space, _spaces.Discrete):
        a_low = _np.array([action_space.start], dtype=float)
        a_high = _np.array([action_space.start + action_space.n - 1], dtype=float)
    else:
        raise ValueError(f"augmented_observation: needs a Box or Discrete action space, not {action_space}")
    low = _np.concatenate([observation_space.low.astype(float)] + [a_low.astype(float)] * length)
    high = _np.concatenate([observation_space.high.astype(float)] + [a_high.astype(float)] * length)
    return _spaces.Box(low, high, dtype=_np.float64)


def _count(value, name, low=0):
    if isinstance(value, (bool, _np.bool_)) or not isinstance(value, (int, _np.integer)):
        raise TypeError(f"{name}: expected an integer, got {type(value).__name__}")
    if value < low:
        raise ValueError(f"{name}: {value} is below {low}")
    return int(value)


class _DelayChannel(_gym.Wrapper):
    """The timeline both wrappers share (the module's documentation); subclasses say when each
    packet arrives (``_draw_delay``) and which packet the agent has (``_choose``)."""

    def __init__(self, env, max_delay, action_delay, filler, augmented_observation, augmented_actions):
        super().__init__(env)
        self._max_delay = max_delay
        self._action_delay = _count(action_delay, "action_delay")
        self._filler = _filler_action(env.action_space, filler)
        self._augmented = bool(augmented_observation)
        self._length = self._max_delay + self._action_delay  # actions in the augmented state
        if augmented_actions is not None:
            # More than D + d_a: older actions in front, so that sub-environments with other
            # delays have augmented states of one size (make_vector).
            self._length = _count(augmented_actions, "augmented_actions", low=self._length)
        if self._augmented:
            self.observation_space = _augmented_space(env.observation_space, env.action_space, self._length)
        self._rng = _np.random.default_rng([0, _SALT])
        self._started = False

    # What the agent knows.
    delay = property(lambda self: self._max_delay + self._action_delay, doc="the augmented state's delay D + d_a")
    augmented_actions = property(lambda self: self._length, doc="actions in the augmented state (D + d_a or more)")
    action_delay = property(lambda self: self._action_delay, doc="the constant action delay d_a")

    def _next_filler(self):
        if isinstance(self._filler, str):  # "random": from the wrapper's generator
            space = self.env.action_space
            if isinstance(space, _spaces.Discrete):
                return space.start + int(self._rng.integers(space.n))
            low, high = space.low, space.high
            x = self._rng.uniform(_np.where(_np.isfinite(low), low, -1.0), _np.where(_np.isfinite(high), high, 1.0))
            return x.astype(space.dtype)
        return _copy.deepcopy(self._filler)

    def _apply(self, action):
        """One true step: the action due now goes to the environment, its packet is sent."""
        self._chosen.append(_action_vector(self.env.action_space, action))  # c_j, in choice order
        if self._action_delay:
            self._pipe.append(action)
            action = self._pipe.popleft()
        self._clock += 1
        if self._inner_done:
            return
        observation, reward, terminated, truncated, info = self.env.step(action)
        self._inner_done = bool(terminated or truncated)
        self._send(observation, float(reward), bool(terminated), bool(truncated), info)

    def _send(self, observation, reward, terminated, truncated, info):
        k = self._base + len(self._packets)
        self._packets.append((_np.array(observation, copy=True), reward, terminated, truncated, info))
        self._arrival.append(k + self._draw_delay())

    def _packet(self, k):
        return self._packets[k - self._base]

    def _sent(self):
        """Packets sent so far in this episode (the next one's index)."""
        return self._base + len(self._packets)

    def _arrived(self, k):
        return self._arrival[k] <= self._clock

    def _augmented_state(self):
        observation = _np.asarray(self._packet(self._current)[0], dtype=float).reshape(-1)
        recent = list(self._chosen)[len(self._chosen) - self._length:] if self._length else []
        return _np.concatenate([observation] + recent) if recent else observation.copy()

    def _info(self, info):
        out = _copy.deepcopy(info)
        out["augmented_state"] = self._augmented_state()
        out["packet"] = self._current
        out["observation_age"] = self._clock - self._current
        return out

    def _observation(self):
        if self._augmented:
            return self._augmented_state()
        return _np.array(self._packet(self._current)[0], copy=True)

    def reset(self, *, seed=None, options=None):
        """Resets the true environment (``seed`` and ``options`` passed on; a seed also reseeds
        the wrapper's generator), takes the blind filler steps until y_0 arrives, returns y_0
        (or the augmented state) and an info with ``augmented_state``, ``packet`` (0) and
        ``observation_age`` (the steps since y_0 was sent)."""
        if seed is not None:
            self._rng = _np.random.default_rng([_count(seed, "seed"), _SALT])
        observation, info = self.env.reset(seed=seed, options=options)
        # Packets from index _base on (the ones before the agent's current one are dropped, so
        # that a long episode holds no more than the packets in flight).
        self._packets, self._arrival, self._base = [], [], 0
        self._clock, self._current, self._inner_done, self._steps = 0, 0, False, 0
        self._send(observation, 0.0, False, False, info)
        blind = self._first_reading()  # blind steps until y_0 is read: d_o, or y_0's own delay
        # The filler actions c_0, c_1, ...: the first action_delay fill the pipe, the next ones
        # are the blind steps' (Algorithm 1's order, as DelayedEnvironment's start actions).
        fillers = [self._next_filler() for _ in range(self._action_delay + blind)]
        space = self.env.action_space
        # Before them, where y_0 came early (blind < D), slots the augmented state pads: no
        # action of this episode (the first age + action_delay actions after y_k are the ones).
        padding = [_action_vector(space, _filler_action(space, None))] * (self._length - self._action_delay - blind)
        self._chosen = _collections.deque(padding + [_action_vector(space, a) for a in fillers[:self._action_delay]],
                                          maxlen=max(self._length, 1))
        self._pipe = _collections.deque(fillers[:self._action_delay])
        for action in fillers[self._action_delay:]:
            self._apply(action)
        self._started, self._done = True, False
        return self._observation(), self._info(self._packet(0)[4])

    def step(self, action):
        """Applies the action due now and returns the newest packet the agent has: its
        observation (or the augmented state), the rewards of the packets it covers since the
        last step (their sum: no reward is lost when a packet overtakes others), its flags and
        an info with the packet's own info, ``augmented_state``, ``packet`` and
        ``observation_age``."""
        if not self._started:
            raise RuntimeError("step() before reset()")
        if self._done:
            raise RuntimeError("step() after the episode ended: call reset()")
        self._apply(action)
        self._steps += 1
        previous = self._current
        self._current = self._choose(previous)
        reward = sum(self._packet(k)[1] for k in range(previous + 1, self._current + 1))
        _, _, terminated, truncated, info = self._packet(self._current)
        if self._current == previous:
            terminated = truncated = False
            info = {}
        self._done = terminated or truncated
        out = self._observation(), float(reward), terminated, truncated, self._info(info)
        if self._current - self._base >= 64:  # the agent never goes back: older packets go
            del self._packets[:self._current - self._base]
            self._base = self._current
        return out

    def _first_reading(self):
        return self._arrival[0]


class ConstantDelay(_DelayChannel, _gym.utils.RecordConstructorArgs):
    """The constant-delay MDP of the paper around any ``gymnasium.Env``: the agent's j-th
    observation is the true y_{j-obs_delay}, its reward r_{j-obs_delay-1}, and its action takes
    effect ``action_delay`` steps after it is chosen. ``info["augmented_state"]`` is
    (y_{j-d}, c_{j-d}, ..., c_{j-1}), d = obs_delay + action_delay, the actions in the action
    space's coordinates (a Discrete action as its index); ``augmented_observation=True`` makes
    it the observation (a Box over the observation's and d actions' bounds). ``filler``: the
    actions before the first informed choice (Algorithm 1): None (0 clipped into a Box, the
    first action of a Discrete), ``"random"`` (drawn from the wrapper's generator, seeded by
    ``reset(seed=...)``) or an action. ``augmented_actions``: more actions than d in the augmented
    state (older ones in front; make_vector's common size). With a built-in task and its no-op as the filler, the
    stream is ``bpql.make(name, obs_delay, action_delay)``'s, bit for bit (tested)."""

    def __init__(self, env, obs_delay=0, action_delay=0, *, filler=None, augmented_observation=False,
                 augmented_actions=None):
        # Recorded for env.spec, so that gymnasium.make can build the wrapped environment again.
        _gym.utils.RecordConstructorArgs.__init__(self, obs_delay=obs_delay, action_delay=action_delay, filler=filler,
                                                  augmented_observation=augmented_observation,
                                                  augmented_actions=augmented_actions)
        self._obs_delay = _count(obs_delay, "obs_delay")
        _DelayChannel.__init__(self, env, self._obs_delay, action_delay, filler, augmented_observation,
                               augmented_actions)

    obs_delay = property(lambda self: self._obs_delay, doc="the constant observation delay d_o")

    def _draw_delay(self):
        return self._obs_delay

    def _choose(self, previous):
        following = previous + 1  # one packet a step, in order
        return following if following < self._sent() and self._arrived(following) else previous


class RandomObservationDelay(_DelayChannel, _gym.utils.RecordConstructorArgs):
    """Random observation delays around any ``gymnasium.Env``: packet k's delay is drawn from
    ``delay`` (``delay_distribution``: ``"uniform:LOW:HIGH"``, ``(low, high)``,
    ``"probs:p0,...,pD"`` or a list), independently per packet, from the wrapper's generator
    (seeded by ``reset(seed=...)``; equal seeds give equal streams), so packets may arrive out
    of order. ``action_delay`` stays constant.

    ``mode="freshest"`` (the default): at each step the agent takes the newest packet that has
    arrived (never an older one than it has), except that with ``hold_probability`` it keeps the
    last one (a dropped update) and it updates only every ``update_period`` steps (a slower
    sensor). ``info["observation_age"]`` says how old the observation is, so the agent knows
    which of the D + action_delay actions in ``info["augmented_state"]`` = (y_k, the latest
    D + d_a chosen actions, oldest first) came after y_k: the last age + d_a of them.

    ``mode="conservative"``: the trainer's reduction (docs/random-delays.md): the agent waits for
    the oldest possible packet, y_{j-D} at step j, which has always arrived: the stream is the
    constant delay D's exactly (``ConstantDelay(env, D, action_delay)``), whatever the draws."""

    def __init__(self, env, delay, action_delay=0, *, hold_probability=0.0, update_period=1, mode="freshest",
                 filler=None, augmented_observation=False, augmented_actions=None):
        _gym.utils.RecordConstructorArgs.__init__(self, delay=delay, action_delay=action_delay,
                                                  hold_probability=hold_probability, update_period=update_period,
                                                  mode=mode, filler=filler,
                                                  augmented_observation=augmented_observation,
                                                  augmented_actions=augmented_actions)
        self._probs = delay_distribution(delay)
        self._cumulative = _np.cumsum(self._probs) / self._probs.sum()
        if mode not in ("freshest", "conservative"):
            raise ValueError(f"mode: '{mode}' is not freshest or conservative")
        hold = float(hold_probability)
        if not 0.0 <= hold < 1.0:
            raise ValueError(f"hold_probability: {hold_probability!r} is not in [0, 1)")
        self._period = _count(update_period, "update_period", low=1)
        if mode == "conservative" and (hold > 0 or self._period > 1):
            raise ValueError("hold_probability and update_period: only with mode='freshest' (the conservative "
                             "reduction sees every packet at its worst-case time)")
        self._mode, self._hold = mode, hold
        _DelayChannel.__init__(self, env, self._probs.size - 1, action_delay, filler, augmented_observation,
                               augmented_actions)

    max_delay = property(lambda self: self._max_delay, doc="D, the largest delay that can occur")
    arrivals = property(lambda self: list(self._arrival),
                        doc="this episode's packets' arrival times so far (packet k was sent at time k and drew "
                            "the delay arrivals[k] - k)")
    mode = property(lambda self: self._mode, doc="freshest or conservative")
    probabilities = property(lambda self: self._probs.copy(), doc="P(delay = k), k = 0..D")

    def _draw_delay(self):
        return int(_np.searchsorted(self._cumulative, self._rng.random(), side="right"))

    def _arrived(self, k):
        if self._mode == "conservative":  # each packet is read at its worst-case time
            return k + self._max_delay <= self._clock
        return super()._arrived(k)

    def _first_reading(self):
        return self._max_delay if self._mode == "conservative" else self._arrival[0]

    def _choose(self, previous):
        newest = previous
        for k in range(previous + 1, self._sent()):
            if self._arrived(k):
                newest = k
        if self._mode == "conservative" or newest == previous:
            return newest
        if self._hold > 0 and self._rng.random() < self._hold:
            return previous
        if self._steps % self._period != 0:
            return previous
        return newest


def make_vector(env_fn, num_envs, wrapper=ConstantDelay, *, vectorization_mode="sync", **delays):
    """A ``gymnasium.vector`` environment of ``num_envs`` delayed copies of ``env_fn()`` (a
    function returning a ``gymnasium.Env``, or a Gymnasium id), each wrapped by ``wrapper``
    (``ConstantDelay`` or ``RandomObservationDelay``) with ``delays``; a keyword given as a list
    of ``num_envs`` values gives each sub-environment its own (``obs_delay=[0, 2, 5]``: a lag per
    sub-environment). Each sub-environment is the single wrapper, so that a vector run is the
    single runs side by side (tested); the delay wraps the environment before the vector's
    autoreset, which therefore resets a sub-environment when its agent's episode ends.
    ``vectorization_mode``: ``"sync"`` or ``"async"``. The augmented states of all
    sub-environments hold the largest D + action_delay actions (``augmented_actions``; each
    sub-environment's ``info["observation_age"]`` + its action delay says how many of the last
    ones came after its observation), so that they stack, also as observations."""
    count = _count(num_envs, "num_envs", low=1)

    def each(key, value):  # a list of one value per sub-environment (delay: a list of specs)
        if key == "delay":
            return isinstance(value, list) and all(isinstance(v, (str, tuple, list)) for v in value)
        return isinstance(value, (list, tuple))

    for key, value in delays.items():
        if each(key, value) and len(value) != count:
            raise ValueError(f"{key}: {len(value)} values for {count} sub-environments")
    per_env = [{key: (value[i] if each(key, value) else value) for key, value in delays.items()}
               for i in range(count)]
    make_one = (lambda: _gym.make(env_fn)) if isinstance(env_fn, str) else env_fn

    def factory(kwargs):
        return lambda: wrapper(make_one(), **kwargs)

    if "augmented_actions" not in delays:  # one augmented-state size for all: the largest D + d_a
        def total(kwargs):
            d = (kwargs.get("obs_delay", 0) if wrapper is ConstantDelay
                 else delay_distribution(kwargs["delay"]).size - 1 if "delay" in kwargs else 0)
            return d + kwargs.get("action_delay", 0)
        length = max(total(kwargs) for kwargs in per_env)
        for kwargs in per_env:
            kwargs["augmented_actions"] = length
    fns = [factory(kwargs) for kwargs in per_env]
    if vectorization_mode == "sync":
        return _gym.vector.SyncVectorEnv(fns)
    if vectorization_mode == "async":
        return _gym.vector.AsyncVectorEnv(fns)
    raise ValueError(f"vectorization_mode: '{vectorization_mode}' is not sync or async")
