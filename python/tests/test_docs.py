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
    # The auxiliary-delay family's two ends, to the precision the page states (below 1e-12).
    assert abs(ns["zero"].aux["values"] - ns["zero"].beta_values).max() < 1e-12
    assert abs(ns["full"].aux["values"] - ns["full"].augmented_values).max() < 1e-12
    assert ns["ad"].aux_q.shape == (10, 2)
    # The loaded agent keeps its Python task registered while it lives; the namespace holds
    # it in reference cycles (functions whose globals are the namespace).
    ns.clear()
    import gc
    gc.collect()
    assert "python:Pendulum" not in bpql.environment_names()


_COMMANDS = ("verify", "learn", "sweep", "train", "eval", "plot", "--help", "-h", "--version")


def _documented_commands():
    """Every `bpql COMMAND ...` line of the README's and docs/'s shell blocks: (page, line)."""
    import glob
    import shlex
    root = os.path.join(os.path.dirname(__file__), "..", "..")
    pages = [os.path.join(root, "README.md")] + sorted(glob.glob(os.path.join(root, "docs", "*.md")))
    found = []
    for page in pages:
        with open(page, encoding="utf-8") as f:
            for block in re.findall(r"```(?:sh|bash|shell)\n(.*?)```", f.read(), flags=re.S):
                for line in block.replace("\\\n", " ").splitlines():
                    line = line.split(" # ")[0].split("  #")[0].strip()
                    if line.startswith("#"):
                        continue
                    try:
                        words = shlex.split(line)
                    except ValueError:
                        continue
                    # The command may follow environment settings, mpirun/mpiexec and its options,
                    # or /usr/bin/time; it is the word that is the bpql executable.
                    at = next((i for i, w in enumerate(words) if w in ("bpql", "build/bpql", "./build/bpql")
                               or w.endswith("/bin/bpql")), None)
                    if at is None or at + 1 >= len(words) or words[at + 1] not in _COMMANDS:
                        continue
                    # A template of a record ("--delay D", "--aux-delay N", "..."): one value
                    # for each letter, and the ellipsis dropped.
                    args = ["2" if re.fullmatch(r"[A-Z]", w) else w for w in words[at + 1:] if w != "..."]
                    found.append((os.path.relpath(page, root), args))
    return found


def test_every_documented_command_line_parses(cli):
    """Issue 29: every bpql command shown in the README and docs/ parses as written, its
    options and values (with --help appended, so that nothing runs): an option renamed or
    removed in the code fails here instead of in a reader's terminal."""
    import subprocess
    commands = _documented_commands()
    assert len(commands) >= 30, len(commands)  # the README alone shows 16
    failures = []
    for page, args in commands:
        if args[0] in ("--help", "-h", "--version") or args[-1] == "--help":
            run = [cli] + args
        else:
            run = [cli] + args + ["--help"]
        done = subprocess.run(run, capture_output=True, text=True, timeout=60)
        if done.returncode != 0:
            failures.append(f"{page}: bpql {' '.join(args)}: {done.stderr.strip()}")
    assert not failures, "\n".join(failures)
