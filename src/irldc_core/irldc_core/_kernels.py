"""Compiled inner loops (numba): the fused soft-value sweep and the dense Newton solve of
ALGORITHM.md §2.

One pass over the CSR rows of ``P`` computes, per state, ``Q = R + γ P V``,
``dQ = φ + γ P dV``, the max-shifted Boltzmann policy, ``V = Σ π Q`` and
``dV = Σ w dQ`` with ``w = π (1 + β (Q − V))`` — no temporaries of shape
``(n, k, m)``, so a sweep moves little more than the matrix and the arrays it
must read and write.

:func:`newton_dense` is :func:`irldc_core.planning._newton_local` for maps small
enough for a dense Jacobian, in one compiled call: the backup, the factorisation
of ``J = I − γ W P`` (LAPACK ``getrf`` through numba's own binding) and the guarded
step, then the Jacobian solve for ``dV``. On the 10 × 10 grid the Python version
spends most of a solve in per-call overhead of numpy and scipy (about 3 ms a
solve, of which the LU itself is a tenth), which is what this removes.

numba is an optional accelerator: without it (or with a broken install) the sweep
runs as plain Python — the same numbers, much slower on large maps — the dense
Newton solve takes the scipy path of :mod:`irldc_core.planning` (:data:`COMPILED`
says which), and a one-line warning says what to install.
"""

from __future__ import annotations

import warnings

import numpy as np

try:
    from numba import njit
except ImportError as exc:
    warnings.warn(f"numba is not available ({exc}): the fused sweeps run as plain Python, much slower on "
                  "large maps; install it with `pip install numba` (or `apt install python3-numba`)",
                  RuntimeWarning, stacklevel=2)

    def njit(*_args, **_options):
        return lambda function: function

try:
    from numba import types
    from numba.np.linalg import F_INT_nptype, _LAPACK       # numba's own LAPACK binding (cacheable)
    _getrf = _LAPACK().numba_xxgetrf(types.float64)
    _KIND_DOUBLE = ord("d")
    PIVOT_DTYPE = F_INT_nptype
    COMPILED = True         # newton_dense can run; else planning keeps its scipy path
except Exception:  # noqa: BLE001 -- no numba, or a numba without this binding: the scipy path is exact too
    PIVOT_DTYPE = np.int32
    COMPILED = False


@njit(cache=True, nogil=True)
def soft_sweep(indptr, indices, data, k, gamma, beta, R, Phi, X, X_out, Q, dQ, pi, jacobian):
    """One Jacobi sweep of §2 from ``X = [V | dV]`` into ``X_out``.

    ``Q (n, k)``, ``dQ (n, k, m)`` hold the previous sweep's values on entry and this
    sweep's on return; ``pi (n, k)`` is written. Returns the largest changes of ``Q`` and
    ``dQ`` and their largest magnitudes (for the relative convergence test).
    """
    n = X.shape[0]
    m1 = X.shape[1] if jacobian else 1
    acc = np.empty((k, m1))
    dq_change = 0.0
    q_change = 0.0
    q_abs = 0.0
    dq_abs = 0.0
    for s in range(n):
        for a in range(k):
            row = s * k + a
            for c in range(m1):
                acc[a, c] = 0.0
            for p in range(indptr[row], indptr[row + 1]):
                j = indices[p]
                w = data[p]
                for c in range(m1):
                    acc[a, c] += w * X[j, c]
        qmax = -np.inf
        for a in range(k):
            q = R[s, a] + gamma * acc[a, 0]
            d = abs(q - Q[s, a])
            if d > q_change:
                q_change = d
            if abs(q) > q_abs:
                q_abs = abs(q)
            Q[s, a] = q
            if q > qmax:
                qmax = q
        Z = 0.0
        for a in range(k):
            e = np.exp(beta * (Q[s, a] - qmax))
            pi[s, a] = e
            Z += e
        V = 0.0
        for a in range(k):
            pi[s, a] /= Z
            V += pi[s, a] * Q[s, a]
        X_out[s, 0] = V
        if jacobian:
            for c in range(1, m1):
                dv = 0.0
                for a in range(k):
                    dq = Phi[s, a, c - 1] + gamma * acc[a, c]
                    d = abs(dq - dQ[s, a, c - 1])
                    if d > dq_change:
                        dq_change = d
                    if abs(dq) > dq_abs:
                        dq_abs = abs(dq)
                    dQ[s, a, c - 1] = dq
                    dv += pi[s, a] * (1.0 + beta * (Q[s, a] - V)) * dq
                X_out[s, c] = dv
    return q_change, q_abs, dq_change, dq_abs


