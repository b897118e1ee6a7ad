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


def test_bpql_eval_on_a_gymnasium_run_is_handed_to_python_and_writes_what_load_agent_gives(cli, pendulum_run):
    import json
    import subprocess
    run, out = pendulum_run
    done = subprocess.run([cli, "eval", str(out), "--episodes", "3"], capture_output=True, text=True)
    assert done.returncode == 0, done.stderr
    step = run.final["step"]
    doc = json.loads((out / f"eval-{step}.json").read_text())
    assert doc["format"] == "bpql-eval/1" and doc["env"] == "python:gymnasium:Pendulum-v1" and doc["episodes"] == 3
    expected = bpql.load_agent(out).evaluate(3)
    for key in ("mean", "std", "min", "max"):
        assert doc[key] == pytest.approx(expected[key], rel=1e-12, abs=1e-12), key
    assert done.stdout == (f"bpql python:gymnasium:Pendulum-v1 d=3, checkpoint at step {step}: return "
                           f"{doc['mean']:.2f} +- {doc['std']:.2f} over 3 episodes (min {doc['min']:.2f}, max "
                           f"{doc['max']:.2f}); wrote {out / f'eval-{step}.json'}\n")
    # The run's own protocol by default: the checkpoint's eval.csv row.
    quiet = subprocess.run([cli, "eval", str(out), "--quiet", "--checkpoint", str(step)], capture_output=True, text=True)
    assert quiet.returncode == 0 and quiet.stdout == "", quiet.stderr
    assert json.loads((out / f"eval-{step}.json").read_text())["mean"] == pytest.approx(run.final["mean"], rel=1e-9)


def test_bpql_eval_on_a_gymnasium_run_refuses_in_one_line_as_the_command_does(cli, pendulum_run, tmp_path):
    import os
    import subprocess
    _, out = pendulum_run
    wrong = subprocess.run([cli, "eval", str(out), "--checkpoint", "7"], capture_output=True, text=True)
    assert wrong.returncode == 2 and wrong.stderr.startswith("bpql eval: ") and "checkpoint 7: " in wrong.stderr \
        and "keeps the checkpoints of steps" in wrong.stderr and wrong.stderr.count("\n") == 1, wrong.stderr
    # No interpreter where BPQL_PYTHON points: one line naming it, status 1, nothing written.
    env = dict(os.environ, BPQL_PYTHON=str(tmp_path / "no-python"))
    missing = subprocess.run([cli, "eval", str(out)], capture_output=True, text=True, env=env)
    assert missing.returncode == 1 and "no-python could not be started" in missing.stderr \
        and missing.stderr.count("\n") == 1, missing.stderr
    # The task's id as recorded but unknown to gymnasium here: the one line of load_agent.
    import shutil
    copy = tmp_path / "copy"
    shutil.copytree(out, copy)
    config = (copy / "config.json").read_text().replace("python:gymnasium:Pendulum-v1", "python:gymnasium:NoSuchTask-v9")
    (copy / "config.json").write_text(config)
    unknown = subprocess.run([cli, "eval", str(copy)], capture_output=True, text=True)
    assert unknown.returncode == 2 and "the Gymnasium task 'NoSuchTask-v9', which gymnasium.make does not know" \
        in unknown.stderr and unknown.stderr.count("\n") == 1, unknown.stderr


def test_bpql_train_resume_on_a_gymnasium_run_continues_it_as_bpql_resume_does(cli, tmp_path):
    import shutil
    import subprocess
    out = tmp_path / "run"
    settings = dict(warmup=100, update_after=100, update_every=50, eval_every=300, eval_episodes=1, log_every=100,
                    hidden=[16, 16], seed=4)
    bpql.train("CartPole-v1", obs_delay=1, steps=300, out=out, **settings)
    copy = tmp_path / "copy"
    shutil.copytree(out, copy)
    done = subprocess.run([cli, "train", "--resume", str(out), "--steps", "600", "--quiet"], capture_output=True,
                          text=True)
    assert done.returncode == 0, done.stderr
    assert done.stdout.startswith(f"resumed {out}: final eval ") and "at step 600;" in done.stdout, done.stdout
    bpql.resume(copy, steps=600)
    def without_times(path):  # the wall-clock columns differ between any two runs
        rows = [line.split(",") for line in path.read_text().splitlines()]
        keep = [i for i, name in enumerate(rows[0]) if name not in ("wall_time_s", "steps_per_second")]
        return [[row[i] for i in keep] for row in rows]
    assert (out / "eval.csv").read_bytes() == (copy / "eval.csv").read_bytes()
    for name in ("episodes.csv", "losses.csv"):
        assert without_times(out / name) == without_times(copy / name), name
    # A resumed run keeps its settings: the refusal names the option, before anything runs.
    refused = subprocess.run([cli, "train", "--resume", str(out), "--lr", "0.1"], capture_output=True, text=True)
    assert refused.returncode == 2 and refused.stderr.startswith("bpql train: --lr: ") \
        and "Gymnasium task 'CartPole-v1'" in refused.stderr and refused.stderr.count("\n") == 1, refused.stderr


def test_a_ctrl_c_in_a_handed_over_resume_says_how_to_go_on_and_leaves_it_resumable(cli, tmp_path):
    import signal
    import subprocess
    import time
    out = tmp_path / "run"
    settings = dict(warmup=100, update_after=100, update_every=1, eval_every=300, eval_episodes=1, log_every=100,
                    hidden=[16, 16], seed=5)
    bpql.train("CartPole-v1", obs_delay=1, steps=300, out=out, **settings)
    process = subprocess.Popen([cli, "train", "--resume", str(out), "--steps", str(10**7)], stdout=subprocess.PIPE,
                               stderr=subprocess.PIPE, text=True)
    deadline = time.monotonic() + 60
    while time.monotonic() < deadline and len((out / "eval.csv").read_text().splitlines()) < 3:
        time.sleep(0.1)  # until the resumed run has written an evaluation of its own
    process.send_signal(signal.SIGINT)
    _, stderr = process.communicate(timeout=60)
    assert process.returncode == 130, stderr
    assert stderr.strip().splitlines()[-1] == f"bpql train: interrupted; `bpql train --resume {out}` continues the " \
        "run exactly", stderr
    evals = (out / "eval.csv").read_text().splitlines()
    steps = int(evals[-1].split(",")[0]) + 300
    done = subprocess.run([cli, "train", "--resume", str(out), "--steps", str(steps), "--quiet"], capture_output=True,
                          text=True)
    assert done.returncode == 0 and f"at step {steps};" in done.stdout, done.stderr
