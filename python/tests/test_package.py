"""The package as pip installs it (issue 28): one version everywhere, the CLI beside the module,
declared dependencies, typing information that mypy reads, and a wheel that installs into and
uninstalls from a fresh venv without leaving files behind."""
import importlib.metadata
import os
import re
import subprocess
import sys
import sysconfig
import venv

import pytest

import bpql

SOURCE = os.path.join(os.path.dirname(__file__), "..", "..")
INSTALLED = os.environ.get("BPQL_EXPECT_INSTALLED") == "1"
needs_install = pytest.mark.skipif(not INSTALLED, reason="runs against an installed package (BPQL_EXPECT_INSTALLED=1)")


def cmake_project_version():
    with open(os.path.join(SOURCE, "CMakeLists.txt"), encoding="utf-8") as f:
        match = re.search(r"project\(bpql VERSION ([0-9]+\.[0-9]+\.[0-9]+)", f.read())
    assert match, "CMakeLists.txt has no project(bpql VERSION x.y.z) line"
    return match.group(1)


def test_the_version_is_the_cmake_projects():
    assert bpql.__version__ == cmake_project_version()
    assert re.fullmatch(r"[0-9a-f]{40}|unknown", bpql._bpql.__git_commit__)


def test_the_cli_of_the_same_build_says_the_same_version(cli):
    out = subprocess.run([cli, "--version"], capture_output=True, text=True, check=True).stdout
    assert out == f"bpql {bpql.__version__} (git {bpql._bpql.__git_commit__})\n"


@needs_install
def test_the_metadata_declares_the_version_and_the_dependencies():
    assert importlib.metadata.version("bpql") == bpql.__version__
    requires = importlib.metadata.requires("bpql")
    runtime = sorted(r for r in requires if "extra ==" not in r)
    assert [re.split(r"[<>=;\s]", r)[0] for r in runtime] == ["numpy", "scipy"]
    assert all(">=" in r for r in runtime), runtime  # lower bounds, never pins
    extras = importlib.metadata.metadata("bpql").get_all("Provides-Extra")
    assert {"test", "plot", "gymnasium"} <= set(extras)


@needs_install
def test_the_executable_is_installed_beside_the_interpreter(cli):
    # The wheel puts `bpql` in the environment's scripts folder, so an activated venv has it on PATH.
    scripts = sysconfig.get_path("scripts")
    here = os.path.join(scripts, "bpql")
    assert os.path.isfile(here) and os.access(here, os.X_OK)
    assert os.path.realpath(cli) == os.path.realpath(here)
    files = [str(f) for f in importlib.metadata.files("bpql")]
    assert any(re.fullmatch(r"bpql/_bpql\..*\.so", f) for f in files), files
    assert any(f.endswith("bin/bpql") for f in files), files
    done = subprocess.run([here, "verify", "--toy", "ring", "--delay", "2"],
                          capture_output=True, text=True)
    assert done.returncode == 0 and "Belief projection" in done.stdout, done.stderr


def test_the_package_is_typed():
    here = os.path.dirname(bpql.__file__)
    assert os.path.isfile(os.path.join(here, "py.typed"))
    assert os.path.isfile(os.path.join(here, "_bpql.pyi"))


def _mypy():
    try:
        import mypy  # noqa: F401
    except ImportError:
        if INSTALLED:
            pytest.fail("mypy is part of the test extra (pip install 'bpql[test]')")
        pytest.skip("no mypy")


def test_the_stubs_match_the_compiled_module():
    """mypy's stubtest compares every name, signature and class of bpql/_bpql.pyi with the
    module as it was built: a function added, removed or renamed in C++ without its stub fails."""
    _mypy()
    here = os.path.dirname(__file__)
    args = [sys.executable, "-m", "mypy.stubtest", "bpql._bpql", "--allowlist", os.path.join(here, "stubtest-allowlist.txt")]
    if not bpql._bpql.has_deep:
        args += ["--allowlist", os.path.join(here, "stubtest-allowlist-no-deep.txt"), "--ignore-unused-allowlist"]
    done = subprocess.run(args, capture_output=True, text=True, cwd="/")
    assert done.returncode == 0, done.stdout + done.stderr


