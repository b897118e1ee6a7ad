"""The built-in tasks behind constant delays with Gymnasium's API (``bpql.make``,
``bpql.DelayedEnv``) and their spaces, re-exported by ``bpql``."""

import numpy as _np

from . import _args, _bpql


class Box:
    """A box of real vectors (Gymnasium's ``Box`` when gymnasium is not installed):
    ``shape``, ``dtype``, ``low``, ``high``; ``sample()`` and ``contains(x)``."""

    def __init__(self, low, high, shape, dtype=_np.float64, seed=None):
        self.shape = tuple(shape)
        self.dtype = _np.dtype(dtype)
        self.low = _np.broadcast_to(_np.asarray(low, dtype=self.dtype), self.shape).copy()
        self.high = _np.broadcast_to(_np.asarray(high, dtype=self.dtype), self.shape).copy()
        self._rng = _np.random.default_rng(seed)

    def sample(self):
        """A uniform sample (bounded dimensions) or a standard normal one (unbounded)."""
        finite = _np.isfinite(self.low) & _np.isfinite(self.high)
        x = self._rng.standard_normal(self.shape)
        x[finite] = self._rng.uniform(self.low[finite], self.high[finite])
        return x.astype(self.dtype)

    def contains(self, x):
        """Whether ``x`` has the box's shape and lies within its bounds."""
        x = _np.asarray(x)
        return x.shape == self.shape and bool(_np.all(x >= self.low) and _np.all(x <= self.high))

    def __repr__(self):
        return f"Box({self.low.min()}, {self.high.max()}, {self.shape}, {self.dtype})"


class Discrete:
    """Actions 0..n-1 (Gymnasium's ``Discrete`` when gymnasium is not installed)."""

    def __init__(self, n, seed=None):
        self.n = int(n)
        self.shape = ()
        self.dtype = _np.dtype(_np.int64)
        self._rng = _np.random.default_rng(seed)

    def sample(self):
        """A uniform action index."""
        return int(self._rng.integers(self.n))

    def contains(self, x):
        """Whether ``x`` is an integer action index 0..n-1."""
        return isinstance(x, (int, _np.integer)) and 0 <= int(x) < self.n

    def __repr__(self):
        return f"Discrete({self.n})"


def _spaces():
    try:
        import gymnasium.spaces as spaces
        return spaces.Box, spaces.Discrete
    except ImportError:
        return Box, Discrete


try:  # With Gymnasium installed, the built-in tasks are gymnasium.Env's (its checker passes).
    import gymnasium as _gymnasium
    _EnvBase = _gymnasium.Env
except ImportError:
    _gymnasium = None
    _EnvBase = object


def environment_names():
    """Names accepted by ``make``: the classic-control tasks and the MuJoCo tasks."""
    return list(_bpql._environment_names())


class DelayedEnv(_EnvBase):
    """A built-in task behind constant observation and action delays, with Gymnasium's API
    (a ``gymnasium.Env`` where Gymnasium is installed).

    ``reset(seed=None) -> (observation, info)`` starts an episode: the true task is reset and
    the first d = obs_delay + action_delay actions are the task's no-op (Algorithm 1); the
    observation returned is y_0, the first true state. ``step(action) -> (observation, reward,
    terminated, truncated, info)``: ``action`` is the agent's next action c_j, and what comes
    back is the feedback of the transition d steps before it (y_{k+1}, r_k and its flags), as
    the paper's agents receive it. ``info["augmented_state"]`` is the augmented state
    s̄ = (y_{j-d}, c_{j-d}, ..., c_{j-1}) the paper's BPQL critic and Augmented SAC's actor see:
    the latest observation followed by the d actions chosen since, oldest first, in the task's
    action coordinates. With no delay it is the observation itself.
    """

    metadata = {"render_modes": []}
    render_mode = None

    def __init__(self, name, obs_delay=0, action_delay=0, actuator_noise=0.0, model=None, noise_seed=0):
        self._task = _bpql._DelayedTask(_args.text(name, "name"), _args.integer(obs_delay, "obs_delay", low=0, high=2**31 - 1),
                                        _args.integer(action_delay, "action_delay", low=0, high=2**31 - 1),
                                        _args.real(actuator_noise, "actuator_noise", low=0.0),
                                        "" if model is None else _args.text(str(model), "model"),
                                        _args.integer(noise_seed, "noise_seed", low=0))
        box, discrete = _spaces()
        t = self._task
        self.observation_space = box(-_np.inf, _np.inf, shape=(t.observation_dim,), dtype=_np.float64)
        if t.discrete:
            self.action_space = discrete(t.num_actions)
        else:
            self.action_space = box(_np.array(t.action_low), _np.array(t.action_high), shape=(t.action_dim,),
                                    dtype=_np.float64)
        self._episodes = 0
        self._seed = None

    name = property(lambda self: self._task.name, doc="the task's name")
    obs_delay = property(lambda self: self._task.obs_delay, doc="observation delay d_o")
    action_delay = property(lambda self: self._task.action_delay, doc="action delay d_a")
    delay = property(lambda self: self._task.delay, doc="total delay d = d_o + d_a")
    max_episode_steps = property(lambda self: self._task.max_episode_steps, doc="the task's time limit")
    true_return = property(lambda self: self._task.true_return,
                           doc="the true task's return in this episode so far (the blind start's rewards included): "
                               "what the trainer's evaluations report, where the rewards step() returns arrive d "
                               "steps late")

    noop_action = property(lambda self: _np.array(self._task.noop_action), doc="the task's no-op, the filler action")

    def reset(self, *, seed=None, options=None):
        """Starts an episode; with ``seed=None`` the next seed after the last one given."""
        if seed is not None and _gymnasium is not None:
            super().reset(seed=seed)  # Gymnasium's np_random (the task's own generator is C++)
        if seed is None:
            seed = 0 if self._seed is None else self._seed + 1
        self._seed = _args.integer(seed, "seed", low=0)
        observation = self._task.reset(self._seed)
        return observation, {"augmented_state": self._task.augmented_state(), "delay": self.delay}

    def step(self, action):
        """One agent step; see the class documentation for what comes back."""
        observation, reward, terminated, truncated = self._task.step(_np.atleast_1d(_np.asarray(action, dtype=float)))
        return observation, reward, terminated, truncated, {"augmented_state": self._task.augmented_state()}

    def close(self):
        """Nothing to release (present for Gymnasium's API)."""

    def __repr__(self):
        return f"bpql.DelayedEnv({self.name!r}, obs_delay={self.obs_delay}, action_delay={self.action_delay})"


def make(name, obs_delay=0, action_delay=0, actuator_noise=0.0, model=None):
    """A built-in task (``environment_names()``; MuJoCo tasks with ``model`` an optional MJCF
    file) behind constant delays, with Gymnasium's reset/step API (see ``DelayedEnv``).
    ``actuator_noise`` is the std of Gaussian noise added to continuous actions."""
    if not getattr(_bpql, "has_deep", False):
        raise RuntimeError("bpql was built without the deep side (BPQL_DEEP=OFF)")
    return DelayedEnv(name, obs_delay, action_delay, actuator_noise, model)
