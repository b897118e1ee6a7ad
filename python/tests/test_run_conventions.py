"""The run conventions of the field (issue 32), as a user of pandas, TensorBoard or rliable meets
them: an experiment's summaries are tidy tables of numbers."""
import csv
import math
import subprocess

import pytest

import bpql

pytestmark = pytest.mark.skipif(not getattr(bpql._bpql, "has_deep", False), reason="built without the deep side")

TINY = ["--env", "pendulum", "--obs-delay", "1", "--steps", "600", "--warmup", "100", "--update-after", "100",
        "--update-every", "50", "--eval-every", "200", "--eval-episodes", "2", "--log-every", "100", "--hidden", "16,16",
        "--batch", "32", "--replay", "2000", "--quiet"]


@pytest.fixture(scope="module")
def experiment(cli, tmp_path_factory):
    out = tmp_path_factory.mktemp("conventions") / "exp"
    done = subprocess.run([cli, "train", *TINY, "--seeds", "3,4", "--out", str(out)], capture_output=True, text=True)
    assert done.returncode == 0, done.stderr
    return out


def _table(path):
    with open(path, newline="") as f:
        return list(csv.DictReader(f))


def test_summary_csv_is_a_row_per_seed_of_numbers_and_the_statistics_have_their_own_file(experiment):
    rows = _table(experiment / "summary.csv")
    assert [int(r["seed"]) for r in rows] == [3, 4]
    for r in rows:
        assert int(r["final_step"]) == 600 and int(r["last3_count"]) == 3
        evals = [float(line.split(",")[1]) for line in (experiment / f"seed-{r['seed']}" / "eval.csv").read_text()
                 .splitlines()[1:]]
        assert float(r["final_eval"]) == evals[-1]
        assert float(r["last3_mean"]) == pytest.approx(sum(evals[-3:]) / 3, rel=1e-12)
    finals = [float(r["final_eval"]) for r in rows]
    statistics = {r["quantity"]: r for r in _table(experiment / "summary_statistics.csv")}
    assert set(statistics) == {"final_eval", "last3_mean"}
    f = statistics["final_eval"]
    mean = sum(finals) / 2
    std = math.sqrt(sum((x - mean) ** 2 for x in finals))
    assert int(f["n"]) == 2 and float(f["mean"]) == pytest.approx(mean, rel=1e-12)
    assert float(f["std"]) == pytest.approx(std, rel=1e-12)
    # t(0.975, 1) = 12.7062 (tables).
    assert float(f["t_quantile"]) == pytest.approx(12.7062, abs=1e-4)
    assert float(f["ci95_high"]) == pytest.approx(mean + float(f["t_quantile"]) * std / math.sqrt(2), rel=1e-12)


def test_pandas_reads_every_summary_column_as_numbers(experiment):
    pandas = pytest.importorskip("pandas", reason="pandas is not installed here (numpy's reader is checked below)")
    for name in ("summary.csv", "summary_statistics.csv"):
        frame = pandas.read_csv(experiment / name)
        numeric = frame.drop(columns=["quantity"], errors="ignore")
        assert all(kind.kind in "if" for kind in numeric.dtypes), (name, numeric.dtypes)


def test_numpys_reader_gives_numbers_in_every_summary_column(experiment):
    import numpy as np
    table = np.genfromtxt(experiment / "summary.csv", delimiter=",", names=True, dtype=None, encoding="utf-8")
    assert all(table.dtype[name].kind in "iuf" for name in table.dtype.names), table.dtype
    statistics = np.genfromtxt(experiment / "summary_statistics.csv", delimiter=",", names=True, dtype=None,
                               encoding="utf-8")
    assert all(statistics.dtype[name].kind in "iuf" for name in statistics.dtype.names if name != "quantity")


def _tensorboard_scalars(run_dir):
    """{tag: [(step, value), ...]} as TensorBoard's own reader gives them."""
    from tensorboard.backend.event_processing.event_accumulator import EventAccumulator
    accumulator = EventAccumulator(str(run_dir), size_guidance={"scalars": 0})  # 0: keep every event
    accumulator.Reload()
    return {tag: [(e.step, e.value) for e in accumulator.Scalars(tag)] for tag in accumulator.Tags()["scalars"]}


