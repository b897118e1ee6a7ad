"""The same call in both doors gives the same document (issue 30): every default of the Python
functions is the command's. A default changed in one door and not the other fails here."""
import json
import subprocess

import bpql
from conftest import tolerance
from test_exact import _compare
from test_learning import same_document


def _cli_json(cli, tmp_path, command, *args):
    out = tmp_path / f"{command}.json"
    subprocess.run([cli, command, *args, "--quiet", "--json", str(out)], check=True)
    return json.loads(out.read_text())


def test_verify_with_every_default_is_the_cli_with_every_default(cli, tmp_path):
    # `bpql verify`: the two-state toy, delay 2, softmax:1:1, alpha 0, stationary weights, gamma 0.9.
    expected = _cli_json(cli, tmp_path, "verify")
    _compare(expected, bpql.verify(bpql.toy("two-state")).to_dict(), "verify defaults", tolerance(1e-10))


def test_the_readmes_python_and_cli_lines_give_the_same_document(cli, tmp_path):
    # README: `bpql verify --garnet 20,3,4 --seed 7 --delay 3 ...` and `bpql.garnet(20, 3, 4, seed=7)`:
    # the same discount (0.9) without saying so in either door.
    expected = _cli_json(cli, tmp_path, "verify", "--garnet", "20,3,4", "--seed", "7", "--delay", "3", "--policy",
                         "softmax:1:0.5", "--alpha", "0.2")
    result = bpql.verify(bpql.garnet(20, 3, 4, seed=7), delay=3, policy="softmax:1:0.5", alpha=0.2)
    _compare(expected, result.to_dict(), "README", tolerance(1e-10))


def test_learn_with_every_default_is_the_cli_with_every_default(cli, tmp_path):
    # `bpql learn`: the ring toy, delay 2, bpql, control, 200000 steps, alpha 0.05, seed 0.
    expected = _cli_json(cli, tmp_path, "learn")
    same_document(expected, bpql.learn(bpql.toy("ring")).document)
