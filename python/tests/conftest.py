"""Shared fixtures: the CLI that came with the package (BPQL_CLI, set by CTest to the venv's own
`bpql`) and a tolerance that scales with BPQL_TEST_TOLERANCE_SCALE, as the C++ tests' tolerance
helper does. With BPQL_EXPECT_INSTALLED=1 (CTest sets it) the session refuses to run unless
`bpql` is the package installed in this interpreter's site-packages, never a source or build
tree that happens to be on sys.path."""
import os
import shutil
import sys
import sysconfig

import pytest


def tolerance(value):
    """`value` times BPQL_TEST_TOLERANCE_SCALE (default 1): loosen every tolerance at once."""
    return value * float(os.environ.get("BPQL_TEST_TOLERANCE_SCALE", "1"))


def pytest_sessionstart(session):
    if os.environ.get("BPQL_EXPECT_INSTALLED") != "1":
        return
    import bpql
    here = os.path.realpath(os.path.dirname(bpql.__file__))
    sites = {os.path.realpath(sysconfig.get_paths()[key]) for key in ("purelib", "platlib")}
    if not any(here == os.path.join(site, "bpql") for site in sites):
        raise pytest.UsageError(f"bpql was imported from {here}, not from this interpreter's site-packages {sorted(sites)}")
    # The extras scripts/python_envs.sh installed here: their tests must run, not be skipped.
    extras_file = os.path.join(sys.prefix, "bpql-test-extras")
    extras = open(extras_file).read().split() if os.path.exists(extras_file) else []
    for module in extras:
        try:
            __import__(module)
        except ImportError as error:
            raise pytest.UsageError(f"{extras_file} names {module}, which does not import: {error}")


def has_gymnasium():
    """Whether Gymnasium imports here (the path venv has it, the debian venv not)."""
    try:
        import gymnasium  # noqa: F401
        return True
    except ImportError:
        return False


@pytest.fixture(scope="session")
def cli():
    path = os.environ.get("BPQL_CLI") or shutil.which("bpql")
    if not path:
        pytest.skip("no bpql executable (set BPQL_CLI)")
    return path
