"""The exact side from Python: agreement with the CLI's bpql-verify/1 documents, the
contract's index order, the operators' identities, and the refusals (ValueError naming the
entry, MemoryError with the estimate)."""
import itertools
import json
import math
import subprocess

import numpy as np
import pytest
import scipy.sparse

import bpql
from conftest import tolerance

# Keys whose values are timings or describe the machine, not the mathematics.
_VOLATILE = ("seconds", "threads", "engine_threads")


def _compare(a, b, path, tol):
    """Asserts that two bpql-verify/1 trees agree: same keys, numbers within tol (relative
    to max(1, |x|)), nulls where nulls are."""
    if isinstance(a, dict):
        assert isinstance(b, dict), path
        keys_a = {k for k in a if not any(v in k for v in _VOLATILE)}
        keys_b = {k for k in b if not any(v in k for v in _VOLATILE)}
        assert keys_a == keys_b, f"{path}: keys differ: {sorted(keys_a ^ keys_b)}"
        for k in keys_a:
            _compare(a[k], b[k], f"{path}.{k}", tol)
    elif isinstance(a, list):
        assert isinstance(b, list) and len(a) == len(b), path
        for i, (x, y) in enumerate(zip(a, b)):
            _compare(x, y, f"{path}[{i}]", tol)
    elif isinstance(a, bool) or a is None or isinstance(a, str):
        assert a == b, f"{path}: {a!r} != {b!r}"
    else:
        assert isinstance(b, (int, float)) and not isinstance(b, bool), path
        assert abs(a - b) <= tol * max(1.0, abs(a)), f"{path}: {a!r} != {b!r}"


def _cli_verify(cli, tmp_path, *args):
    out = tmp_path / "result.json"
    subprocess.run([cli, "verify", *args, "--quiet", "--json", str(out)], check=True)
    return json.loads(out.read_text())


@pytest.mark.parametrize("n,m,b,seed,delay,policy,alpha", [
    (4, 2, 2, 1, 0, "softmax:1:1", 0.0),
    (5, 2, 3, 2, 1, "softmax:3:0.5", 0.0),
    (6, 3, 2, 3, 2, "uniform", 0.1),
    (7, 2, 3, 4, 3, "softmax:2:2", 0.0),
    (3, 3, 3, 5, 2, "softmax:7:1", 0.5),
])
def test_verify_agrees_with_the_cli_on_random_garnets(cli, tmp_path, n, m, b, seed, delay, policy, alpha):
    expected = _cli_verify(cli, tmp_path, "--garnet", f"{n},{m},{b}", "--seed", str(seed), "--discount", "0.95",
                           "--delay", str(delay), "--policy", policy, "--alpha", repr(alpha))
    mdp = bpql.garnet(n, m, b, seed, gamma=0.95)
    result = bpql.verify(mdp, delay, policy=policy, alpha=alpha)
    _compare(expected, result.to_dict(), "verify", tolerance(1e-10))


def test_matrix_free_engine_agrees_with_the_cli(cli, tmp_path):
    expected = _cli_verify(cli, tmp_path, "--garnet", "6,2,3", "--seed", "9", "--discount", "0.9", "--delay", "3",
                           "--policy", "softmax:1:1", "--engine", "matrix-free")
    result = bpql.verify(bpql.garnet(6, 2, 3, 9, gamma=0.9), 3, policy="softmax:1:1", engine="matrix-free")
    assert result.engine == "matrix-free"
    _compare(expected, result.to_dict(), "verify", tolerance(1e-10))


def test_attributes_are_the_documents_quantities_without_copies():
    mdp = bpql.garnet(5, 3, 2, 11, gamma=0.9)
    result = bpql.verify(mdp, 2, policy="softmax:4:1", alpha=0.2)
    doc = result.to_dict()
    j, n, m = 5 * 3 ** 2, 5, 3
    shapes = {"stationary": (j,), "augmented_values": (j,), "augmented_q": (j, m), "beta_values": (n,),
              "beta_q_projected": (n, m), "beta_q_sampled": (n, m)}
    for name, shape in shapes.items():
        array = getattr(result, name)
        assert array.shape == shape, name
        assert not array.flags.writeable, name
        expected = np.array([[np.nan if x is None else x for x in row] if isinstance(row, list) else row
                             for row in doc[name]], dtype=float)
        np.testing.assert_array_equal(array, expected, err_msg=name)
    for name in ("residual_w_norm", "projection_w_error", "discount", "alpha", "irreducible", "augmented_states"):
        assert getattr(result, name) == doc[name], name
    assert result.contraction["modulus"] == doc["contraction"]["modulus"]
    # The arrays view the C++ result: the same memory on every access, alive after the result.
    stationary = result.stationary
    del result
    assert abs(stationary.sum() - 1.0) < 1e-12


