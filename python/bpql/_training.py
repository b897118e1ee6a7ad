"""Training the deep agents from Python: ``train``, ``resume`` and ``load_agent``.

The C++ trainer of ``bpql train`` does the work, with the same settings, run folder and
results; these functions only translate arguments. A Python environment is called by the
trainer for every reset and step (the trainer takes the GIL for each call).
"""

import copy as _copy
import json as _json
import math as _math
import os as _os
import re as _re
import warnings as _warnings

import numpy as _np

from . import _args, _bpql

__all__ = ["train", "resume", "load_agent", "TrainedAgent", "TrainResult"]

_PYTHON_PREFIX = "python:"
# A Gymnasium id is recorded as "python:gymnasium:ID", so that resume, load_agent and evaluate
# can make it again without being given the environment.
_GYMNASIUM_PREFIX = "gymnasium:"


def _gymnasium_id(env):
    """`env` when it is an id that gymnasium.make knows and no built-in task's name, else None."""
    if not isinstance(env, str) or env in _bpql._environment_names():
        return None
    try:
        import gymnasium
    except ImportError:
        return None
    try:
        gymnasium.spec(env)
    except gymnasium.error.Error:
        return None
    return env


def _has_gymnasium():
    try:
        import gymnasium  # noqa: F401
        return True
    except ImportError:
        return False


def _gymnasium_factory(env_id):
    import gymnasium

    def factory():
        return gymnasium.make(env_id)
    return factory


def _is_environment(obj):
    """An environment instance (reset and step methods), as opposed to a class or a factory."""
    return not isinstance(obj, type) and callable(getattr(obj, "reset", None)) and callable(getattr(obj, "step", None))


def _time_limit(env, max_episode_steps):
    if max_episode_steps is not None:
        return int(max_episode_steps)
    spec = getattr(env, "spec", None)
    limit = getattr(spec, "max_episode_steps", None) if spec is not None else None
    if limit is None:
        limit = getattr(env, "max_episode_steps", None)
    if limit is None:
        raise ValueError("env: a Python environment needs a time limit: give max_episode_steps=..., or an env "
                         "with spec.max_episode_steps (Gymnasium's TimeLimit) or a max_episode_steps attribute")
    return int(limit)


def _task_spec(env, name, max_episode_steps):
    """The spaces and time limit of a Python environment, for the C++ trainer."""
    spec = _bpql._PythonTaskSpec()
    spec.name = name
    obs_space = getattr(env, "observation_space", None)
    act_space = getattr(env, "action_space", None)
    if obs_space is None or act_space is None:
        raise ValueError("env: a Python environment needs observation_space and action_space")
    obs_shape = tuple(getattr(obs_space, "shape", ()) or ())
    if len(obs_shape) == 0:
        raise ValueError("env.observation_space: expected a Box with a shape, got " + repr(obs_space))
    spec.observation_dim = int(_np.prod(obs_shape))
    if hasattr(act_space, "n") and not hasattr(act_space, "low"):
        spec.discrete = True
        spec.num_actions = int(act_space.n)
        if spec.num_actions < 2:
            raise ValueError(f"env.action_space: {spec.num_actions} actions; at least 2 are needed")
        if int(getattr(act_space, "start", 0)) != 0:
            raise ValueError("env.action_space: a Discrete space must start at 0")
        spec.action_dim = 1
        spec.action_shape = []
        spec.low, spec.high, spec.noop = [], [], [0.0]
    else:
        shape = tuple(getattr(act_space, "shape", ()) or ())
        if len(shape) == 0:
            raise ValueError("env.action_space: expected a Box (continuous) or a Discrete space, got " + repr(act_space))
        low = _np.broadcast_to(_np.asarray(act_space.low, dtype=float), shape).ravel()
        high = _np.broadcast_to(_np.asarray(act_space.high, dtype=float), shape).ravel()
        for i, (lo, hi) in enumerate(zip(low, high)):
            if not (_math.isfinite(lo) and _math.isfinite(hi) and lo < hi):
                raise ValueError(f"env.action_space: component {i} has bounds [{lo}, {hi}]; finite bounds low < high "
                                 "are needed (the agents squash actions into the box)")
        spec.action_shape = list(shape)
        spec.action_dim = int(low.size)
        spec.low, spec.high = low.tolist(), high.tolist()
        # The no-op of a delayed start: zero where the box allows it, else the nearest bound.
        spec.noop = _np.clip(0.0, low, high).tolist()
    spec.max_episode_steps = _time_limit(env, max_episode_steps)
    if spec.max_episode_steps < 1:
        raise ValueError(f"max_episode_steps: {spec.max_episode_steps} is not >= 1")
    return spec


