"""Both doors read one options table per command (issue 30): a test that walks the tables of
`bpql verify` and `bpql learn` (bpql._bpql._options) and compares, row by row, the command
line's help (names and defaults), the Python functions' keywords and defaults, and the messages
both doors give for a value outside a row's range (the same text; the option named as the door
spells it: --aux-delay on the command line, aux_delay in Python)."""
import inspect
import json
import math
import re
import subprocess

import pytest

import bpql

MDP = bpql.toy("two-state")


def _help_defaults(cli, command):
    """{option: default text or None} from `bpql COMMAND --help`."""
    text = subprocess.run([cli, command, "--help"], check=True, capture_output=True, text=True).stdout
    found = {}
    for match in re.finditer(r"^  (?:-\w \[ )?--([a-z0-9-]+)(?: \])?(?: [A-Za-z.,]+)?(?: \(=([^)]*)\))?", text, re.M):
        found[match.group(1)] = match.group(2)
    return found


def _rows(command):
    rows = bpql._bpql._options(command)
    assert rows, command
    return rows


def _same_default(python_default, row):
    if row["default"] is None:
        return python_default is None
    if row["form"] in ("integer", "real") and re.fullmatch(r"[-+0-9.e]+", row["default"]):
        return python_default is not None and float(python_default) == float(row["default"])
    if row["form"] == "switch":
        return python_default == (row["default"] == "true")
    return str(python_default) == row["default"]


@pytest.mark.parametrize("command, function", [("verify", bpql.verify), ("learn", bpql.learn)])
def test_every_row_is_an_option_with_the_tables_default_and_a_keyword_with_it_too(cli, command, function):
    shown = _help_defaults(cli, command)
    parameters = inspect.signature(function).parameters
    for row in _rows(command):
        assert row["name"] in shown, f"--{row['name']} is not in `bpql {command} --help`"
        # A switch shows no default (it is off unless given).
        expected = None if row["form"] == "switch" else row["default"]
        assert shown[row["name"]] == expected, (row["name"], shown[row["name"]], row["default"])
        if not row["python"]:
            continue
        keyword = row["keyword"]
        if keyword in parameters:
            default = parameters[keyword].default
            assert _same_default(default, row), (command, keyword, default, row["default"])
        else:
            # Not in the signature: taken through **settings (verify's solver knobs).
            assert any(p.kind == p.VAR_KEYWORD for p in parameters.values()), (command, keyword)


def _below(row):
    """A value just outside a row's lower bound, as text and as a Python number."""
    low = row["low"]
    if row["form"] == "integer":
        value = int(low) if row["low_open"] else int(low) - 1
    else:
        value = low if row["low_open"] else low - 0.5
    return value


def _cli_message(cli, command, *args):
    run = subprocess.run([cli, command, *args, "--quiet"], capture_output=True, text=True)
    assert run.returncode == 2, (args, run.stderr)
    prefix = f"bpql {command}: "
    assert run.stderr.startswith(prefix), run.stderr
    return run.stderr[len(prefix):].strip()


def _keyword_message(message):
    return re.sub(r"--([a-z][a-z0-9-]*)", lambda m: m.group(1).replace("-", "_"), message)


@pytest.mark.parametrize("command", ["verify", "learn"])
def test_a_value_below_a_rows_range_gets_the_same_message_in_both_doors(cli, command):
    checked = 0
    for row in _rows(command):
        if not row["python"] or row["form"] not in ("integer", "real") or not math.isfinite(row["low"]):
            continue
        value = _below(row)
        text = repr(value) if isinstance(value, float) else str(value)
        expected = _cli_message(cli, command, f"--{row['name']}={text}")
        with pytest.raises(ValueError) as raised:
            if command == "verify":
                bpql.verify(MDP, **{"delay": 1, row["keyword"]: value})
            else:
                bpql.learn(MDP, **{"steps": 100, row["keyword"]: value})
        assert str(raised.value) == _keyword_message(expected), (row["name"], expected)
        checked += 1
    assert checked >= 5, command


def test_verify_takes_every_setting_of_its_table_at_its_default():
    plain = bpql.verify(MDP, delay=1).to_dict()
    values = {}
    for row in _rows("verify"):
        if row["python"] and row["default"] is not None and row["keyword"] not in ("policy", "weights"):
            default = row["default"]
            values[row["keyword"]] = (int(default) if row["form"] == "integer"
                                      else float(default) if row["form"] == "real" else default)
    values["delay"] = 1
    again = bpql.verify(MDP, **values).to_dict()
    for key in ("beta_values", "augmented_values", "stationary"):
        assert again[key] == plain[key], key


def test_an_unknown_keyword_is_refused_naming_the_settings():
    with pytest.raises(TypeError, match=r"unexpected keyword argument 'tolerence' \(its settings: .*tolerance"):
        bpql.verify(MDP, delay=1, tolerence=1e-6)


def test_a_weights_file_is_read_as_the_command_line_reads_it(cli, tmp_path):
    # weights="FILE" is --weights FILE: the same reader, the same document, the same refusal.
    from test_exact import _compare
    from conftest import tolerance
    j = 2 * 2**2
    good = tmp_path / "w.json"
    good.write_text(json.dumps([1.0 / j] * j))
    out = tmp_path / "v.json"
    subprocess.run([cli, "verify", "--weights", str(good), "--quiet", "--json", str(out)], check=True)
    _compare(json.loads(out.read_text()), bpql.verify(MDP, weights=str(good)).to_dict(), "weights file",
             tolerance(1e-12))
    bad = tmp_path / "bad.json"
    bad.write_text(json.dumps([-1.0] + [1.0] * (j - 1)))
    expected = _cli_message(cli, "verify", "--weights", str(bad))
    with pytest.raises(ValueError) as raised:
        bpql.verify(MDP, weights=str(bad))
    assert str(raised.value) == expected
    assert str(bad) in expected


@pytest.mark.parametrize("args, keywords", [
    (["--algo=sarsa"], {"algo": "sarsa"}),
    (["--delay=-1"], {"delay": -1}),
    (["--curve-points=0"], {"curve": True, "curve_points": 0}),
    (["--seed=-1"], {"seed": -1}),
])
def test_the_learn_runs_own_rows_refuse_in_both_doors_alike(cli, args, keywords):
    # delay, algo, seed and curve_points are the rows of `bpql learn`'s run table, not Python's.
    expected = _cli_message(cli, "learn", *args)
    with pytest.raises(ValueError) as raised:
        bpql.learn(MDP, steps=100, **keywords)
    assert str(raised.value) == _keyword_message(expected), expected


def test_curve_points_shapes_the_curve_only_when_one_is_asked_for():
    # As `bpql learn --curve-points N` without --curve: no curve.
    assert bpql.learn(MDP, delay=1, steps=200, curve_points=4).curve is None
    curve = bpql.learn(MDP, delay=1, steps=200, curve=True, curve_points=4).curve
    assert curve is not None and all(len(column) == 4 for column in curve.values())