def test_index_order_is_the_contracts():
    for n, m, d in [(3, 2, 0), (3, 2, 1), (2, 3, 2), (4, 2, 3)]:
        space = bpql.AugmentedSpace(n, m, d)
        assert space.size == n * m ** d
        k = 0
        for s in range(n):
            for actions in itertools.product(range(m), repeat=d):
                expected = s * m ** d + sum(a * m ** (d - i - 1) for i, a in enumerate(actions))
                assert space.index(s, actions) == expected == k
                assert space.decode(k) == (s, tuple(actions))
                k += 1
    with pytest.raises(ValueError, match="actions\\[1\\] = 5"):
        bpql.AugmentedSpace(3, 2, 2).index(0, (0, 5))
    with pytest.raises(ValueError, match="index 12"):
        bpql.AugmentedSpace(3, 2, 2).decode(12)


def test_belief_rows_are_products_of_the_pending_actions_transitions():
    mdp = bpql.garnet(4, 2, 3, 5)
    P = mdp.P
    for d in (0, 1, 2, 3):
        B = bpql.belief_matrix(mdp, d)
        space = bpql.AugmentedSpace(4, 2, d)
        assert B.shape == (space.size, 4)
        np.testing.assert_allclose(B.sum(axis=1), 1.0, atol=tolerance(1e-12))
        for k in range(space.size):
            s, actions = space.decode(k)
            row = np.eye(4)[s]
            for a in actions:
                row = row @ P[a]
            np.testing.assert_allclose(B[k], row, atol=tolerance(1e-14))


def _dense_chain(mdp, d, policy):
    """P-bar_pi built independently from the contract's definition."""
    space = bpql.AugmentedSpace(mdp.num_states, mdp.num_actions, d)
    P = mdp.P
    chain = np.zeros((space.size, space.size))
    for k in range(space.size):
        s, actions = space.decode(k)
        for a in range(mdp.num_actions):
            effective = actions[0] if d else a
            for s2 in range(mdp.num_states):
                window = (tuple(actions[1:]) + (a,)) if d else ()
                chain[k, space.index(s2, window)] += policy[k, a] * P[effective][s, s2]
    return chain


def test_operators_are_the_dense_chain_and_belief_matrix():
    mdp = bpql.garnet(5, 2, 3, 8)
    d = 2
    policy = bpql.softmax_policy(mdp, d, 3, 1.0)
    ops = bpql.operators(mdp, d, policy)
    chain = _dense_chain(mdp, d, policy)
    B = bpql.belief_matrix(mdp, d)
    rng = np.random.default_rng(0)
    x = rng.standard_normal(chain.shape[0])
    v = rng.standard_normal(5)
    np.testing.assert_allclose(ops.chain @ x, chain @ x, atol=tolerance(1e-12))
    np.testing.assert_allclose(ops.chain_T @ x, chain.T @ x, atol=tolerance(1e-12))
    np.testing.assert_allclose(ops.belief @ v, B @ v, atol=tolerance(1e-12))
    np.testing.assert_allclose(ops.belief_T @ x, B.T @ x, atol=tolerance(1e-12))
    # P-bar_pi 1 = 1 and B 1 = 1: both are stochastic.
    np.testing.assert_allclose(ops.chain @ np.ones(chain.shape[0]), 1.0, atol=tolerance(1e-12))
    np.testing.assert_allclose(ops.belief @ np.ones(5), 1.0, atol=tolerance(1e-12))
    # A user's own solver: the stationary law from scipy's eigensolver on chain_T.
    from scipy.sparse.linalg import eigs
    _, vectors = eigs(ops.chain_T, k=1, which="LM")
    rho = np.abs(vectors[:, 0].real)
    rho /= rho.sum()
    result = bpql.verify(mdp, d, policy=policy)
    np.testing.assert_allclose(rho, result.stationary, atol=tolerance(1e-8))


def test_delay_zero_is_the_plain_mdp():
    mdp = bpql.garnet(6, 3, 2, 4, gamma=0.9)
    policy = bpql.softmax_policy(mdp, 0, 2, 1.0)
    result = bpql.verify(mdp, 0, policy=policy)
    P, R = mdp.P, mdp.R
    P_pi = np.einsum("sa,ast->st", policy, P)
    r_pi = (policy * R).sum(axis=1)
    values = np.linalg.solve(np.eye(6) - 0.9 * P_pi, r_pi)
    np.testing.assert_allclose(result.augmented_values, values, atol=tolerance(1e-10))
    # With d = 0 the belief is the identity, so the beta values are the values themselves.
    np.testing.assert_allclose(result.beta_values, values, atol=tolerance(1e-10))
    assert result.contraction["modulus"] <= 0.9 + tolerance(1e-12)