def _python_task(env, max_episode_steps, name):
    """(registered name, factory, spec) for a Python environment, an environment class or a
    function that makes one; (name, None, None) for a built-in name."""
    env_id = _gymnasium_id(env)
    if env_id is not None:
        if name is not None and name != _GYMNASIUM_PREFIX + env_id:
            raise ValueError(f"name: a Gymnasium task is recorded as '{_GYMNASIUM_PREFIX}{env_id}', not '{name}'")
        env, name = _gymnasium_factory(env_id), _GYMNASIUM_PREFIX + env_id
    if isinstance(env, str):
        if _re.fullmatch(r".+-v\d+", env) and env not in _bpql._environment_names() and not _has_gymnasium():
            # Not Gymnasium's (it is not installed): the built-in task of that id, as bpql train --env.
            _warnings.warn(f"env: '{env}' is a Gymnasium id and Gymnasium is not installed: training the built-in "
                           f"task it names (pip install 'bpql[gymnasium]' for Gymnasium's own)", stacklevel=3)
        return env, None, None
    if _is_environment(env):
        template = env
        def factory():
            try:
                return _copy.deepcopy(template)
            except Exception as e:  # the trainer needs fresh copies: say how to give them
                raise TypeError(f"env: copy.deepcopy of {type(template).__name__} failed ({e}); pass a function "
                                f"that makes the environment instead, e.g. train(lambda: {type(template).__name__}(), "
                                "...)") from e
        probe = env
    elif callable(env):
        factory = env
        probe = env()
        if not _is_environment(probe):
            raise TypeError(f"env: {env!r} made {type(probe).__name__}, which has no reset and step methods")
    else:
        raise TypeError("env: expected a built-in environment's name, an object with Gymnasium's reset/step API, "
                        f"or a function that makes one; got {type(env).__name__}")
    if name is None:
        name = _PYTHON_PREFIX + type(probe).__name__
    elif not str(name).startswith(_PYTHON_PREFIX):
        name = _PYTHON_PREFIX + str(name)
    spec = _task_spec(probe, name, max_episode_steps)
    if probe is not env and callable(getattr(probe, "close", None)):
        probe.close()
    return name, factory, spec


class TrainResult:
    """What a training run returns: ``evals`` (array of rows step, mean, std, min, max: the
    evaluation curve, as eval.csv), ``final`` (the last row as a dict), ``updates``,
    ``seconds``, ``steps_per_second``, ``run_dir`` and, for a resumed run, ``repairs`` (what
    it found half done by a kill and repaired)."""

    def __init__(self, core, run_dir):
        self.evals = core["evals"]
        self.updates = core["updates"]
        self.seconds = core["seconds"]
        self.steps_per_second = core["steps_per_second"]
        self.repairs = core["repairs"]
        self.run_dir = run_dir
        last = self.evals[-1]
        self.final = {"step": int(last[0]), "mean": float(last[1]), "std": float(last[2]), "min": float(last[3]),
                      "max": float(last[4])}

    def __repr__(self):
        f = self.final
        return (f"TrainResult(final eval {f['mean']:.1f} +- {f['std']:.1f} at step {f['step']}, "
                f"{self.seconds:.1f} s, run_dir={self.run_dir!r})")