@njit(cache=True, nogil=True)
def _tally(res, size, d, v):
    """The running ``(max |V − BV|, max |BV|)`` of a backup with one more state's ``d = |V − BV|`` and ``v = BV``
    (NaN wins, so that a NaN anywhere shows)."""
    if d > res or d != d:
        res = d
    if abs(v) > size or v != v:
        size = abs(v)
    return res, size


@njit(cache=True, nogil=True)
def _q_row(indptr, indices, data, k, gamma, R, V, s, q):
    """``q[a] = R[s, a] + γ Σ_s' P[s, a, s'] V[s']`` for the ``k`` actions of state ``s``; returns max q."""
    qmax = -np.inf
    for a in range(k):
        row = s * k + a
        acc = 0.0
        for p in range(indptr[row], indptr[row + 1]):
            acc += data[p] * V[indices[p]]
        q[a] = R[s, a] + gamma * acc
        if q[a] > qmax:
            qmax = q[a]
    return qmax


@njit(cache=True, nogil=True)
def _soft_backup(indptr, indices, data, k, gamma, beta, R, V, Q, pi, log_pi, BV):
    """``Q = R + γ P V``, the max-shifted Boltzmann ``π``, ``log π`` and ``BV = Σ π Q`` into the
    given arrays (:func:`irldc_core.planning._backup`); returns ``(max |V − BV|, max |BV|)``,
    NaN if any entry is."""
    n = V.shape[0]
    res = 0.0
    size = 0.0
    for s in range(n):
        zmax = beta * _q_row(indptr, indices, data, k, gamma, R, V, s, Q[s])
        Z = 0.0
        for a in range(k):
            z = beta * Q[s, a] - zmax
            e = np.exp(z)
            pi[s, a] = e
            log_pi[s, a] = z
            Z += e
        lz = np.log(Z)
        v = 0.0
        for a in range(k):
            pi[s, a] /= Z
            log_pi[s, a] -= lz
            v += pi[s, a] * Q[s, a]
        BV[s] = v
        res, size = _tally(res, size, abs(V[s] - v), v)
    return res, size


# Compile-time constants of the compiled kernels (numba freezes globals; change them here, not at run time).
SHORTEST_STEP = 1.0 / 8    # a fresh Newton step is halved at most three times
CHORD_CONTRACTION = 0.5    # a chord step (stale factors) must shrink the residual at least this much


@njit(cache=True, nogil=True)
def step_verdict(fresh, res_n, res, best, slack):
    """The rule of a trial Newton step ``V − t J⁻¹ F(V)`` with residual ``res_n``, shared by
    :func:`irldc_core.planning._newton_local` and :func:`newton_dense`: ``1`` accept it, ``0``
    halve ``t`` and try again, ``−1`` give it up. A chord step (``fresh`` False: factors of an
    earlier point) is accepted only if it shrinks the residual ``res`` by :data:`CHORD_CONTRACTION`,
    and never halved; a fresh step when its residual is finite and below ``slack`` × the best seen
    (far from the solution Newton behaves like policy iteration, the residual may grow first)."""
    if not fresh:
        return 1 if res_n <= CHORD_CONTRACTION * res else -1
    if np.isfinite(res_n) and res_n < slack * best:
        return 1
    return 0


@njit(cache=True, nogil=True)
def _finite(x):
    for v in x.ravel():
        if not np.isfinite(v):
            return False
    return True


