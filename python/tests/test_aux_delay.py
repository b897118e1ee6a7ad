"""The auxiliary delay from Python (issue 16): bpql.verify(..., aux_delay=n) against
`bpql verify --aux-delay n --json`, bpql.learn(algo="ad-ql", aux_delay=n) against
`bpql learn --algo ad-ql --aux-delay n --json`, and the two ends of the family: n = 0 is the
belief projection (the beta values and beta Q), n = d the augmented state itself (V-bar, Q-bar)."""
import json
import subprocess

import numpy as np
import pytest

import bpql
from conftest import tolerance
from test_exact import _compare
from test_learning import same_document


def _cli_json(cli, tmp_path, command, *args):
    out = tmp_path / f"{command}.json"
    subprocess.run([cli, command, *args, "--quiet", "--json", str(out)], check=True)
    return json.loads(out.read_text())


@pytest.mark.parametrize("n,m,b,seed,delay,aux,policy", [
    (4, 2, 2, 1, 2, 0, "softmax:1:1"),
    (4, 2, 2, 1, 2, 1, "softmax:1:1"),
    (4, 2, 2, 1, 2, 2, "softmax:1:1"),
    (5, 3, 3, 2, 1, 1, "uniform"),
    (3, 2, 3, 4, 3, 2, "softmax:2:0.5"),
])
def test_verify_aux_delay_agrees_with_the_cli(cli, tmp_path, n, m, b, seed, delay, aux, policy):
    expected = _cli_json(cli, tmp_path, "verify", "--garnet", f"{n},{m},{b}", "--seed", str(seed), "--discount",
                         "0.9", "--delay", str(delay), "--policy", policy, "--aux-delay", str(aux))
    result = bpql.verify(bpql.garnet(n, m, b, seed, gamma=0.9), delay, policy=policy, aux_delay=aux)
    document = result.to_dict()
    assert "aux_delay" in document
    _compare(expected, document, "verify", tolerance(1e-10))
    # The arrays are the document's numbers.
    a = result.aux
    assert a["aux_delay"] == aux and a["augmented_states"] == n * m ** aux
    assert a["values"].shape == (n * m ** aux,) and a["q_projected"].shape == (n * m ** aux, m)
    np.testing.assert_allclose(a["values"], document["aux_delay"]["values"], rtol=0, atol=0)
    # write_json writes what the CLI writes.
    path = tmp_path / "python.json"
    result.write_json(path)
    _compare(expected, json.loads(path.read_text()), "write_json", tolerance(1e-10))
    assert f"Auxiliary delay n = {aux}: critic on (s_(t-n), a_(t-n..t-1)), j_n = {n * m ** aux} states" in result.report()


@pytest.mark.parametrize("delay,policy,alpha", [(2, "softmax:1:1", 0.0), (3, "softmax:4:0.7", 0.2), (1, "uniform", 0.0)])
def test_aux_delay_zero_is_the_beta_values_and_d_the_augmented_values(delay, policy, alpha):
    mdp = bpql.garnet(5, 2, 3, 7, gamma=0.9)
    tol = tolerance(1e-9)
    zero = bpql.verify(mdp, delay, policy=policy, alpha=alpha, aux_delay=0)
    np.testing.assert_allclose(zero.aux["values"], zero.beta_values, rtol=tol, atol=tol)
    np.testing.assert_allclose(zero.aux["q_projected"], zero.beta_q_projected, rtol=tol, atol=tol)
    defined = ~np.isnan(zero.beta_q_sampled)
    np.testing.assert_allclose(zero.aux["q_sampled"][defined], zero.beta_q_sampled[defined], rtol=tol, atol=tol)
    full = bpql.verify(mdp, delay, policy=policy, alpha=alpha, aux_delay=delay)
    np.testing.assert_allclose(full.aux["values"], full.augmented_values, rtol=tol, atol=tol)
    np.testing.assert_allclose(full.aux["q_projected"], full.augmented_q, rtol=tol, atol=tol)
    # Nothing about the verify result itself changes with aux_delay.
    plain = bpql.verify(mdp, delay, policy=policy, alpha=alpha)
    assert plain.aux is None and "aux_delay" not in plain.to_dict()
    np.testing.assert_array_equal(plain.beta_values, zero.beta_values)


def test_aux_delay_refusals_are_the_clis():
    mdp = bpql.toy("two-state")
    for bad in (-1, 3):
        with pytest.raises(ValueError, match="aux_delay"):
            bpql.verify(mdp, 2, aux_delay=bad)
    with pytest.raises(ValueError, match="aux_delay"):
        bpql.verify(mdp, 2, aux_delay=1.5)
    with pytest.raises(ValueError, match="^aux_delay: needs the explicit engine") as refused:  # the keyword's name
        bpql.verify(mdp, 2, aux_delay=1, engine="matrix-free")
    assert "--" not in str(refused.value)


@pytest.mark.parametrize("aux,policy", [(1, "uniform"), (0, "softmax:1:1"), (2, None)])
def test_learn_ad_ql_agrees_with_the_cli(cli, tmp_path, aux, policy):
    args = ["--toy", "ring", "--delay", "2", "--steps", "20000", "--algo", "ad-ql", "--aux-delay", str(aux)]
    kwargs = dict(delay=2, steps=20000, algo="ad-ql", aux_delay=aux)
    if policy is not None:
        args += ["--policy", policy]
        kwargs["policy"] = policy
    expected = _cli_json(cli, tmp_path, "learn", *args)
    result = bpql.learn(bpql.toy("ring"), **kwargs)
    same_document(result.to_dict(), expected)
    n, m = 6, 2
    assert result.aux_q.shape == (n * m ** aux, m) and result.aux_visits.shape == result.aux_q.shape
    assert np.all(np.isnan(result.aux_q) == (result.aux_visits == 0))
    if policy is not None:
        # Evaluation mode: the exact sampled n-critic is the one bpql verify --aux-delay gives at
        # learn's temperature.
        exact = bpql.verify(bpql.toy("ring"), 2, policy=policy, alpha=0.05, aux_delay=aux)
        both = ~np.isnan(exact.aux["q_sampled"])
        np.testing.assert_allclose(result.aux_sampled_q[both], exact.aux["q_sampled"][both], rtol=1e-9, atol=1e-9)
    else:
        assert result.aux_sampled_q is None
    with pytest.raises(ValueError, match="aux"):
        bpql.learn(bpql.toy("ring"), delay=2, steps=100, algo="ad-ql", aux_delay=3)
