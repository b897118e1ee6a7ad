"""``bpql eval`` and ``bpql train --resume`` for runs on Gymnasium tasks.

Such a run's config.json records its task as ``"python:gymnasium:ID"``, which only Python makes
again. The ``bpql`` executable reads and checks its options, then hands the run to this module
(``python -m bpql._command_line``, the interpreter beside it or ``BPQL_PYTHON``) with the parsed
values as fixed words of its own::

    eval RUN_DIR EPISODES(0: the run's) CHECKPOINT(latest|best|STEP) THREADS QUIET(0|1)
    resume RUN_DIR STEPS(0: the run's) THREADS PROGRESS(0|1) MEMORY_LIMIT_BYTES

It does what the command does, with the same work in C++ (the evaluation file, the resumed
run), prints the same lines and exits with the command's status: 0, 2 for bad input, 1 for a
failure while running, 3 for a non-finite result, 128 + 2 after a Ctrl-C (which leaves the run
resumable, as the command does).
"""

import sys

from . import _bpql
from ._training import _task_for_run, load_agent


def _printable(text):
    return "".join(c if c.isprintable() else "?" for c in str(text))


def _eval(run_dir, episodes, checkpoint, threads, quiet):
    agent = load_agent(run_dir, threads=int(threads), checkpoint=checkpoint)
    code, text = agent._core._evaluate_for_command_line(int(episodes))
    return code, (None if quiet == "1" and code == 0 else text)


def _resume(run_dir, steps, threads, progress, memory_limit):
    factory, spec = _task_for_run(run_dir, None, None)
    return _bpql._resume_for_command_line(run_dir, factory, spec, int(steps), int(threads), progress == "1",
                                          int(memory_limit))


_COMMANDS = {"eval": ("eval", _eval, 5), "resume": ("train", _resume, 5)}


def main(words):
    """Runs the handed-over command `words`; returns its exit status."""
    if not words or words[0] not in _COMMANDS or len(words) != 1 + _COMMANDS[words[0]][2]:
        print("bpql._command_line: called by the bpql executable only (eval or resume, with its words)", file=sys.stderr)
        return 2
    name, run, _ = _COMMANDS[words[0]]
    try:
        code, text = run(*words[1:])
    except KeyboardInterrupt:
        print(f"\nbpql {name}: interrupted; `bpql train --resume {_printable(words[1])}` continues the run exactly"
              if words[0] == "resume" else f"\nbpql {name}: interrupted", file=sys.stderr)
        return 130
    except (ValueError, MemoryError) as e:
        code, text = 2, str(e)
    except Exception as e:  # a failure while running: its one line, as the command prints it
        code, text = 1, f"{type(e).__name__}: {e}"
    if code == 0:
        if text is not None:
            print(_printable(text), flush=True)
    else:
        print(f"bpql {name}: {_printable(text)}", file=sys.stderr, flush=True)
    return code


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