@njit(cache=True, nogil=True)
def _factor_jacobian(indptr, indices, data, k, gamma, beta, Q, pi, BV, LUt, piv):
    """LU factors of ``J = I − γ W P``, ``W = π (1 + β (Q − BV))``, into ``LUt`` (``Jᵀ`` in C order,
    i.e. ``J`` in LAPACK's column order) and ``piv``; returns ``(ok, W)``, ``ok`` False when
    LAPACK finds ``J`` singular."""
    n = LUt.shape[0]
    W = np.empty((n, k))
    LUt[:, :] = 0.0
    for s in range(n):
        LUt[s, s] = 1.0
        for a in range(k):
            w = pi[s, a] * (1.0 + beta * (Q[s, a] - BV[s]))
            W[s, a] = w
            row = s * k + a
            for p in range(indptr[row], indptr[row + 1]):
                LUt[indices[p], s] -= gamma * w * data[p]
    info = _getrf(_KIND_DOUBLE, n, n, LUt.ctypes, n, piv.ctypes)
    return info == 0, W


@njit(cache=True, nogil=True)
def _fresh_factors(indptr, indices, data, k, gamma, beta, Q, pi, BV, LUt, piv, own):
    """:func:`_factor_jacobian` into arrays of this call's own (allocated on first need, so the
    warm start's factors are never overwritten); returns ``(ok, W, LUt, piv)``."""
    if not own:
        n = Q.shape[0]
        LUt, piv = np.empty((n, n)), np.empty(n, piv.dtype)
    ok, W = _factor_jacobian(indptr, indices, data, k, gamma, beta, Q, pi, BV, LUt, piv)
    return ok, W, LUt, piv


@njit(cache=True, nogil=True)
def _lu_solve(LUt, piv, b):
    """``x = J⁻¹ b`` (``b`` (n,)) from the factors of :func:`_factor_jacobian`: LAPACK's row
    interchanges, then the unit-lower and the upper triangle by columns (contiguous in ``LUt``)."""
    n = b.shape[0]
    x = b.copy()
    for i in range(n):
        p = piv[i] - 1
        if p != i:
            t = x[i]
            x[i] = x[p]
            x[p] = t
    for j in range(n):
        xj = x[j]
        if xj != 0.0:
            col = LUt[j]
            for i in range(j + 1, n):
                x[i] -= col[i] * xj
    for j in range(n - 1, -1, -1):
        x[j] /= LUt[j, j]
        xj = x[j]
        if xj != 0.0:
            col = LUt[j]
            for i in range(j):
                x[i] -= col[i] * xj
    return x


@njit(cache=True, nogil=True)
def _lu_solve_many(LUt, piv, B):
    """``X = J⁻¹ B`` for the columns of ``B`` (n, m) at once, in place: :func:`_lu_solve`'s steps with each
    column of the factors read once for all right-hand sides."""
    n, m = B.shape
    for i in range(n):
        p = piv[i] - 1
        if p != i:
            for c in range(m):
                t = B[i, c]
                B[i, c] = B[p, c]
                B[p, c] = t
    for j in range(n):
        col = LUt[j]
        for i in range(j + 1, n):
            f = col[i]
            if f != 0.0:
                for c in range(m):
                    B[i, c] -= f * B[j, c]
    for j in range(n - 1, -1, -1):
        d = LUt[j, j]
        for c in range(m):
            B[j, c] /= d
        col = LUt[j]
        for i in range(j):
            f = col[i]
            if f != 0.0:
                for c in range(m):
                    B[i, c] -= f * B[j, c]
    return B