def train(env, algo="bpql", obs_delay=0, action_delay=0, steps=None, seed=0, out=None, *, max_episode_steps=None,
          name=None, quiet=True, **settings):
    """Trains an agent with the C++ trainer of ``bpql train`` and returns a ``TrainResult``.

    ``env``: a built-in environment's name (``environment_names()``), a Gymnasium id
    (``"Pendulum-v1"``, ``"HalfCheetah-v5"``: ``gymnasium.make(id)`` makes every copy; recorded
    as ``"python:gymnasium:" + id``, so that ``resume`` and ``load_agent`` need no ``env``), or a
    Python environment
    with Gymnasium's API (``reset(seed=...) -> (obs, info)``, ``step(action) -> (obs, reward,
    terminated, truncated, info)``, a Box observation space and a Box or Discrete action
    space): an instance (the trainer works on ``copy.deepcopy`` copies of it: one for training,
    one per evaluation; the instance itself is not touched), a class, or a function that makes
    one. A Python environment needs a time limit: ``max_episode_steps``, or
    ``env.spec.max_episode_steps`` (Gymnasium's TimeLimit), or an attribute
    ``max_episode_steps``. It is recorded in config.json as ``"python:" + name`` (default: its
    class's name).

    ``algo``: ``bpql``, ``augmented-sac``, ``normal-sac``, ``delayed-sac``, ``sac``, ``ad-sac`` or ``vdpo``
    (with ``aux_delay``, the critic's auxiliary delay n);
    ``obs_delay`` and ``action_delay``: the constant delays; ``steps``: agent steps (default
    100000; ``total_timesteps`` is the same setting, and giving both is refused); ``seed``;
    ``out``: the run folder (config.json, eval.csv, losses.csv, checkpoint/, resume/; None:
    no files). Every other option of ``bpql train`` is a keyword with ``_`` for ``-``:
    ``warmup``, ``update_after``, ``update_every``, ``eval_every``, ``eval_episodes``,
    ``log_every``, ``actuator_noise``, ``start_actions``, ``hidden`` (a list of sizes),
    ``model_hidden``, ``batch``, ``lr``, ``gamma``, ``polyak``, ``replay``, ``alpha``, ``aux_delay``,
    ``overwrite``, ``threads``, ``memory_limit`` (bytes), ``model`` (MuJoCo MJCF file); their
    defaults and ranges are those of ``bpql train --help``. ``quiet=False`` shows the progress
    line on stderr.

    Errors: ``ValueError`` for a setting out of range or a run folder that holds a run,
    ``MemoryError`` for a run whose memory estimate does not fit, ``TypeError`` for an
    unknown setting; an exception raised by the environment stops the run and is raised
    again as it was (Ctrl-C in a notebook stops a run on a Python environment at the next
    step); ``RuntimeError`` for a non-finite loss or return (the run folder keeps its last
    good checkpoint and resume point).
    """
    registered, factory, spec = _python_task(env, max_episode_steps, name)
    for reserved in ("env", "out", "resume"):
        if reserved in settings:
            raise TypeError(f"unknown setting '{reserved}' (give the environment as env and the run folder as out)")
    settings = dict(settings, algo=algo, obs_delay=obs_delay, action_delay=action_delay, seed=seed, quiet=quiet)
    if steps is not None:  # None: total_timesteps if given, else bpql train's default 100000
        settings["steps"] = steps
    run_dir = "" if out is None else _os.fspath(out)
    return TrainResult(_bpql._train(registered, factory, spec, run_dir, settings), run_dir or None)


def _stored_env_name(run_dir):
    """The environment's name in a run folder's config.json (None when it cannot be read:
    the core then reports why)."""
    try:
        with open(_os.path.join(_os.fspath(run_dir), "config.json"), encoding="utf-8") as f:
            name = _json.load(f).get("env")
        return name if isinstance(name, str) else None
    except (OSError, ValueError):
        return None


def _task_for_run(run_dir, env, max_episode_steps):
    """(factory, spec) registering `env` under the name a run folder recorded, or (None, None)."""
    stored = _stored_env_name(run_dir)
    gymnasium_name = _PYTHON_PREFIX + _GYMNASIUM_PREFIX
    if env is None and stored is not None and stored.startswith(gymnasium_name):
        env = stored[len(gymnasium_name):]  # made again by id
        if _gymnasium_id(env) is None:
            raise ValueError(f"{_os.fspath(run_dir)}: the run was trained on the Gymnasium task '{env}', which "
                             "gymnasium.make does not know here (is Gymnasium installed, the task's package imported?)")
    if env is None or (isinstance(env, str) and _gymnasium_id(env) is None):
        if stored is not None and stored.startswith(_PYTHON_PREFIX) and env is None:
            raise ValueError(f"{_os.fspath(run_dir)}: the run was trained on the Python environment '{stored}'; "
                             "pass it again as env=... (an instance, class or factory)")
        return None, None
    name = stored[len(_PYTHON_PREFIX):] if stored is not None and stored.startswith(_PYTHON_PREFIX) else None
    _, factory, spec = _python_task(env, max_episode_steps, name)
    return factory, spec


def resume(run_dir, env=None, steps=0, threads=1, quiet=True, memory_limit=0, *, max_episode_steps=None):
    """Continues the run in ``run_dir`` exactly, as ``bpql train --resume`` does, up to
    ``steps`` agent steps in total (0: its config.json's); its other settings come from its
    config.json. A run on a Python environment needs ``env`` again (the same environment:
    instance, class or factory). Returns a ``TrainResult``."""
    factory, spec = _task_for_run(run_dir, env, max_episode_steps)
    core = _bpql._resume(_os.fspath(run_dir), factory, spec, _args.integer(steps, "steps", low=0),
                         _args.integer(threads, "threads", low=1, high=2), not quiet,
                         _args.byte_count(memory_limit or None))
    return TrainResult(core, _os.fspath(run_dir))


