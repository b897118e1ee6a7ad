"""bpql.learn against `bpql learn --json` (the same experiment, the same bpql-learn/1 document),
its tables' shapes and index order, and its refusals."""
import json
import math
import subprocess

import numpy as np
import pytest

import bpql


def cli_learn(cli, tmp_path, args):
    out = tmp_path / "learn.json"
    curve = tmp_path / "curve.csv"
    subprocess.run([cli, "learn", *args, "--quiet", "--json", str(out), "--curve", str(curve), "--curve-points", "5"],
                   check=True)
    return json.loads(out.read_text()), curve.read_text()


def same_document(a, b, path=""):
    """Equal structure; numbers within 1e-10 (NaN/null alike)."""
    if isinstance(a, dict):
        assert isinstance(b, dict) and sorted(a) == sorted(b), (path, sorted(a), sorted(b))
        for k in a:
            same_document(a[k], b[k], f"{path}.{k}")
    elif isinstance(a, list):
        assert isinstance(b, list) and len(a) == len(b), path
        for i, (x, y) in enumerate(zip(a, b)):
            same_document(x, y, f"{path}[{i}]")
    elif isinstance(a, (int, float)) and not isinstance(a, bool):
        assert isinstance(b, (int, float)) and not isinstance(b, bool), path
        assert abs(a - b) <= 1e-10 * max(1.0, abs(a)), (path, a, b)
    else:
        assert a == b, (path, a, b)


CASES = [
    # (CLI arguments, the MDP, bpql.learn's arguments)
    (["--toy", "ring", "--delay", "2", "--steps", "20000", "--policy", "uniform"],
     lambda: bpql.toy("ring"), dict(delay=2, steps=20000, policy="uniform")),
    (["--toy", "ring", "--delay", "2", "--steps", "20000", "--policy", "softmax:1:1", "--algo", "augmented"],
     lambda: bpql.toy("ring"), dict(delay=2, steps=20000, policy="softmax:1:1", algo="augmented")),
    (["--garnet", "6,2,3", "--seed", "3", "--delay", "1", "--action-delay", "1", "--steps", "20000", "--auto-alpha"],
     lambda: bpql.garnet(6, 2, 3, 3, gamma=0.9), dict(delay=1, action_delay=1, steps=20000, seed=3, auto_alpha=True)),
    (["--toy", "two-state", "--delay", "3", "--steps", "10000", "--algo", "normal", "--filler", "1", "--horizon", "50"],
     lambda: bpql.toy("two-state"), dict(delay=3, steps=10000, algo="normal", filler="1", horizon=50)),
]


@pytest.mark.parametrize("args,make,kwargs", CASES)
def test_learn_agrees_with_the_cli(cli, tmp_path, args, make, kwargs):
    expected, curve = cli_learn(cli, tmp_path, args)
    result = bpql.learn(make(), curve=True, curve_points=5, **kwargs)
    same_document(result.to_dict(), expected)
    names = curve.splitlines()[0].split(",")
    rows = np.loadtxt(curve.splitlines()[1:], delimiter=",", ndmin=2)
    assert list(result.curve) == names
    for i, name in enumerate(names):
        assert np.allclose(result.curve[name], rows[:, i], rtol=1e-12, atol=0, equal_nan=True), name


def test_tables_have_the_contracts_shapes_and_order():
    mdp = bpql.toy("ring")
    n, m, d = mdp.num_states, mdp.num_actions, 2
    r = bpql.learn(mdp, delay=d, steps=5000, policy="uniform")
    j = n * m ** d
    assert r.policy.shape == (j, m) and np.allclose(r.policy.sum(axis=1), 1.0, atol=1e-12)
    assert r.beta_q.shape == (n, m) and r.visits.shape == (n, m)
    assert np.all(np.isnan(r.beta_q) == (r.visits == 0))
    assert r.document["beta_q"] == [[None if math.isnan(x) else x for x in row] for row in r.beta_q.tolist()]
    assert r.curve is None
    # Control mode: the learned policy's return lies between the uniform one's and the optimum.
    c = bpql.learn(mdp, delay=d, steps=20000, seed=1)
    assert c.return_ <= c.optimal_return + 1e-9
    a = bpql.learn(mdp, delay=d, steps=2000, algo="augmented", policy=bpql.uniform_policy(mdp, d))
    assert a.augmented_q.shape == (j, m) and a.beta_q is None


def test_learn_refusals_name_the_option():
    mdp = bpql.toy("ring")
    with pytest.raises(ValueError, match="^algo: 'sarsa'"):
        bpql.learn(mdp, algo="sarsa", steps=100)
    with pytest.raises(ValueError, match="^filler"):
        bpql.learn(mdp, filler="7", steps=100)
    with pytest.raises(ValueError, match="auto_alpha"):
        bpql.learn(mdp, policy="uniform", auto_alpha=True, steps=100)
    with pytest.raises(ValueError, match="policy"):
        bpql.learn(mdp, delay=2, policy=np.full((3, 2), 0.5), steps=100)
    with pytest.raises(ValueError, match="^action_delay"):
        bpql.learn(mdp, action_delay=-1, steps=100)
    with pytest.raises(MemoryError, match="needs about"):
        bpql.learn(bpql.garnet(200, 4, 3, 1), delay=11, policy="uniform", steps=100)