@njit(cache=True, nogil=True)
def newton_dense(indptr, indices, data, k, gamma, beta, R, V0, LUt, piv, tol, max_iter, slack, Phi, jacobian):
    """Newton on ``F(V) = V − B(V)`` from ``V0`` with ``J = I − γ W P`` dense, then (``jacobian``)
    ``dV`` from ``(I − γ W P) dV = W Φ`` and ``dQ = Φ + γ P dV`` (§2).

    :func:`irldc_core.planning._newton_local` in one compiled call. ``LUt``, ``piv`` hold the LU
    factors of the Jacobian of a nearby problem (the warm start's; ``LUt`` of shape ``(0, 0)``
    for none); they serve chord steps ``V ← V − J_old⁻¹ F(V)`` while each halves the residual;
    otherwise ``J`` is factorised at the current point and the step halved (up to three times)
    until the residual is finite and below ``slack`` × the best seen. ``dV`` takes a fresh
    factorisation at the solution, as the dense Python path does. The warm factors are never
    written to (a solution may be the warm start of several solves, e.g. a Hessian's columns).

    Returns ``(converged, iterations, residual, Q, pi, log_pi, BV, dQ, LUt, piv, factorisations)``
    with the last factors (for the next warm start) and the number of factorisations made. ``converged`` is False when a step fails or ``max_iter``
    steps do not reach ``tol · max(1, |BV|)``: the caller then runs the general solver of
    :mod:`irldc_core.planning` from the start.
    """
    n = V0.shape[0]
    m = Phi.shape[2]
    V = V0.copy()
    Q, pi, log_pi, BV = np.empty((n, k)), np.empty((n, k)), np.empty((n, k)), np.empty(n)
    Qn, pin, log_pin, BVn = np.empty((n, k)), np.empty((n, k)), np.empty((n, k)), np.empty(n)
    dQ = np.empty((n, k, m if jacobian else 0))
    have = LUt.shape[0] == n
    own = False                                     # the warm factors are read, never overwritten
    made = 0                                        # factorisations in this call
    fresh = False
    res, size = _soft_backup(indptr, indices, data, k, gamma, beta, R, V, Q, pi, log_pi, BV)
    best = res
    it = 0
    while not res <= tol * max(1.0, size):
        if it >= max_iter:
            return False, it, res, Q, pi, log_pi, BV, dQ, LUt, piv, made
        if not have:
            ok, _, LUt, piv = _fresh_factors(indptr, indices, data, k, gamma, beta, Q, pi, BV, LUt, piv, own)
            own = True
            made += 1
            if not ok:
                return False, it, res, Q, pi, log_pi, BV, dQ, LUt[:0, :0], piv, made
            have, fresh = True, True
        step = _lu_solve(LUt, piv, V - BV)
        accepted = False
        if _finite(step):
            t = 1.0
            while t >= SHORTEST_STEP:
                Vn = V - t * step
                res_n, size_n = _soft_backup(indptr, indices, data, k, gamma, beta, R, Vn, Qn, pin, log_pin, BVn)
                verdict = step_verdict(fresh, res_n, res, best, slack)
                if verdict != 0:
                    accepted = verdict > 0
                    break
                t *= 0.5
        if not accepted:
            if fresh:
                return False, it, res, Q, pi, log_pi, BV, dQ, LUt, piv, made
            have = False                            # stale factors: retry with fresh ones
            continue
        it += 1
        V, res, size = Vn, res_n, size_n
        Q, Qn, pi, pin, log_pi, log_pin, BV, BVn = Qn, Q, pin, pi, log_pin, log_pi, BVn, BV
        best = min(best, res)
        fresh = False
    if jacobian:
        ok, W, LUt, piv = _fresh_factors(indptr, indices, data, k, gamma, beta, Q, pi, BV, LUt, piv, own)
        own = True
        made += 1
        if not ok:
            return False, it, res, Q, pi, log_pi, BV, dQ, LUt[:0, :0], piv, made
        dV = np.empty((n, m))
        for s in range(n):
            for c in range(m):
                acc = 0.0
                for a in range(k):
                    acc += W[s, a] * Phi[s, a, c]
                dV[s, c] = acc
        _lu_solve_many(LUt, piv, dV)
        if not _finite(dV):
            return False, it, res, Q, pi, log_pi, BV, dQ, LUt, piv, made
        for s in range(n):
            for a in range(k):
                row = s * k + a
                for c in range(m):
                    acc = 0.0
                    for p in range(indptr[row], indptr[row + 1]):
                        acc += data[p] * dV[indices[p], c]
                    dQ[s, a, c] = Phi[s, a, c] + gamma * acc
    return True, it, res, Q, pi, log_pi, BV, dQ, LUt, piv, made


from ._kernels_hard import policy_iteration, policy_iteration_many, query_value_iteration  # noqa: E402,F401
from ._kernels_sweep import _value_backup, solve_dense, sweep_until  # noqa: E402,F401
