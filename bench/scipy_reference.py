#!/usr/bin/env python3
"""The obvious scipy approach to the exact BPQL quantities, for side-by-side timing.

Builds the belief matrix B (j x n) and the augmented chain P-bar (j x j) as scipy.sparse
matrices, then solves for the stationary distribution, the augmented values and the beta
values with scipy's sparse iterative solvers (GMRES), as a user would write it. The MDP and
the policy come from the same generators as `bpql` through its files (bpql-mdp/1 and
bpql-policy/1), so both tools solve the same problem.

usage: scipy_reference.py MDP.json POLICY.json DELAY  -> prints one JSON line of timings
"""
import json
import resource
import sys
import time

import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spla


def load(mdp_path, policy_path, d):
    mdp = json.load(open(mdp_path))
    n, m, gamma = mdp["num_states"], mdp["num_actions"], mdp["discount"]
    t = np.array(mdp["transitions"], dtype=float)
    P = [sp.csr_matrix((t[t[:, 1] == a, 3], (t[t[:, 1] == a, 0].astype(int), t[t[:, 1] == a, 2].astype(int))),
                       shape=(n, n)) for a in range(m)]
    R = np.array(mdp["rewards"], dtype=float)
    pol = json.load(open(policy_path))
    pi = np.array(pol["probabilities"], dtype=float)
    return n, m, gamma, P, R, pi


def main():
    mdp_path, policy_path, d = sys.argv[1], sys.argv[2], int(sys.argv[3])
    t0 = time.perf_counter()
    n, m, gamma, P, R, pi = load(mdp_path, policy_path, d)
    W = m ** d
    j = n * W
    t_load = time.perf_counter() - t0

    t0 = time.perf_counter()
    # Belief matrix: B_k = [B_{k-1} P_a for each appended action a], rows in index order.
    B = sp.identity(n, format="csr")
    for _ in range(d):
        blocks = [B @ P[a] for a in range(m)]
        # interleave: new row index = old_row * m + a
        stacked = sp.vstack(blocks, format="csr")
        order = np.arange(B.shape[0] * m).reshape(m, B.shape[0]).T.reshape(-1)
        B = stacked[order]
    # Augmented chain: (s, a1, rest) -> (s', rest*m + a) with pi(a|.) P_{a1}(s, s').
    rows, cols, vals = [], [], []
    idx = np.arange(j)
    s_of, w_of = idx // W, idx % W
    lead = W // m
    a1_of = w_of // lead
    rest_of = w_of % lead
    for a1 in range(m):
        Pa = P[a1].tocoo()
        sel = np.nonzero(a1_of == a1)[0]
        for k in range(Pa.nnz):
            s, s2, p = Pa.row[k], Pa.col[k], Pa.data[k]
            src = sel[s_of[sel] == s]
            for a in range(m):
                rows.append(src)
                cols.append(s2 * W + rest_of[src] * m + a)
                vals.append(p * pi[src, a])
    Pbar = sp.csr_matrix((np.concatenate(vals), (np.concatenate(rows), np.concatenate(cols))), shape=(j, j))
    Rbar = B @ R
    r_pi = (pi * Rbar).sum(axis=1)
    t_build = time.perf_counter() - t0

    t0 = time.perf_counter()
    # Stationary distribution: GMRES on (I - P^T + 11^T/j) rho = 1/j.
    ones = np.ones(j)
    A_st = spla.LinearOperator((j, j), matvec=lambda x: x - Pbar.T @ x + ones * (x.sum() / j), dtype=float)
    rho, info_st = spla.gmres(A_st, ones / j, tol=1e-10, atol=0.0, restart=50, maxiter=1000)
    rho = np.maximum(rho, 0)
    rho /= rho.sum()
    t_stationary = time.perf_counter() - t0

    t0 = time.perf_counter()
    A_v = sp.identity(j, format="csr") - gamma * Pbar
    V, info_v = spla.gmres(A_v, r_pi, tol=1e-10, atol=0.0, restart=50, maxiter=1000)
    t_values = time.perf_counter() - t0

    t0 = time.perf_counter()
    D = sp.diags(rho)
    G = (B.T @ D @ B).toarray()
    Gp = np.linalg.pinv(G)
    M = Gp @ (B.T @ D @ (Pbar @ B)).toarray()
    c = Gp @ (B.T @ (rho * r_pi))
    Vb = np.linalg.solve(np.eye(n) - gamma * M, c)
    t_beta = time.perf_counter() - t0
    peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss * 1024
    print(json.dumps({"j": j, "load_s": t_load, "build_s": t_build, "stationary_s": t_stationary,
                      "values_s": t_values, "beta_values_s": t_beta,
                      "solve_s": t_stationary + t_values + t_beta,
                      "total_s": t_build + t_stationary + t_values + t_beta, "peak_bytes": peak,
                      "gmres_info": [int(info_st), int(info_v)], "beta_values": Vb.tolist()}))


if __name__ == "__main__":
    main()
