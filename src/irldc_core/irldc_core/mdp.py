"""Tabular MDP without reward (ALGORITHM.md §1).

Transitions are held as one CSR matrix ``P`` of shape ``(n*k, n)`` whose row
``s*k + a`` is ``T[s, a, :]``; a sweep of the Bellman recursion is then one
sparse product ``P @ X`` (STYLE.md: no dense ``n × k × n`` arrays, no loops
over actions). Features are ``(n, k, m)``; state-only features ``(n, m)`` are
broadcast over actions.
"""

from __future__ import annotations

import numpy as np
import scipy.sparse as sp

PROB_ATOL = 1e-8


class TabularMDP:
    """An MDP without reward: ``T``, ``φ``, ``γ`` and the start distribution ``μ0``.

    Parameters
    ----------
    transitions : array (n, k, n) or scipy.sparse (n*k, n)
        ``T[s, a, s'] = P(s' | s, a)``; sparse row ``s*k + a`` is ``P(. | s, a)``.
    features : array (n, k, m) or (n, m)
        ``φ(s, a)``; state-only features are broadcast over actions.
    gamma : float in [0, 1)
    start : array (n,), summing to one

    Every malformed input raises ``ValueError`` naming the array and, where it
    applies, the state and action.
    """

    def __init__(self, transitions, features, gamma, start):
        features = np.asarray(features, dtype=float)
        if features.ndim not in (2, 3):
            raise ValueError(f"features: expected shape (n, k, m) or (n, m), got {features.shape}")
        n = features.shape[0]
        P, k = _as_sparse_transitions(transitions, n)
        if features.ndim == 2:
            features = np.broadcast_to(features[:, None, :], (n, k, features.shape[1])).copy()
        elif features.shape[1] != k:
            raise ValueError(f"features: shape {features.shape} has {features.shape[1]} actions, transitions have {k}")
        _check_finite("features", features.reshape(n * k, -1), k)

        gamma = float(gamma)
        if not (0.0 <= gamma < 1.0) or not np.isfinite(gamma):
            raise ValueError(f"gamma: must be in [0, 1), got {gamma}")

        start = np.asarray(start, dtype=float)
        if start.shape != (n,):
            raise ValueError(f"start: expected shape ({n},), got {start.shape}")
        bad = np.flatnonzero(~np.isfinite(start) | (start < 0))
        if bad.size:
            raise ValueError(f"start: entry for state {bad[0]} is {start[bad[0]]} (must be finite and ≥ 0)")
        if abs(start.sum() - 1.0) > PROB_ATOL * max(1, n):
            raise ValueError(f"start: sums to {start.sum():.12g}, not 1")

        self.P = P
        self.features = features
        self.gamma = gamma
        self.start = start
        self.n_states, self.n_actions, self.n_features = features.shape
        self._dense = None

    def dense_transitions(self):
        """``T`` as a dense array (n, k, n), read-only and made once: for small problems (the dense
        solves of :mod:`irldc_core.planning` and :mod:`irldc_core.active`) and tests only."""
        if self._dense is None:
            n, k = self.n_states, self.n_actions
            self._dense = self.P.toarray().reshape(n, k, n)
            self._dense.flags.writeable = False
        return self._dense

    def reward(self, theta):
        """``R_θ(s, a) = θ · φ(s, a)`` as (n, k) (ALGORITHM.md §1)."""
        theta = np.asarray(theta, dtype=float)
        if theta.shape != (self.n_features,):
            raise ValueError(f"theta: expected shape ({self.n_features},), got {theta.shape}")
        return self.features @ theta

    def __repr__(self):
        return (f"TabularMDP(n_states={self.n_states}, n_actions={self.n_actions}, "
                f"n_features={self.n_features}, gamma={self.gamma}, nnz={self.P.nnz})")


def _as_sparse_transitions(transitions, n):
    if sp.issparse(transitions):
        P = sp.csr_matrix(transitions, dtype=float)
        if P.shape[1] != n or P.shape[0] % n:
            raise ValueError(f"transitions: sparse shape {P.shape} is not (n*k, n) with n={n}")
        k = P.shape[0] // n
    else:
        T = np.asarray(transitions, dtype=float)
        if T.ndim != 3 or T.shape[0] != n or T.shape[2] != n:
            raise ValueError(f"transitions: expected dense shape ({n}, k, {n}), got {T.shape}")
        k = T.shape[1]
        if not np.all(np.isfinite(T)):
            s, a, _ = np.argwhere(~np.isfinite(T))[0]
            raise ValueError(f"transitions: non-finite entry at state {s}, action {a}")
        P = sp.csr_matrix(T.reshape(n * k, n))
    if k < 1:
        raise ValueError("transitions: need at least one action")
    P.sum_duplicates()
    P.eliminate_zeros()
    data = P.data
    if not np.all(np.isfinite(data)):
        row = np.searchsorted(P.indptr, np.flatnonzero(~np.isfinite(data))[0], side="right") - 1
        raise ValueError(f"transitions: NaN or infinite entry at state {row // k}, action {row % k}")
    if np.any(data < 0):
        row = np.searchsorted(P.indptr, np.flatnonzero(data < 0)[0], side="right") - 1
        raise ValueError(f"transitions: negative probability at state {row // k}, action {row % k}")
    sums = np.asarray(P.sum(axis=1)).ravel()
    bad = np.flatnonzero(np.abs(sums - 1.0) > PROB_ATOL)
    if bad.size:
        row = bad[0]
        raise ValueError(f"transitions: P(.|s={row // k}, a={row % k}) sums to {sums[row]:.12g}, not 1")
    return P, k


def _check_finite(name, flat, k):
    bad = np.argwhere(~np.isfinite(flat))
    if bad.size:
        row = bad[0][0]
        raise ValueError(f"{name}: NaN or infinite entry at state {row // k}, action {row % k}")