def test_two_state_mdp_by_hand_dense_and_sparse_agree():
    P = np.array([[[0.9, 0.1], [0.2, 0.8]], [[0.1, 0.9], [0.7, 0.3]]])
    R = np.array([[1.0, 0.0], [0.0, 0.5]])
    dense = bpql.Mdp(P, R, 0.9)
    sparse = bpql.Mdp([scipy.sparse.csr_matrix(P[0]), scipy.sparse.csr_matrix(P[1])], R, 0.9)
    np.testing.assert_array_equal(dense.P, P)
    np.testing.assert_array_equal(sparse.P, P)
    np.testing.assert_array_equal(dense.R, R)
    for a in range(2):
        np.testing.assert_array_equal(dense.P_sparse[a].toarray(), P[a])
    a = bpql.verify(dense, 2, policy="uniform").to_dict()
    b = bpql.verify(sparse, 2, policy="uniform").to_dict()
    _compare(a, b, "two-state", 0.0)


def test_save_and_load_round_trip(tmp_path, cli):
    mdp = bpql.garnet(5, 2, 2, 3, gamma=0.8)
    path = tmp_path / "mdp.json"
    mdp.save(path)
    again = bpql.load_mdp(path)
    np.testing.assert_array_equal(again.P, mdp.P)
    np.testing.assert_array_equal(again.R, mdp.R)
    assert again.gamma == mdp.gamma
    # The CLI reads what Python wrote, and agrees with it.
    expected = _cli_verify(cli, tmp_path, "--mdp", str(path), "--delay", "1", "--policy", "uniform")
    _compare(expected, bpql.verify(again, 1, policy="uniform").to_dict(), "saved", tolerance(1e-10))


def test_user_policy_and_weights_arrays(tmp_path):
    mdp = bpql.toy("two-state")
    space = bpql.AugmentedSpace(2, 2, 1)
    policy = np.full((space.size, 2), 0.5)
    policy[space.index(0, (1,))] = [0.8, 0.2]
    uniform = np.full(space.size, 1.0 / space.size)
    by_array = bpql.verify(mdp, 1, policy=policy, weights=uniform)
    by_name = bpql.verify(mdp, 1, policy=policy, weights="uniform")
    np.testing.assert_array_equal(by_array.beta_values, by_name.beta_values)
    assert by_array.weights == "array"
    # The contraction can fail under uniform weights, never under the stationary ones.
    stationary = bpql.verify(mdp, 1, policy=policy)
    assert stationary.contraction["modulus"] <= mdp.gamma + tolerance(1e-12)


@pytest.mark.parametrize("P,R,gamma,message", [
    ([[[0.5, 0.4], [0.0, 1.0]]], [[0.0], [0.0]], 0.9, "bpql.Mdp: .*row \\(s=0, a=0\\) sums to 0.9"),
    ([[[1.5, -0.5], [0.0, 1.0]]], [[0.0], [0.0]], 0.9, "negative|-0.5"),
    ([[[1.0, 0.0], [0.0, 1.0]]], [[0.0], [np.nan]], 0.9, "reward"),
    ([[[1.0, 0.0], [0.0, 1.0]]], [[0.0], [0.0]], 1.0, "gamma|discount"),
    ([[[1.0, 0.0], [0.0, 1.0]]], [[0.0, 1.0], [0.0, 1.0]], 0.9, "R: expected shape"),
    ([[1.0, 0.0], [0.0, 1.0]], [[0.0], [0.0]], 0.9, "shape \\(m, n, n\\)"),
])
def test_bad_mdps_raise_value_error_naming_the_entry(P, R, gamma, message):
    with pytest.raises(ValueError, match=message):
        bpql.Mdp(np.array(P, dtype=float), np.array(R, dtype=float), gamma)