def test_the_stubs_declare_every_name_of_the_compiled_module():
    """stubtest ignores private names that only the module has, and every name of _bpql is
    private: so the names are compared here, module level and per class, from the stub's syntax."""
    import ast
    here = os.path.dirname(bpql.__file__)
    with open(os.path.join(here, "_bpql.pyi"), encoding="utf-8") as f:
        tree = ast.parse(f.read())

    def declared(body):
        names = set()
        for node in body:
            if isinstance(node, (ast.FunctionDef, ast.ClassDef)):
                names.add(node.name)
            elif isinstance(node, ast.AnnAssign) and isinstance(node.target, ast.Name):
                names.add(node.target.id)
        return names

    def runtime(obj):
        return {n for n in dir(obj) if not (n.startswith("__") and n.endswith("__"))}

    module_names = runtime(bpql._bpql) - {"__version__", "__git_commit__"}
    stub_names = declared(tree.body) - {"__version__", "__git_commit__"}
    if not bpql._bpql.has_deep:
        with open(os.path.join(os.path.dirname(__file__), "stubtest-allowlist-no-deep.txt"), encoding="utf-8") as f:
            deep_only = {line.strip().rsplit(".", 1)[1] for line in f if line.startswith("bpql.")}
        stub_names -= deep_only
    assert module_names == stub_names
    for node in tree.body:
        if isinstance(node, ast.ClassDef) and hasattr(bpql._bpql, node.name):
            # pybind11 adds _pybind11_conduit_v1_ (3.x) to every class: not part of the API.
            members = runtime(getattr(bpql._bpql, node.name)) - {"_pybind11_conduit_v1_"}
            assert members == declared(node.body) - {"__init__"}, node.name


def test_mypy_reads_the_package_and_catches_a_wrong_call(tmp_path):
    _mypy()
    good = tmp_path / "good.py"
    good.write_text("import bpql\n"
                    "space = bpql._bpql._AugmentedSpace(2, 2, 3)\n"
                    "size: int = space.size\n"
                    "version: str = bpql.__version__\n")
    bad = tmp_path / "bad.py"
    bad.write_text("import bpql\n"
                   "space = bpql._bpql._AugmentedSpace(2, 2, 'three')\n")
    run = [sys.executable, "-m", "mypy", "--no-incremental", "--cache-dir", str(tmp_path / "cache")]
    done = subprocess.run(run + [str(good)], capture_output=True, text=True, cwd=tmp_path)
    assert done.returncode == 0, done.stdout  # no "missing library stubs or py.typed marker"
    done = subprocess.run(run + [str(bad)], capture_output=True, text=True, cwd=tmp_path)
    assert done.returncode == 1 and "arg-type" in done.stdout, done.stdout


def test_the_wheel_installs_into_a_fresh_venv_and_uninstalls_cleanly(tmp_path):
    # BPQL_WHEELHOUSE (CTest) is the folder scripts/python_envs.sh built this venv's wheel in;
    # a venv installed by `pip install .` straight from the clone has none.
    wheelhouse = os.environ.get("BPQL_WHEELHOUSE", "")
    if not os.path.isdir(wheelhouse):
        pytest.skip("this package was not installed from a wheel (no BPQL_WHEELHOUSE)")
    wheels = [os.path.join(wheelhouse, f) for f in os.listdir(wheelhouse) if f.endswith(".whl")]
    assert len(wheels) == 1, wheels
    wheel = wheels[0]
    where = tmp_path / "v"
    venv.create(where, with_pip=True)
    python = where / "bin" / "python"
    pip = [str(python), "-m", "pip", "--disable-pip-version-check", "-q"]
    site = subprocess.run([str(python), "-c", "import sysconfig; print(sysconfig.get_path('platlib'))"],
                          capture_output=True, text=True, check=True).stdout.strip()
    before = set(os.listdir(site)), set(os.listdir(where / "bin"))
    # numpy and scipy are not needed for the CLI, so the check needs nothing from PyPI.
    subprocess.run(pip + ["install", "--no-deps", "--no-index", wheel], check=True)
    done = subprocess.run([str(where / "bin" / "bpql"), "verify", "--toy", "ring", "--delay", "2"],
                          capture_output=True, text=True)
    assert done.returncode == 0 and "Belief projection" in done.stdout, done.stderr
    assert os.path.isfile(os.path.join(site, "bpql", "py.typed"))
    subprocess.run(pip + ["uninstall", "-y", "bpql"], check=True)
    after = set(os.listdir(site)), set(os.listdir(where / "bin"))
    assert after == before
