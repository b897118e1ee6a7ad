"""The built-in tasks registered with Gymnasium, where it is installed: ``import bpql`` makes
``gymnasium.make("bpql/HalfCheetah-v0", obs_delay=9)`` and the rest work (``registered_ids``)."""

from . import _bpql

# Gymnasium's spelling of the tasks' names (the MuJoCo tasks' are Gymnasium's already).
_GYMNASIUM_NAMES = {"pendulum": "Pendulum", "mountaincar": "MountainCarContinuous", "cartpole": "CartPole"}


def registered_ids():
    """{Gymnasium id: built-in task name}: ``bpql/Pendulum-v0``, ``bpql/HalfCheetah-v0``, ..."""
    names = _bpql._environment_names() if getattr(_bpql, "has_deep", False) else []
    return {f"bpql/{_GYMNASIUM_NAMES.get(name, name)}-v0": name for name in names}


def _make_registered(name, obs_delay=0, action_delay=0, actuator_noise=0.0, model=None, render_mode=None):
    from ._envs import make
    if render_mode is not None:
        raise ValueError(f"render_mode: the built-in tasks do not render ('{render_mode}')")
    return make(name, obs_delay, action_delay, actuator_noise, model)


def register():
    """Registers ``registered_ids()`` with Gymnasium (once; nothing where it is not installed)."""
    try:
        import gymnasium
    except ImportError:
        return
    for env_id, name in registered_ids().items():
        if env_id not in gymnasium.registry:
            # No max_episode_steps: each task ends its episodes at its own time limit
            # (DelayedEnv.max_episode_steps), d steps later for the agent.
            gymnasium.register(id=env_id, entry_point="bpql._gym:_make_registered", kwargs={"name": name})
