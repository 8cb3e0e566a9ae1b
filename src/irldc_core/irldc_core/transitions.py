"""The transition model from logged triplets (ALGORITHM.md §7).

    T̂[s,a,·] = (count[s,a,·] + α · prior[s,a,·]) / (count[s,a] + α)

``prior`` keeps pairs never tried well-defined: a self-loop by default, or the
nominal motion of the domain. The result is a CSR matrix ``(n*k, n)``, ready for
:class:`~irldc_core.mdp.TabularMDP`.
"""

from __future__ import annotations

import os

import numpy as np
import scipy.sparse as sp


def estimate_transitions(triplets, n_states, n_actions, *, alpha=0.1, prior=None):
    """``T̂`` from ``triplets (N, 3)`` of ``(state, action, next_state)``.

    ``prior``: ``None`` (self-loops), an ``(n,k)`` array of nominal next states, or a
    sparse/dense ``(n*k, n)`` distribution.
    """
    if alpha <= 0:
        raise ValueError(f"alpha: must be positive, got {alpha}")
    n, k = n_states, n_actions
    trip = np.asarray(triplets)
    trip = np.zeros((0, 3), dtype=np.int64) if trip.size == 0 else trip
    if trip.ndim != 2 or trip.shape[1] != 3:
        raise ValueError(f"triplets: expected shape (N, 3) of (state, action, next_state), got {trip.shape}")
    trip = trip.astype(np.int64)
    for col, limit, what in ((0, n, "state"), (1, k, "action"), (2, n, "next_state")):
        bad = np.flatnonzero((trip[:, col] < 0) | (trip[:, col] >= limit))
        if bad.size:
            raise ValueError(f"triplets: row {bad[0]} has {what} {trip[bad[0], col]}, outside 0..{limit - 1}")
    counts = sp.csr_matrix((np.ones(len(trip)), (trip[:, 0] * k + trip[:, 1], trip[:, 2])), shape=(n * k, n))
    if prior is None:
        prior_m = sp.csr_matrix((np.ones(n * k), (np.arange(n * k), np.repeat(np.arange(n), k))), shape=(n * k, n))
    else:
        p = prior
        if not sp.issparse(p) and np.asarray(p).shape == (n, k):
            nxt = np.asarray(p, dtype=np.int64).ravel()
            prior_m = sp.csr_matrix((np.ones(n * k), (np.arange(n * k), nxt)), shape=(n * k, n))
        else:
            prior_m = sp.csr_matrix(p if sp.issparse(p) else np.asarray(p, dtype=float).reshape(n * k, n))
        sums = np.asarray(prior_m.sum(axis=1)).ravel()
        if np.any(np.abs(sums - 1) > 1e-8):
            raise ValueError("prior: every row must be a probability distribution")
    row_counts = np.asarray(counts.sum(axis=1)).ravel()
    scale = sp.diags(1.0 / (row_counts + alpha))
    T = scale @ (counts + alpha * prior_m)
    return sp.csr_matrix(T)


def count_triplets(triplets, n_states, n_actions):
    """``(n, k)`` how often each (state, action) was tried: for coverage reports."""
    trip = np.asarray(triplets, dtype=np.int64).reshape(-1, 3)
    return np.bincount(trip[:, 0] * n_actions + trip[:, 1], minlength=n_states * n_actions).reshape(n_states, n_actions)


def logged_lines(path):
    """The lines of a ``state,action,next_state`` log that are not comments or blank (triplets, or anything else the
    file holds); 0 if there is no file, ValueError if it is not a regular one: a log holding any is never started
    over (collect_transitions, irldc-session)."""
    from .limits import open_regular
    try:
        fd, _ = open_regular(path)          # a FIFO is never waited on: ValueError "not a regular file"
    except FileNotFoundError:
        return 0
    with os.fdopen(fd, "rb") as f:
        return sum(1 for line in f if line.strip() and not line.startswith(b"#"))