def test_malformed_sparse_matrices_raise_value_error_before_scipy_reads_them():
    """Issue 29: a CSR matrix whose indptr runs past its indices corrupted the heap inside
    scipy's sum_duplicates (SIGABRT about half the time). Run in a child, so that a crash is a
    failed test and not a dead test session; each case must end in one ValueError."""
    import subprocess
    import sys
    script = """
import numpy as np, scipy.sparse as sp, bpql
R = np.zeros((3, 2))
def csr():
    return sp.csr_matrix(np.eye(3))
cases = []
m = csr(); m.indptr[-1] = 1000; cases.append(("indptr past the end", m))
m = csr(); m.indptr[1] = 3; m.indptr[2] = 1; cases.append(("indptr decreasing", m))
m = csr(); m.indices[0] = 7; cases.append(("column outside", m))
m = sp.coo_matrix(np.eye(3)); m.row[0] = 9; cases.append(("coo row outside", m))
m = sp.csc_matrix(np.eye(3)); m.indptr[-1] = 50; cases.append(("csc indptr", m))
for name, bad in cases:
    for _ in range(20):
        try:
            bpql.Mdp([bad, sp.csr_matrix(np.eye(3))], R, 0.9)
        except ValueError as e:
            assert "P[0]: not a well-formed" in str(e), (name, str(e))
        else:
            raise SystemExit(name + ": accepted")
print("ok")
"""
    done = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True)
    assert done.returncode == 0 and done.stdout.strip() == "ok", (done.returncode, done.stdout, done.stderr)


def test_bad_requests_raise_value_error():
    mdp = bpql.toy("two-state")
    with pytest.raises(ValueError, match="policy: expected shape"):
        bpql.verify(mdp, 1, policy=np.full((3, 2), 0.5))
    bad = np.full((4, 2), 0.5)
    bad[2] = [0.7, 0.7]
    with pytest.raises(ValueError, match="policy"):
        bpql.verify(mdp, 1, policy=bad)
    with pytest.raises(ValueError, match="weights\\[1\\]"):
        bpql.verify(mdp, 1, weights=np.array([0.5, -0.5, 0.5, 0.5]))
    with pytest.raises(ValueError, match="3 weights for 4 augmented states"):
        bpql.verify(mdp, 1, weights=np.full(3, 1.0 / 3))
    with pytest.raises(ValueError, match="engine"):
        bpql.verify(mdp, 1, engine="quantum")
    with pytest.raises(ValueError, match="matrix-free"):
        bpql.verify(mdp, 0, engine="matrix-free")
    with pytest.raises(ValueError, match="policy"):
        bpql.verify(mdp, 1, policy="greedy")
    with pytest.raises(ValueError, match="alpha"):
        bpql.verify(mdp, 1, alpha=-1.0)
    with pytest.raises(ValueError, match="toy|two-state"):
        bpql.toy("no-such-toy")


def test_oversized_requests_raise_memory_error_before_allocating():
    mdp = bpql.garnet(50, 3, 5, 1)
    with pytest.raises(MemoryError, match="needs about"):
        bpql.verify(mdp, 14, policy="uniform", memory_limit="1G")
    with pytest.raises(MemoryError, match="needs about"):
        bpql.verify(mdp, 4, policy="uniform", memory_limit=1 << 20)


def test_help_explains_every_argument():
    doc = bpql.verify.__doc__
    for argument in ("mdp", "delay", "policy", "alpha", "weights", "engine", "memory_limit", "threads"):
        assert f"{argument}:" in doc, argument
    for name in bpql.__all__:
        assert getattr(bpql, name).__doc__, name


def test_concurrent_verifies_with_different_thread_counts_each_get_their_own():
    """Issue 30: the thread count was a process global, saved and restored around each call, so
    two Python threads verifying with 1 and 2 threads raced on it. A request's count is its own
    now: four threads at once (1, 2, 1, 2) give the sequential results, each reporting its count."""
    import threading
    mdp = bpql.garnet(30, 3, 4, 5, gamma=0.9)
    kwargs = dict(delay=5, policy="softmax:1:1", engine="matrix-free")
    sequential = {t: bpql.verify(mdp, threads=t, **kwargs) for t in (1, 2)}
    # Each count is reproducible on its own (the belief stream's sums are per part of the
    # observed states, fixed by the count); 1 and 2 threads differ in the last bits only.
    np.testing.assert_array_equal(bpql.verify(mdp, threads=2, **kwargs).beta_values, sequential[2].beta_values)
    np.testing.assert_allclose(sequential[1].beta_values, sequential[2].beta_values, rtol=1e-10, atol=0)
    results, errors = {}, []

    def run(k, t):
        try:
            results[k] = bpql.verify(mdp, threads=t, **kwargs)
        except Exception as e:  # pragma: no cover - reported below
            errors.append(e)

    workers = [threading.Thread(target=run, args=(k, 1 + k % 2)) for k in range(4)]
    for w in workers:
        w.start()
    for w in workers:
        w.join()
    assert not errors, errors
    for k in range(4):
        t = 1 + k % 2
        assert results[k].threads.startswith(f"{t} thread"), results[k].threads
        for name in ("stationary", "augmented_values", "beta_values", "beta_q_projected"):
            np.testing.assert_array_equal(getattr(results[k], name), getattr(sequential[t], name), err_msg=name)
