"""madupite's PETSc binary MDP layout (issue 15, docs/madupite.md) from outside the C++: files
written here by an independent writer (numpy, big-endian, as madupite's writePETScBinary and
PETSc's MatView lay them out, at 32- and 64-bit PetscInt) are read by `bpql verify
--madupite-prob/--madupite-cost` as the same MDP; the files `bpql verify --export-madupite`
writes are parsed here and are the augmented MDP built densely from its definition. With
petsc4py (Debian python3-petsc4py-64-real), PETSc itself writes and reads the files too."""
import glob
import json
import os
import subprocess
import sys

import numpy as np
import pytest

import bpql
from conftest import tolerance

CLASS_ID = 1211216


def write_aij(path, dense, int_type=">i4", keep_zeros=False):
    """A PETSc binary Mat file of `dense` in the AIJ form: class id, rows, cols, nz, row counts,
    column indices, values (big-endian)."""
    rows, cols = dense.shape
    mask = np.ones_like(dense, dtype=bool) if keep_zeros else dense != 0
    counts = mask.sum(axis=1)
    columns = np.concatenate([np.nonzero(mask[r])[0] for r in range(rows)])
    values = dense[mask]
    with open(path, "wb") as f:
        f.write(np.array([CLASS_ID, rows, cols, mask.sum()], dtype=int_type).tobytes())
        f.write(counts.astype(int_type).tobytes())
        f.write(columns.astype(int_type).tobytes())
        f.write(values.astype(">f8").tobytes())


def write_dense_native(path, dense, int_type=">i8"):
    """PETSc's native dense form: nz = -1, then the values row by row."""
    with open(path, "wb") as f:
        f.write(np.array([CLASS_ID, dense.shape[0], dense.shape[1], -1], dtype=int_type).tobytes())
        f.write(dense.astype(">f8").tobytes())


def read_aij(path):
    """The dense matrix of an AIJ-form file, at the width its class id shows."""
    data = open(path, "rb").read()
    int_type = ">i4" if np.frombuffer(data[:4], ">i4")[0] == CLASS_ID else ">i8"
    width = np.dtype(int_type).itemsize
    _, rows, cols, nz = np.frombuffer(data[:4 * width], int_type)
    counts = np.frombuffer(data, int_type, rows, 4 * width)
    columns = np.frombuffer(data, int_type, nz, (4 + rows) * width)
    values = np.frombuffer(data, ">f8", nz, (4 + rows + nz) * width)
    assert len(data) == (4 + rows + nz) * width + 8 * nz
    dense = np.zeros((rows, cols))
    starts = np.concatenate([[0], np.cumsum(counts)])
    for r in range(rows):
        dense[r, columns[starts[r]:starts[r + 1]]] = values[starts[r]:starts[r + 1]]
    return dense, width


def madupite_arrays(mdp):
    """(P as (n·m) x n with row s·m + a, g = R as n x m)."""
    n, m = mdp.num_states, mdp.num_actions
    P = np.asarray(mdp.P)  # (m, n, n)
    return P.transpose(1, 0, 2).reshape(n * m, n), np.array(mdp.R)


def cli_json(cli, tmp_path, *args):
    out = tmp_path / "result.json"
    subprocess.run([cli, "verify", *args, "--quiet", "--json", str(out)], check=True)
    return json.loads(out.read_text())


@pytest.mark.parametrize("int_type,cost_form", [(">i4", "aij"), (">i8", "aij"), (">i4", "aij-zeros"),
                                                (">i8", "native")])
def test_files_written_here_are_read_as_the_same_mdp(cli, tmp_path, int_type, cost_form):
    mdp = bpql.garnet(6, 3, 2, 5, gamma=0.9)
    P, g = madupite_arrays(mdp)
    write_aij(tmp_path / "P.bin", P, int_type)
    if cost_form == "native":
        write_dense_native(tmp_path / "g.bin", -g, int_type)  # costs, for mincost
        mode = "mincost"
    else:
        write_aij(tmp_path / "g.bin", g, int_type, keep_zeros=cost_form == "aij-zeros")
        mode = "maxreward"
    common = ["--delay", "2", "--policy", "softmax:1:1"]
    got = cli_json(cli, tmp_path, "--madupite-prob", str(tmp_path / "P.bin"), "--madupite-cost",
                   str(tmp_path / "g.bin"), "--madupite-mode", mode, "--discount", "0.9", *common)
    mdp.save(str(tmp_path / "m.json"))
    want = cli_json(cli, tmp_path, "--mdp", str(tmp_path / "m.json"), *common)
    for key in ("augmented_values", "augmented_q", "beta_values", "beta_q_projected"):
        assert got[key] == want[key], key  # the same MDP: the same numbers, bit for bit


