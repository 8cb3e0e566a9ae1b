"""Compiled inner loops (numba): the fused soft-value sweep of ALGORITHM.md §2.

One pass over the CSR rows of ``P`` computes, per state, ``Q = R + γ P V``,
``dQ = φ + γ P dV``, the max-shifted Boltzmann policy, ``V = Σ π Q`` and
``dV = Σ w dQ`` with ``w = π (1 + β (Q − V))`` — no temporaries of shape
``(n, k, m)``, so a sweep moves little more than the matrix and the arrays it
must read and write.

numba is an optional accelerator: without it (or with a broken install) the same
loops run as plain Python — the same numbers, much slower on large maps — and a
one-line warning says what to install.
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
