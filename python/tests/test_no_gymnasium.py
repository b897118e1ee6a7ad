"""Without Gymnasium (the debian venv of scripts/python_envs.sh): everything that does not need
it works as before; bpql.wrappers says what to install (issue 31)."""
import numpy as np
import pytest

import bpql
from conftest import has_gymnasium

pytestmark = pytest.mark.skipif(has_gymnasium(), reason="Gymnasium is installed here (test_wrappers.py runs)")


def test_the_wrappers_ask_for_gymnasium():
    with pytest.raises(ImportError, match=r"bpql.wrappers needs Gymnasium: pip install 'bpql\[gymnasium\]'"):
        import bpql.wrappers  # noqa: F401


@pytest.mark.skipif(not getattr(bpql._bpql, "has_deep", False), reason="built without the deep side")
def test_the_built_in_tasks_keep_their_own_spaces_and_api():
    env = bpql.make("pendulum", obs_delay=2)
    assert isinstance(env.action_space, bpql.Box) and not isinstance(env, type)
    observation, info = env.reset(seed=3)
    again, _ = bpql.make("pendulum", obs_delay=2).reset(seed=3)
    np.testing.assert_array_equal(observation, again)
    out = env.step(np.zeros(1))
    assert len(out) == 5 and out[4]["augmented_state"].shape == (3 + 2,)

@pytest.mark.skipif(not getattr(bpql._bpql, "has_deep", False), reason="built without the deep side")
def test_a_gymnasium_id_trains_the_built_in_task_it_names_as_before_with_a_warning(tmp_path):
    settings = dict(warmup=50, update_after=50, update_every=50, eval_every=100, eval_episodes=1, log_every=50,
                    hidden=[8, 8])
    with pytest.warns(UserWarning, match="'Pendulum-v1' is a Gymnasium id and Gymnasium is not installed"):
        run = bpql.train("Pendulum-v1", steps=100, out=tmp_path / "run", **settings)
    import json
    assert json.loads((tmp_path / "run" / "config.json").read_text())["env"] == "pendulum"
    assert run.final["step"] == 100


@pytest.mark.skipif(not getattr(bpql._bpql, "has_deep", False), reason="built without the deep side")
def test_the_command_line_hands_a_gymnasium_run_to_python_which_says_gymnasium_is_missing(cli, tmp_path):
    # A run folder recorded on a Gymnasium task (its config.json's env), evaluated where
    # Gymnasium is not installed: the hand-off's interpreter refuses in the command's one line.
    import json
    import subprocess
    settings = dict(warmup=50, update_after=50, update_every=50, eval_every=100, eval_episodes=1, log_every=50,
                    hidden=[8, 8])
    bpql.train("pendulum", steps=100, out=tmp_path / "run", **settings)
    config = json.loads((tmp_path / "run" / "config.json").read_text())
    config["env"] = "python:gymnasium:Pendulum-v1"
    (tmp_path / "run" / "config.json").write_text(json.dumps(config))
    for words in (["eval", str(tmp_path / "run")], ["train", "--resume", str(tmp_path / "run")]):
        done = subprocess.run([cli] + words, capture_output=True, text=True)
        assert done.returncode == 2, done.stderr
        assert done.stderr.startswith(f"bpql {words[0]}: ") and "the Gymnasium task 'Pendulum-v1', which " \
            "gymnasium.make does not know here (is Gymnasium installed" in done.stderr, done.stderr
        assert done.stderr.count("\n") == 1, done.stderr
    assert not list((tmp_path / "run").glob("eval-*.json")), "nothing written"
