"""Compiled kernels of the §2 sweeps and of the defined-fixed-point solve (ALGORITHM.md §2; the rule in
:mod:`irldc_core.sweeps`, "Which fixed point"): the lean value backup, plain sweeps to a residual, and the
whole rule for a dense map in one call. Re-exported by :mod:`irldc_core._kernels` (whose
:func:`~irldc_core._kernels.njit` falls back to plain Python)."""

from __future__ import annotations

import numpy as np

from ._kernels import newton_dense, njit


@njit(cache=True, nogil=True)
def _value_backup(indptr, indices, data, k, gamma, beta, R, V, q, BV):
    """``BV = B(V)`` alone (§2: ``Q = R + γ P V``, ``B(V) = Σ_a π(a) Q(a)`` with the Boltzmann ``π``), without
    storing ``Q``, ``π`` or ``log π``; ``q`` is a scratch row of ``k``. Per state ``B(V) = q_max + Σ_a e_a
    (q_a − q_max) / Σ_a e_a`` with ``e_a = exp(β (q_a − q_max))``: the greedy action's ``e`` is 1 without an
    exponential, one division a state (the sweeps' cost is the gather and the exponentials). Returns
    ``(max |V − BV|, max |BV|)``, NaN if any entry is."""
    n = V.shape[0]
    res = 0.0
    size = 0.0
    seen = 0.0
    for s in range(n):
        qmax = -np.inf
        best = 0
        for a in range(k):
            row = s * k + a
            acc = 0.0
            for p in range(indptr[row], indptr[row + 1]):
                acc += data[p] * V[indices[p]]
            qa = R[s, a] + gamma * acc
            q[a] = qa
            if qa > qmax:
                qmax = qa
                best = a
        Z = 1.0
        lift = 0.0
        for a in range(k):
            if a != best:
                d = q[a] - qmax
                e = np.exp(beta * d)
                Z += e
                lift += e * d
        v = qmax + lift / Z
        BV[s] = v
        d = abs(V[s] - v)
        seen += d                       # NaN if any d is: checked once, after the loop
        if d > res:
            res = d
        if abs(v) > size:
            size = abs(v)
    if seen != seen:
        return seen, seen
    return res, size


@njit(cache=True, nogil=True)
def sweep_until(indptr, indices, data, k, gamma, beta, R, V, until, min_sweeps, max_sweeps, BV):
    """Plain sweeps ``V ← B(V)`` in place (:func:`_value_backup`) until ``max|B(V) − V| ≤ until ·
    max(1, max|B(V)|)`` (after at least ``min_sweeps``) or ``max_sweeps``; ``V`` ends as the last iterate,
    ``BV`` as its backup. Returns ``(sweeps, residual, rate)``: ``rate`` is the residual's last ratio
    (``gamma`` if no sweep ran)."""
    q = np.empty(k)
    rate = gamma
    prev = np.inf
    sweeps = 0
    while True:
        res, size = _value_backup(indptr, indices, data, k, gamma, beta, R, V, q, BV)
        if sweeps > 0 and prev > 0.0:
            rate = res / prev
        if res != res or (res <= until * max(1.0, size) and sweeps >= min_sweeps) or sweeps >= max_sweeps:
            return sweeps, res, rate
        V[:] = BV
        prev = res
        sweeps += 1


@njit(cache=True, nogil=True)
def solve_dense(indptr, indices, data, k, gamma, beta, R, V0, LUt, piv, tol, max_iter, slack, Phi, jacobian,
                near, far, min_sweeps, max_sweeps, drift, fastest):
    """:func:`irldc_core.planning._newton` for a dense map in one compiled call: the sweeps before Newton
    (:func:`sweep_until`, to ``near`` · |V|, on to ``far`` unless the start was that near already), Newton
    (:func:`newton_dense`, from the warm factors ``LUt``, ``piv`` each time), its answer kept within the drift
    bound ``drift · res / (1 − ρ)`` (ρ the sweeps' rate, at least γ, at most ``fastest``) of the sweep
    iterate, else sweeps to a residual a hundred times smaller and Newton again (:mod:`irldc_core.sweeps`,
    "Which fixed point"). The same rule, without the per-call overhead of numpy and scipy (about half the
    cost of a warm solve on the 10 × 10 grid).

    Returns :func:`newton_dense`'s tuple with ``iterations`` counting the sweeps too; ``converged`` False
    when a Newton step failed: the caller then solves on the general path.
    """
    V = V0.copy()
    BV = np.empty(V.shape[0])
    swept, res, rate = sweep_until(indptr, indices, data, k, gamma, beta, R, V, near, min_sweeps, max_sweeps, BV)
    total = swept
    residual = near if swept <= min_sweeps else far
    capped = total >= max_sweeps
    while True:
        if res > max(residual, tol) * max(1.0, np.abs(V).max()) and not capped:
            used, res, rate = sweep_until(indptr, indices, data, k, gamma, beta, R, V, max(residual, tol),
                                          min_sweeps, max_sweeps, BV)
            total += used
            capped = used >= max_sweeps
        out = newton_dense(indptr, indices, data, k, gamma, beta, R, V, LUt, piv, tol, max_iter, slack, Phi,
                           jacobian)
        if not out[0]:
            return out
        rho = min(max(rate, gamma), fastest)
        if residual <= tol or capped or np.abs(out[6] - V).max() <= drift * res / (1.0 - rho):
            return (out[0], out[1] + total) + out[2:]
        residual *= 1e-2
