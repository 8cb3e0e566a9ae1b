"""Value sweeps of the §2 backup (ALGORITHM.md §2): the recursion as written, plain sweeps to a
residual, and Anderson-accelerated sweeps; used by :mod:`irldc_core.planning`.

**Which fixed point (project rule; refines ALGORITHM.md §2, "Warm-start from the previous solution").**
The Boltzmann backup is not a contraction for every β (Asadi & Littman 2017) and may have several fixed
points, attracting ones among them (measured on random 8×8–12×12 maps at random θ: about 1 solve in 250).
The project computes **the limit of the §2 sweeps (value iteration) from the start** — the warm start's
``V``, or 0 cold. Newton and the accelerated sweeps only accelerate it: they start once plain sweeps from
the start have brought the residual ``|B(V) − V|`` to ``SWEEP_UNTIL`` × ``max(1, |B(V)|)``, and their
answer is kept only if it lies within :func:`drift_bound` of that sweep iterate (where the sweeps, which
contract at about their measured rate, would end); else the sweeps go on to a tighter residual and
Newton tries again, down to the tolerance itself (docs/LIBRARY.md, "Which fixed point").
"""

from __future__ import annotations

import numpy as np

from .planning import SoftSolution

DRIFT = 2.0         # how many times the sweeps' own estimate of their distance to the limit Newton may lie away
# (4 let Newton take the other fixed point of GridWorld.random(100, 100, seed=1) at its true θ, 3.7 away)
FASTEST_RATE = 0.999
MIN_SWEEPS = 2       # sweeps before Newton even from a warm start: they measure the rate the bound uses


def until(mdp, R, beta, V, residual, max_sweeps, min_sweeps=MIN_SWEEPS):
    """Plain sweeps ``V ← B(V)`` from ``V`` until ``|B(V) − V| ≤ residual · max(1, |B(V)|)``, at least
    ``min_sweeps`` of them (so that the rate is measured): ``(V, sweeps, res, rate)`` with ``V`` the last
    iterate, ``res`` its residual and ``rate`` the residual's last ratio (γ when no sweep ran)."""
    from ._kernels import sweep_until
    n, k = R.shape
    P = mdp.P
    V = np.array(V, dtype=float)
    sweeps, res, rate = sweep_until(P.indptr, P.indices, P.data, k, float(mdp.gamma), float(beta),
                                    np.ascontiguousarray(R, dtype=float), V, float(residual), int(min_sweeps),
                                    int(max_sweeps), np.empty(n))
    return V, int(sweeps), float(res), float(rate)


def drift_bound(res, rate, gamma):
    """How far from a sweep iterate of residual ``res`` the sweeps' limit may lie, ``DRIFT`` times
    ``res / (1 − ρ)`` with ``ρ`` the measured rate (at least γ, at most ``FASTEST_RATE``)."""
    rho = min(max(rate, gamma), FASTEST_RATE)
    return DRIFT * res / (1.0 - rho)


def anderson_sweeps(mdp, R, beta, V, until, max_iter, memory=6):
    """Fused value sweeps ``V ← B(V)`` with Anderson acceleration (Walker & Ni 2011)
    until ``|B(V) − V| ≤ until``; returns ``(V, sweeps used)``.

    Plain sweeps shrink the residual by about γ each and much less near a
    near-degenerate fixed point; mixing the last ``memory`` iterates by least squares
    restores fast convergence. A mixed step that grows the residual restarts the history.
    """
    from ._kernels import soft_sweep      # numba: compiled (or loaded from cache) on first use

    n, k = R.shape
    P = mdp.P
    R = np.ascontiguousarray(R)
    Q, pi, none = np.zeros((n, k)), np.empty((n, k)), np.empty((n, k, 0))
    out = np.empty((n, 1))

    def backup(v):
        soft_sweep(P.indptr, P.indices, P.data, k, mdp.gamma, beta, R, none, v.reshape(n, 1), out, Q, none, pi, False)
        return out[:, 0].copy()

    dG, dF = [], []
    g_prev = f_prev = None
    best = np.inf
    for it in range(1, max_iter + 1):
        g = backup(V)
        f = g - V
        res = np.abs(f).max()
        if res <= until:
            return g, it
        if res > 10 * best:                   # the mixture went astray: restart from here
            dG.clear()
            dF.clear()
            g_prev = None
        best = min(best, res)
        if g_prev is not None:
            dG.append(g - g_prev)
            dF.append(f - f_prev)
            if len(dG) > memory:
                dG.pop(0)
                dF.pop(0)
        g_prev, f_prev = g, f
        if dF and memory:
            Fm = np.column_stack(dF)
            coef, *_ = np.linalg.lstsq(Fm, f, rcond=None)
            V = g - np.column_stack(dG) @ coef
        else:
            V = g
    return V, max_iter


def recursion(mdp, R, beta, V0, tol, max_iter, jacobian):
    """The §2 recursion as written: one fused pass over ``P`` advances ``[V | dV]``."""
    from ._kernels import soft_sweep

    n, k = R.shape
    m = mdp.n_features
    P = mdp.P
    X = np.zeros((n, 1 + m if jacobian else 1))
    if V0 is not None:
        X[:, 0] = V0
    X_out = np.empty_like(X)
    Q = np.full((n, k), np.inf)
    dQ = np.full((n, k, m), np.inf) if jacobian else np.empty((n, k, 0))
    pi = np.empty((n, k))
    R = np.ascontiguousarray(R)
    converged = False
    res = np.inf
    it = 0
    while it < max_iter:
        it += 1
        q_change, q_abs, dq_change, dq_abs = soft_sweep(
            P.indptr, P.indices, P.data, k, mdp.gamma, beta, R, mdp.features, X, X_out, Q, dQ, pi, jacobian)
        X, X_out = X_out, X
        res = q_change / max(1.0, q_abs)
        if jacobian:
            res = max(res, dq_change / max(1.0, dq_abs))
        if res <= tol:
            converged = True
            break
    log_pi = beta * Q - beta * Q.max(axis=1, keepdims=True)
    log_pi -= np.log(np.exp(log_pi).sum(axis=1, keepdims=True))
    return SoftSolution(Q, dQ if jacobian else None, pi, log_pi, X[:, 0].copy(), it, bool(converged), float(res))