def _eval_rows(run_dir):
    return [tuple(float(x) for x in line.split(",")) for line in (run_dir / "eval.csv").read_text().splitlines()[1:]]


def _check_events_agree_with_the_csvs(run_dir):
    """The CSVs hold 6 significant digits (rtol 1e-5), the events 32-bit floats."""
    import numpy as np
    scalars = _tensorboard_scalars(run_dir)
    rows = _eval_rows(run_dir)
    assert [s for s, _ in scalars["eval/mean_reward"]] == [int(r[0]) for r in rows], "one event per evaluation"
    np.testing.assert_allclose([v for _, v in scalars["eval/mean_reward"]], [r[1] for r in rows], rtol=1e-5)
    np.testing.assert_allclose([v for _, v in scalars["eval/std_reward"]], [r[2] for r in rows], rtol=1e-5, atol=1e-5)
    episodes = [line.split(",") for line in (run_dir / "episodes.csv").read_text().splitlines()[1:]]
    assert [s for s, _ in scalars["charts/episodic_return"]] == [int(e[0]) for e in episodes]
    np.testing.assert_allclose([v for _, v in scalars["charts/episodic_return"]], [float(e[1]) for e in episodes],
                               rtol=1e-5)
    assert [v for _, v in scalars["charts/episodic_length"]] == [float(e[2]) for e in episodes]
    losses = [line.split(",") for line in (run_dir / "losses.csv").read_text().splitlines()[1:]]
    for tag, column in (("train/critic_loss", 1), ("train/actor_loss", 2), ("train/ent_coef", 3)):
        events = scalars.get(tag, [])  # no losses.csv row yet: no event either
        assert [s for s, _ in events] == [int(r[0]) for r in losses], tag
        np.testing.assert_allclose([v for _, v in events], [float(r[column]) for r in losses], rtol=1e-5, atol=1e-6)
    for tag in ("time/fps", "time/updates_per_second", "time/time_elapsed"):
        events = scalars.get(tag, [])
        assert len(events) == len(losses) and all(v >= 0 for _, v in events), tag
    return scalars


def test_tensorboards_reader_reads_a_run_and_it_agrees_with_its_csvs(experiment):
    pytest.importorskip("tensorboard", reason="TensorBoard is not installed here (the tensorboard extra)")
    for seed in (3, 4):
        _check_events_agree_with_the_csvs(experiment / f"seed-{seed}")


def test_after_kills_and_resumes_the_events_have_no_duplicate_or_missing_step(cli, tmp_path):
    pytest.importorskip("tensorboard", reason="TensorBoard is not installed here (the tensorboard extra)")
    import os
    import signal
    import time
    run = tmp_path / "run"
    args = [cli, "train", *TINY]
    args[args.index("600")] = "10000"
    straight = subprocess.run(args + ["--out", str(tmp_path / "straight")], capture_output=True, text=True)
    assert straight.returncode == 0, straight.stderr
    process = subprocess.Popen(args + ["--out", str(run)])
    kills = 0
    for delay in (0.3, 0.5, 0.7):  # killed three times at arbitrary moments (kill -9), resumed each time
        time.sleep(delay)
        if process.poll() is not None:
            break
        os.kill(process.pid, signal.SIGKILL)
        process.wait()
        kills += 1
        process = subprocess.Popen([cli, "train", "--resume", str(run), "--quiet"])
    assert process.wait() == 0
    assert kills >= 1, "the run finished before the first kill: make it longer"
    resumed = _check_events_agree_with_the_csvs(run)
    reference = _tensorboard_scalars(tmp_path / "straight")
    assert sorted(resumed) == sorted(reference)
    for tag in reference:
        if not tag.startswith("time/"):
            assert resumed[tag] == reference[tag], tag


