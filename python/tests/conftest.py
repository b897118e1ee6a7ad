"""Shared fixtures: the CLI of the same build (BPQL_CLI, set by CTest) and a tolerance that
scales with BPQL_TOLERANCE_SCALE, as the C++ tests' tolerance helper does."""
import os
import shutil

import pytest


def tolerance(value):
    """`value` times BPQL_TOLERANCE_SCALE (default 1): loosen every tolerance at once."""
    return value * float(os.environ.get("BPQL_TOLERANCE_SCALE", "1"))


@pytest.fixture(scope="session")
def cli():
    path = os.environ.get("BPQL_CLI") or shutil.which("bpql")
    if not path:
        pytest.skip("no bpql executable (set BPQL_CLI)")
    return path