class TrainedAgent:
    """The agent of a run folder's latest checkpoint (``load_agent``).

    ``act(augmented_state, deterministic=True, seed=None)`` returns the action for the
    augmented state s-bar = (y_{j-d}, c_{j-d}, ..., c_{j-1}) in the task's coordinates, exactly
    as ``bpql.make(...)`` reports it in ``info["augmented_state"]`` (the latest observation,
    then the d pending actions, oldest first; a discrete action as its index): an array of the
    task's action length (an int for a discrete task). Pending actions outside the bounds count
    as clipped to them. ``deterministic=False`` samples the policy (``seed`` restarts the
    sampler). ``evaluate(episodes=None)`` runs the training run's evaluation protocol and
    returns ``{"step", "mean", "std", "min", "max"}``; with the run's ``eval_episodes`` it
    reproduces the checkpoint's eval.csv row exactly. ``evaluation_seed(e)`` is the seed
    with which that protocol resets episode e. Attributes: ``config`` (config.json's
    settings), ``checkpoint_step``, ``algorithm``, ``delay``, ``observation_dim``,
    ``action_dim``, ``augmented_dim``, ``discrete``.
    """

    def __init__(self, core):
        self._core = core
        self.config = core.config()

    checkpoint_step = property(lambda self: self._core.checkpoint_step, doc="step of the checkpoint's evaluation")
    algorithm = property(lambda self: self._core.algorithm, doc="the agent's algorithm")
    delay = property(lambda self: self._core.delay, doc="total delay d")
    observation_dim = property(lambda self: self._core.observation_dim, doc="the task's observation length")
    action_dim = property(lambda self: self._core.action_dim, doc="the task's action length (1: discrete)")
    augmented_dim = property(lambda self: self._core.augmented_dim, doc="observation_dim + delay * action_dim")
    discrete = property(lambda self: self._core.discrete, doc="whether the task's actions are indices")

    def act(self, augmented_state, deterministic=True, seed=None):
        """The action for ``augmented_state`` (see the class documentation), or for each row of a
        batch ``(n, augmented_dim)``: an array ``(n, action_dim)`` (``(n,)`` indices for a
        discrete task), row i the action for row i (sampled ones in row order from the one
        sampler), in one C++ call."""
        state = _np.asarray(augmented_state, dtype=float)
        seed = None if seed is None else _args.integer(seed, "seed", low=0)
        if state.ndim == 2 and state.shape[0] == 0:
            raise ValueError("augmented_state: an empty batch")
        return self._core.act(state, bool(deterministic), 0 if seed is None else seed, seed is not None)

    def predict(self, observation, state=None, episode_start=None, deterministic=False):
        """Stable-Baselines3's call: ``(action, None)`` for an augmented state or a batch of
        them (``act``); ``state`` and ``episode_start`` are accepted and unused (the augmented
        state is the agent's whole memory). The observation of
        ``bpql.wrappers.ConstantDelay(env, d_o, d_a, augmented_observation=True)`` is what it
        takes."""
        return self.act(observation, deterministic=deterministic), None

    def evaluate(self, episodes=None):
        """The run's evaluation protocol over ``episodes`` (default: the run's eval_episodes)."""
        episodes = self.config["eval_episodes"] if episodes is None else _args.integer(episodes, "episodes", low=1,
                                                                                        high=2**31 - 1)
        return self._core.evaluate(episodes)

    def evaluation_seed(self, episode):
        """The seed with which the run's evaluations reset episode ``episode``."""
        return self._core.evaluation_seed(_args.integer(episode, "episode", low=0))

    def __repr__(self):
        return (f"bpql.TrainedAgent({self.algorithm}, env={self.config['env']!r}, delay={self.delay}, "
                f"checkpoint_step={self.checkpoint_step})")


def load_agent(run_dir, env=None, threads=1, *, max_episode_steps=None, checkpoint="latest"):
    """The agent saved in ``run_dir`` as a ``TrainedAgent``: by default the latest checkpoint
    (``checkpoint/``, the run's last evaluation); ``checkpoint="best"`` the best evaluation's
    (``checkpoints/best/``), or an evaluation's step whose checkpoint the run kept
    (``checkpoint_every``). A run on a Python environment needs ``env`` again (for its spaces,
    and for ``evaluate``). ``ValueError`` naming the file when the folder is incomplete or
    damaged, or the checkpoint is not there."""
    factory, spec = _task_for_run(run_dir, env, max_episode_steps)
    if isinstance(checkpoint, bool) or not isinstance(checkpoint, (int, str)):
        raise TypeError(f"checkpoint: expected 'latest', 'best' or a step, got {type(checkpoint).__name__}")
    return TrainedAgent(_bpql._Agent(_os.fspath(run_dir), factory, spec, _args.integer(threads, "threads", low=1, high=2),
                                     str(checkpoint)))