def test_load_agent_takes_the_kept_and_the_best_checkpoints_each_to_its_own_evaluation(tmp_path):
    run = bpql.train("pendulum", obs_delay=1, steps=600, out=tmp_path / "run", warmup=100, update_after=100,
                     update_every=50, eval_every=100, eval_episodes=2, hidden=[16, 16], checkpoint_every=200)
    rows = run.evals
    best = int(max(range(len(rows)), key=lambda i: (rows[i][1], -i)))  # the first with the highest mean
    for checkpoint, row in (("best", best), (200, 1), ("400", 3), ("latest", len(rows) - 1)):
        agent = bpql.load_agent(tmp_path / "run", checkpoint=checkpoint)
        assert agent.checkpoint_step == int(rows[row][0]), checkpoint
        assert agent.evaluate()["mean"] == pytest.approx(rows[row][1], rel=1e-12, abs=1e-12), checkpoint
    with pytest.raises(ValueError, match=r"checkpoint 300: .* keeps the checkpoints of steps 200, 400 and 600"):
        bpql.load_agent(tmp_path / "run", checkpoint=300)
    with pytest.raises(ValueError, match=r"checkpoint must be latest, best or the step of an evaluation, not 'worst'"):
        bpql.load_agent(tmp_path / "run", checkpoint="worst")


@pytest.fixture(scope="module")
def agents_by_tasks(cli, tmp_path_factory):
    """Two agents by two tasks by three seeds, and their `bpql report` (a reference file puts the
    tasks on one scale)."""
    import json
    base = tmp_path_factory.mktemp("report")
    folders = []
    for algo in ("bpql", "augmented-sac"):
        for env in ("pendulum", "cartpole"):
            out = base / f"{algo}-{env}"
            args = [cli, "train", *TINY, "--algo", algo, "--seeds", "0,1,2", "--out", str(out)]
            args[args.index("pendulum")] = env
            done = subprocess.run(args, capture_output=True, text=True)
            assert done.returncode == 0, done.stderr
            folders.append(str(out))
    (base / "ref.json").write_text(json.dumps({"pendulum": {"random": -1250, "reference": -150},
                                               "cartpole": {"random": 20, "reference": 500}}))
    report = base / "report.json"
    done = subprocess.run([cli, "report", *folders, "--reference", str(base / "ref.json"), "--reps", "20000",
                           "--json", str(report)], capture_output=True, text=True)
    assert done.returncode == 0, done.stderr
    return json.loads(report.read_text())


def test_bpql_report_agrees_with_rliable_on_the_same_scores(agents_by_tasks):
    pytest.importorskip("rliable", reason="rliable is not installed here (the rliable extra)")
    import numpy as np
    from rliable import library as rly
    from rliable import metrics
    doc = agents_by_tasks
    assert sorted(doc["agents"]) == ["augmented-sac d=1", "bpql d=1"] and doc["tasks"] == ["cartpole", "pendulum"]
    # rliable's score matrices are runs x tasks; the report's are tasks x runs.
    scores = {agent: np.array(a["scores"]).T for agent, a in doc["agents"].items()}

    def aggregates(x):
        return np.array([metrics.aggregate_iqm(x), metrics.aggregate_median(x), metrics.aggregate_mean(x),
                         metrics.aggregate_optimality_gap(x)])
    points, intervals = rly.get_interval_estimates(scores, aggregates, reps=20000)
    names = ("iqm", "median", "mean", "optimality_gap")
    for agent, a in doc["agents"].items():
        for k, name in enumerate(names):
            # The point estimates are the same computation: equal to rounding.
            assert a[name]["point"] == pytest.approx(points[agent][k], rel=1e-12, abs=1e-12), (agent, name)
            # The intervals come from other random draws (20000 resamples each): the same within
            # the sampling error, stated as 5 % of the interval's width (plus 1e-9 for a flat one).
            low, high = a[name]["ci95"]
            width = intervals[agent][1, k] - intervals[agent][0, k]
            assert low == pytest.approx(intervals[agent][0, k], abs=0.05 * width + 1e-9), (agent, name)
            assert high == pytest.approx(intervals[agent][1, k], abs=0.05 * width + 1e-9), (agent, name)
    taus = np.array(doc["performance_profile"]["tau"])
    for agent in scores:
        np.testing.assert_allclose(doc["performance_profile"][agent], rly.score_distributions(scores[agent], taus),
                                   rtol=0, atol=1e-12)
    for entry in doc["probability_of_improvement"]:
        expected = metrics.probability_of_improvement(scores[entry["x"]], scores[entry["y"]])
        assert entry["p"] == pytest.approx(expected, rel=1e-12, abs=1e-12)
