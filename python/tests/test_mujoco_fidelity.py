"""The built-in MuJoCo tasks against Gymnasium's (issue 31, item 4): each C++ task loads Gymnasium's
own model file from the installed package (model=...), is put in the state of Gymnasium's
environment, takes the same action, and must give Gymnasium's observation, reward and
termination, step after step over random states and actions. The state is copied before every
step, so that the comparison is of one transition each (chaos would amplify the difference of
two MuJoCo versions, Debian's C library and the Python package's, into anything over a long
rollout). Tolerances are stated per quantity below and scale with BPQL_TEST_TOLERANCE_SCALE."""
import os

import numpy as np
import pytest

from conftest import tolerance

gym = pytest.importorskip("gymnasium", reason="Gymnasium is not installed here")
pytest.importorskip("mujoco", reason="Gymnasium's MuJoCo tasks are not installed here (the mujoco extra)")

import bpql  # noqa: E402  (after the skips)

pytestmark = pytest.mark.skipif(not getattr(bpql._bpql, "has_deep", False), reason="built without the deep side")

# The built-in task, the Gymnasium version it follows (docs/mujoco.md), and Gymnasium's model.
TASKS = [
    ("InvertedPendulum", "InvertedPendulum-v4", "inverted_pendulum.xml"),
    ("HalfCheetah", "HalfCheetah-v4", "half_cheetah.xml"),
    ("HalfCheetah", "HalfCheetah-v5", "half_cheetah.xml"),
    ("Hopper", "Hopper-v4", "hopper.xml"),
    ("Walker2d", "Walker2d-v4", "walker2d.xml"),
    ("Swimmer", "Swimmer-v4", "swimmer.xml"),
    ("Swimmer", "Swimmer-v5", "swimmer.xml"),
    ("Reacher", "Reacher-v4", "reacher.xml"),
]

# One transition's agreement: observations and rewards within 1e-6 absolute plus 1e-6 of their
# size (measured: at most 6.6e-8, Walker2d's; 1e-12 or less for the others), the termination
# flag exactly. Hopper's steps with a ground contact are the exception: there MuJoCo 2.2.2
# (Debian's) and the Python package's MuJoCo give transitions up to 0.18 apart in the
# observation (the velocities) and 0.014 in the reward (measured over 300 steps: its foot,
# friction 2.0, on the floor; Walker2d's feet, friction 0.9, agree to 6.6e-8), so there the
# bounds are 0.25 and 0.02 (docs/mujoco.md); in flight Hopper agrees to 1e-15.
OBS_TOL = 1e-6
CONTACT_TOL = {"Hopper-v4": (0.25, 0.02)}
STEPS = 150


def _assets():
    import gymnasium.envs.mujoco as mujoco_envs
    return os.path.join(os.path.dirname(mujoco_envs.__file__), "assets")


@pytest.mark.parametrize("name, env_id, asset", TASKS)
def test_one_transition_at_a_time_the_built_in_task_is_gymnasiums(name, env_id, asset):
    import warnings
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # v4's deprecation notice
        theirs = gym.make(env_id).unwrapped
    ours = bpql.make(name, model=os.path.join(_assets(), asset))
    assert ours.observation_space.shape == theirs.observation_space.shape, env_id
    np.testing.assert_array_equal(ours.action_space.low, theirs.action_space.low)
    np.testing.assert_array_equal(ours.action_space.high, theirs.action_space.high)
    rng = np.random.default_rng(7)
    theirs.reset(seed=11)
    ours.reset(seed=0)
    worst_obs = worst_reward = 0.0
    terminations = contacts = 0
    for step in range(STEPS):
        # Both in the same state (set_state on their side too: it refreshes the positions that
        # Reacher's reward reads before the step, as ours does).
        qpos, qvel = theirs.data.qpos.copy(), theirs.data.qvel.copy()
        theirs.set_state(qpos, qvel)
        mine = ours._task.set_mujoco_state(qpos, qvel)
        np.testing.assert_allclose(mine, theirs._get_obs(), rtol=tolerance(OBS_TOL), atol=tolerance(OBS_TOL),
                                   err_msg=f"{env_id}: observation of the same state, step {step}")
        action = rng.uniform(theirs.action_space.low, theirs.action_space.high)
        contact = theirs.data.ncon > 0
        observation, reward, terminated, _, _ = theirs.step(action)
        mine, my_reward, my_terminated, my_truncated = ours._task.step(action)
        contact = contact or theirs.data.ncon > 0
        obs_tol, reward_tol = CONTACT_TOL[env_id] if contact and env_id in CONTACT_TOL else (OBS_TOL, OBS_TOL)
        np.testing.assert_allclose(mine, observation, rtol=tolerance(obs_tol), atol=tolerance(obs_tol),
                                   err_msg=f"{env_id}: observation after step {step}")
        assert my_reward == pytest.approx(reward, rel=tolerance(reward_tol), abs=tolerance(reward_tol)), (env_id, step)
        assert my_terminated == terminated, (env_id, step)
        worst_obs = max(worst_obs, float(np.max(np.abs(mine - observation))))
        worst_reward = max(worst_reward, abs(my_reward - reward))
        terminations += bool(terminated)
        contacts += bool(contact)
        if terminated or my_truncated:
            theirs.reset(seed=100 + step)
            ours.reset(seed=step)
    assert terminations + contacts > 0 or env_id.startswith(("Swimmer", "Reacher")), "the rollout tested no event"
    print(f"{env_id}: largest differences: observation {worst_obs:.3g}, reward {worst_reward:.3g}; "
          f"{terminations} terminations, {contacts} steps in contact, of {STEPS}")


@pytest.mark.parametrize("name, asset", sorted({(name, asset) for name, _, asset in TASKS}))
def test_the_built_in_model_is_gymnasiums_model_file(name, asset):
    # The same C++ task (one MuJoCo) on the embedded model and on Gymnasium's file: the same
    # rollouts from the same seeds and actions (measured: at most 2.2e-13 apart in 20 steps).
    embedded, from_file = bpql.make(name), bpql.make(name, model=os.path.join(_assets(), asset))
    for episode in range(3):
        a, _ = embedded.reset(seed=episode)
        b, _ = from_file.reset(seed=episode)
        np.testing.assert_array_equal(a, b)
        rng = np.random.default_rng(episode)
        for _ in range(20):
            action = rng.uniform(embedded.action_space.low, embedded.action_space.high)
            x, y = embedded.step(action), from_file.step(action)
            np.testing.assert_allclose(x[0], y[0], rtol=tolerance(1e-9), atol=tolerance(1e-9))
            assert x[1] == pytest.approx(y[1], rel=tolerance(1e-9), abs=tolerance(1e-9)) and x[2:4] == y[2:4]
            if x[2] or x[3]:
                break
