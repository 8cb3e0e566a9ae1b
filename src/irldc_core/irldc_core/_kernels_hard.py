"""Compiled kernels of hard planning (ALGORITHM.md §8) and the active rule's query sweeps: policy
iteration for one reward or many, and the value iteration of the active rule's steering. Re-exported by
:mod:`irldc_core._kernels` (whose :func:`~irldc_core._kernels.njit` falls back to plain Python)."""

from __future__ import annotations

import numpy as np

from ._kernels import PIVOT_DTYPE, _lu_solve, njit

try:
    from ._kernels import _KIND_DOUBLE, _getrf      # only with numba's LAPACK binding (_kernels.COMPILED)
except ImportError:
    pass

@njit(cache=True, nogil=True)
def _q_of(indptr, indices, data, k, gamma, R, V, Q):
    """``Q = R + γ P V`` into ``Q (n, k)``."""
    n = Q.shape[0]
    for s in range(n):
        for a in range(k):
            row = s * k + a
            acc = 0.0
            for p in range(indptr[row], indptr[row + 1]):
                acc += data[p] * V[indices[p]]
            Q[s, a] = R[s, a] + gamma * acc


@njit(cache=True, nogil=True)
def policy_iteration(indptr, indices, data, k, gamma, R, policy, max_iter):
    """Hard planning (§8) by policy iteration from ``policy (n,)``, dense exact evaluations
    ``(I − γ P_π) V = R_π``; :func:`irldc_core.planning.hard_q`'s rule: an action is replaced only by
    one better beyond ``1e-10 · max(1, max_s |max_a Q|)`` (no cycling on ties), the greedy choice
    the lowest index among the best. Returns ``(Q, policy, converged)``; ``converged`` is False
    when ``max_iter`` improvements were not enough or an evaluation was singular."""
    n = R.shape[0]
    policy = policy.copy()
    LUt = np.empty((n, n))
    piv = np.empty(n, PIVOT_DTYPE)
    Q = np.empty((n, k))
    r = np.empty(n)
    best = np.empty(n)
    for _ in range(max_iter):
        LUt[:, :] = 0.0
        for s in range(n):
            LUt[s, s] = 1.0
            a = policy[s]
            r[s] = R[s, a]
            row = s * k + a
            for p in range(indptr[row], indptr[row + 1]):
                LUt[indices[p], s] -= gamma * data[p]
        if _getrf(_KIND_DOUBLE, n, n, LUt.ctypes, n, piv.ctypes) != 0:
            return Q, policy, False
        V = _lu_solve(LUt, piv, r)
        _q_of(indptr, indices, data, k, gamma, R, V, Q)
        scale = 1.0
        for s in range(n):
            best[s] = Q[s].max()
            if abs(best[s]) > scale:
                scale = abs(best[s])
        changed = False
        for s in range(n):
            if best[s] > Q[s, policy[s]] + 1e-10 * scale:
                policy[s] = np.argmax(Q[s])
                changed = True
        if not changed:
            return Q, policy, True
    return Q, policy, False


@njit(cache=True, nogil=True)
def policy_iteration_many(indptr, indices, data, k, gamma, R, start, max_iter):
    """:func:`policy_iteration` for each reward ``R[j] (n, k)`` from the policy ``start[j]``;
    returns ``(Q (J, n, k), converged (J,))``."""
    J, n, _ = R.shape
    Q = np.empty((J, n, k))
    ok = np.empty(J, np.bool_)
    for j in range(J):
        Qj, _, done = policy_iteration(indptr, indices, data, k, gamma, R[j], start[j], max_iter)
        Q[j] = Qj
        ok[j] = done
    return Q, ok


@njit(cache=True, nogil=True)
def query_value_iteration(indptr, indices, data, k, info, discount, V, ends, start, bound, max_iter):
    """``U = I + γ_q P V``, ``V = max_a U`` with ``V(s) = Σ μ0 V`` at the states ``ends`` (n,) bool,
    swept until ``max |ΔV| ≤ bound`` or ``max_iter`` sweeps (:func:`irldc_core.active.steer`);
    returns ``(U, V)``."""
    n = info.shape[0]
    U = np.empty((n, k))
    V = V.copy()
    V_new = np.empty(n)
    for _ in range(max_iter):
        _q_of(indptr, indices, data, k, discount, info, V, U)
        for s in range(n):
            V_new[s] = U[s].max()
        restart = 0.0
        for s in range(n):
            restart += start[s] * V_new[s]
        change = 0.0
        for s in range(n):
            if ends[s]:
                V_new[s] = restart
            d = abs(V_new[s] - V[s])
            if d > change or d != d:        # NaN never converges, as numpy's max propagates it
                change = d
        V[:] = V_new
        if change <= bound:
            break
    return U, V
