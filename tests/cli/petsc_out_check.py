#!/usr/bin/env python3
"""Reads the PETSc binary vectors of `bpql verify --engine petsc --petsc-out DIR` with petsc4py
and checks them against the same run's bpql-verify/1 document (CTest verify_petsc_out; the
example of docs/distributed.md). The document's numbers are shortest round-trip decimals, so
every entry must be equal exactly. Exit 77 (skipped) when petsc4py cannot be imported or is not
the 64-bit-index build that reads bpql's files (Debian python3-petsc4py-64-real, selected with
PETSC_DIR=/usr/lib/petscdir/petsc64-<version>/x86_64-linux-gnu-real, the prefix of pkg-config PETSc64).

usage: petsc_out_check.py DIR DOCUMENT.json
"""
import json
import sys

try:
    from petsc4py import PETSc
    import numpy as np
except ImportError as error:
    print(f"skipped: petsc4py is not available ({error})")
    sys.exit(77)
if np.dtype(PETSc.IntType).itemsize != 8:
    print("skipped: this petsc4py has 32-bit indices; bpql's files are 64-bit (python3-petsc4py-64-real)")
    sys.exit(77)


def load(path):
    viewer = PETSc.Viewer().createBinary(path, mode="r", comm=PETSc.COMM_SELF)
    vec = PETSc.Vec().load(viewer)
    values = vec.getArray().copy()
    viewer.destroy()
    vec.destroy()
    return values


folder, document = sys.argv[1], sys.argv[2]
doc = json.load(open(document))
j, m = doc["augmented_states"], doc["num_actions"]
rho = load(f"{folder}/stationary.petsc")
weights = load(f"{folder}/weights.petsc")
values = load(f"{folder}/augmented_values.petsc")
q = load(f"{folder}/augmented_q.petsc").reshape(j, m)  # row-major: entry i*m + a
assert rho.shape == (j,) and weights.shape == (j,) and values.shape == (j,), (rho.shape, j)
assert np.array_equal(rho, np.array(doc["stationary"])), "stationary"
assert np.array_equal(values, np.array(doc["augmented_values"])), "augmented_values"
assert np.array_equal(q, np.array(doc["augmented_q"])), "augmented_q"
if doc["weights"] == "stationary":
    assert np.array_equal(weights, rho), "weights (stationary: rho)"
elif doc["weights"] == "uniform":
    assert np.all(weights == 1.0 / j), "weights (uniform)"
print(f"petsc4py: {j} augmented states, rho, weights, V-bar and Q-bar equal to the document's")