@pytest.mark.parametrize("delay,bits", [(0, "32"), (1, "32"), (2, "64")])
def test_exported_files_are_the_augmented_mdp(cli, tmp_path, delay, bits):
    mdp = bpql.garnet(4, 2, 2, 3, gamma=0.8)
    mdp.save(str(tmp_path / "m.json"))
    subprocess.run([cli, "verify", "--mdp", str(tmp_path / "m.json"), "--delay", str(delay), "--quiet",
                    "--export-madupite", str(tmp_path), "--export-madupite-int", bits], check=True)
    P_file, width = read_aij(tmp_path / "P.bin")
    g_file, _ = read_aij(tmp_path / "g.bin")
    assert width == int(bits) // 8
    n, m = 4, 2
    j = n * m ** delay
    P = np.asarray(mdp.P)
    B = bpql.belief_matrix(mdp, delay)
    P_ref = np.zeros((j * m, j))
    for x in range(j):
        s, window = divmod(x, m ** delay)
        pending = [(window // m ** (delay - 1 - k)) % m for k in range(delay)]  # a_1 first
        for a in range(m):
            applied = pending[0] if delay else a
            next_window = 0
            for b in (pending[1:] + [a]) if delay else []:
                next_window = next_window * m + b
            for s2 in range(n):
                P_ref[x * m + a, s2 * m ** delay + next_window] = P[applied, s, s2]
    np.testing.assert_array_equal(P_file, P_ref)
    np.testing.assert_allclose(g_file, B @ np.asarray(mdp.R), rtol=0, atol=tolerance(1e-13))
    options = (tmp_path / "madupite.options").read_text()
    assert "-mode MAXREWARD" in options and "-discount_factor 0.8" in options


def _petsc4py():
    """petsc4py's PETSc module, or a skip. Debian's python3-petsc4py-*-real<version> packages install
    it beside their PETSc (selected by PETSC_DIR at start-up, petsc4py.pth); the 64-bit-index
    build is tried when none is selected."""
    try:
        from petsc4py import PETSc
        return PETSc
    except ImportError:
        pass
    # Debian's petsc4py is compiled against Debian's numpy: beside numpy from PyPI it fails to
    # load (numpy.dtype size changed), so it is tried only where numpy is Debian's.
    import numpy
    if not numpy.__file__.startswith("/usr/lib/python3/"):
        pytest.skip("petsc4py: Debian's is built for Debian's numpy, and this numpy is "
                    f"{numpy.__version__} from {os.path.dirname(numpy.__file__)}")
    for folder in sorted(glob.glob("/usr/lib/petscdir/petsc64-*/x86_64-linux-gnu-real/lib/python3/dist-packages")):
        sys.path.append(folder)
    return pytest.importorskip("petsc4py.PETSc")


def test_petsc4py_writes_what_we_read_and_reads_what_we_write(cli, tmp_path):
    PETSc = _petsc4py()
    mdp = bpql.garnet(5, 2, 3, 9, gamma=0.9)
    P, g = madupite_arrays(mdp)
    rows, cols = np.nonzero(P)
    A = PETSc.Mat().createAIJ(P.shape, comm=PETSc.COMM_SELF)
    A.setUp()
    for r, c in zip(rows, cols):
        A.setValue(int(r), int(c), P[r, c])
    A.assemble()
    G = PETSc.Mat().createDense(g.shape, comm=PETSc.COMM_SELF)
    G.setUp()
    for s in range(g.shape[0]):
        for a in range(g.shape[1]):
            G.setValue(s, a, g[s, a])
    G.assemble()
    for name, mat in (("P.bin", A), ("g.bin", G)):
        viewer = PETSc.Viewer().createBinary(str(tmp_path / name), "w", comm=PETSc.COMM_SELF)
        mat.view(viewer)
        viewer.destroy()
    got = cli_json(cli, tmp_path, "--madupite-prob", str(tmp_path / "P.bin"), "--madupite-cost",
                   str(tmp_path / "g.bin"), "--madupite-mode", "maxreward", "--discount", "0.9", "--delay", "1")
    mdp.save(str(tmp_path / "m.json"))
    want = cli_json(cli, tmp_path, "--mdp", str(tmp_path / "m.json"), "--delay", "1")
    assert got["augmented_values"] == want["augmented_values"]
    # PETSc reads ours (at its own PetscInt width).
    out = tmp_path / "ours"
    out.mkdir()
    bits = str(PETSc.IntType().itemsize * 8)
    subprocess.run([cli, "verify", "--mdp", str(tmp_path / "m.json"), "--delay", "0", "--quiet", "--export-madupite",
                    str(out), "--export-madupite-int", bits], check=True)
    for name, want_dense in (("P.bin", P), ("g.bin", g)):
        viewer = PETSc.Viewer().createBinary(str(out / name), "r", comm=PETSc.COMM_SELF)
        mat = PETSc.Mat().load(viewer)
        np.testing.assert_array_equal(mat.convert("dense").getDenseArray(), want_dense)
