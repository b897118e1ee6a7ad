"""docs/python.md's walkthrough runs as written: its Python blocks, in order, in one namespace
(as a notebook would), in a scratch folder; then what its comments claim is checked."""
import os
import re

import pytest

import bpql

DOC = os.path.join(os.path.dirname(__file__), "..", "..", "docs", "python.md")


def blocks():
    with open(DOC, encoding="utf-8") as f:
        return re.findall(r"```python\n(.*?)```", f.read(), flags=re.S)


def test_the_walkthrough_runs_and_says_what_it_shows(tmp_path, monkeypatch):
    if not getattr(bpql._bpql, "has_deep", False):
        pytest.skip("built without the deep side")
    try:
        import matplotlib  # noqa: F401
        have_matplotlib = True
    except ImportError:
        have_matplotlib = False
    monkeypatch.chdir(tmp_path)
    monkeypatch.setenv("MPLBACKEND", "Agg")
    ns = {}
    code = blocks()
    assert len(code) >= 6
    for block in code:
        if "matplotlib" in block and not have_matplotlib:
            continue
        exec(compile(block, DOC, "exec"), ns)  # noqa: S102 - the project's own documentation
    # The contraction claim: stationary weights contract, uniform ones do not, for this policy.
    gamma = ns["mdp"].gamma
    assert bpql.verify(ns["mdp"], 2, policy=ns["policy"]).contraction["modulus"] <= gamma + 1e-12
    assert bpql.verify(ns["mdp"], 2, policy=ns["policy"], weights="uniform").contraction["modulus"] > gamma
    # The learned critic is nearer the sampled fixed point than the projected one.
    doc = ns["learned"].document
    assert doc["distance_to_sampled"]["w"] < doc["distance_to_projected"]["w"]
    if have_matplotlib:
        assert (tmp_path / "beta_q_learned_vs_exact.png").stat().st_size > 1000
    # The loaded agent's evaluation is the run's last one, exactly.
    point = ns["agent"].evaluate()
    assert point == ns["run"].final
    assert ns["run"].final["step"] == 6000
    assert ns["space"].index(1, (0, 1)) == 5
    # The loaded agent keeps its Python task registered while it lives; the namespace holds
    # it in reference cycles (functions whose globals are the namespace).
    ns.clear()
    import gc
    gc.collect()
    assert "python:Pendulum" not in bpql.environment_names()
