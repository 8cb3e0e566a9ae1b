"""The (weighted) demonstration likelihood and MLIRL (ALGORITHM.md §3, §5).

    L(θ)  = Σ_i w_i log π_θ(a_i | s_i)
    ∇L(θ) = β Σ_i w_i ( dQ(s_i, a_i) − Σ_b π_θ(b | s_i) dQ(s_i, b) )

Pairs enter only through the weight table ``C[s, a] = Σ_{i: (s_i,a_i)=(s,a)} w_i``,
so the gradient is one contraction ``β Σ_{s,a} (C − c_s π) dQ`` with
``c_s = Σ_a C[s, a]``: the cost does not grow with the number of pairs.

The optimiser is L-BFGS (scipy) on the exact gradient by default; plain
gradient ascent, the paper's choice, is ``method="gradient"``. A weak
Gaussian prior ``(l2 / 2) · Σ_i w_i · ‖θ‖²`` **(project rule)** keeps the
maximiser finite when the data are separable (otherwise ``‖θ‖ → ∞``, as only
``β θ`` matters); it scales with the total weight so that multiplying every
weight by a constant — a uniform ``π_T`` in MLIRLDC — leaves ``θ̂`` unchanged.
"""

from __future__ import annotations

import time
from typing import NamedTuple

import numpy as np
import scipy.optimize as so

from .mdp import TabularMDP
from .planning import SoftSolution, soft_solve

DEFAULT_BETA = 5.0
DEFAULT_L2 = 1e-3


class FitResult(NamedTuple):
    theta: np.ndarray          # (m,)
    log_likelihood: float      # L(θ̂), the weighted sum, without the prior
    objective: float           # L(θ̂) − prior
    n_evals: int               # soft-planning solves used
    iterations: int            # optimiser iterations
    converged: bool
    seconds: float
    solution: SoftSolution     # soft planning at θ̂ (Q, dQ, π, ...)


def validate_pairs(pairs, n_states, n_actions, name="pairs"):
    """Integer (N, 2) array of in-range (state, action) pairs, or ValueError naming the row."""
    arr = np.asarray(pairs)
    if arr.size == 0:
        return np.zeros((0, 2), dtype=np.int64)
    if arr.ndim != 2 or arr.shape[1] != 2:
        raise ValueError(f"{name}: expected shape (N, 2) of (state, action), got {arr.shape}")
    if not np.issubdtype(arr.dtype, np.integer):
        if not np.all(np.isfinite(arr)) or np.any(arr != np.round(arr)):
            raise ValueError(f"{name}: states and actions must be integers")
    arr = arr.astype(np.int64)
    _check_range(arr[:, 0], n_states, name, "state")
    _check_range(arr[:, 1], n_actions, name, "action")
    return arr


def _check_range(col, limit, name, what):
    bad = np.flatnonzero((col < 0) | (col >= limit))
    if bad.size:
        raise ValueError(f"{name}: row {bad[0]} has {what} {col[bad[0]]}, outside 0..{limit - 1}")


def weight_table(pairs, weights, n_states, n_actions):
    """``C (n, k)``: the summed weight of every (state, action) pair."""
    pairs = validate_pairs(pairs, n_states, n_actions)
    if weights is None:
        weights = np.ones(len(pairs))
    weights = np.asarray(weights, dtype=float)
    if weights.shape != (len(pairs),):
        raise ValueError(f"weights: expected shape ({len(pairs)},), got {weights.shape}")
    if not np.all(np.isfinite(weights)) or np.any(weights < 0):
        raise ValueError("weights: must be finite and non-negative")
    flat = np.bincount(pairs[:, 0] * n_actions + pairs[:, 1], weights=weights, minlength=n_states * n_actions)
    return flat.reshape(n_states, n_actions)


def table_log_likelihood(sol: SoftSolution, C, beta, gradient=True):
    """``L`` and ``∇L`` from a soft solution and a weight table ``C (n, k)`` (§3)."""
    L = float(np.sum(C * sol.log_pi))
    if not gradient:
        return L, None
    G = C - C.sum(axis=1, keepdims=True) * sol.pi
    grad = beta * np.einsum("sa,sam->m", G, sol.dQ)
    return L, grad


def log_likelihood(mdp: TabularMDP, theta, pairs, weights, beta, **options):
    """``(L, grad)``: the weighted log-likelihood of ``pairs (N, 2)`` and its exact gradient (§3, §5)."""
    C = weight_table(pairs, weights, mdp.n_states, mdp.n_actions)
    sol = soft_solve(mdp, theta, beta, **options)
    return table_log_likelihood(sol, C, beta)


def fit_table(mdp: TabularMDP, C, beta, theta0=None, *, method="lbfgs", l2=DEFAULT_L2,
              max_iter=200, tol=1e-7, lr=0.01, bound=100.0, solver_tol=1e-10, warm=None) -> FitResult:
    """Maximise ``Σ C log π_θ − (l2/2) ΣC ‖θ‖²`` over θ, warm-starting every solve.

    ``method``: ``"lbfgs"`` (L-BFGS-B within ``±bound``) or ``"gradient"`` (plain ascent, rate ``lr``).
    ``warm``: a :class:`SoftSolution` near ``theta0`` (e.g. the previous fit's ``solution``)
    to start the first planning solve from.
    """
    beta = float(beta)
    m = mdp.n_features
    theta0 = np.zeros(m) if theta0 is None else np.asarray(theta0, dtype=float).copy()
    if theta0.shape != (m,) or not np.all(np.isfinite(theta0)):
        raise ValueError(f"theta0: expected {m} finite weights, got {theta0!r}")
    total = float(C.sum())
    lam = l2 * total
    t0 = time.perf_counter()
    cache = {"sol": warm, "evals": 0}

    def evaluate(theta):
        sol = soft_solve(mdp, theta, beta, warm=cache["sol"], tol=solver_tol)
        cache["sol"] = sol
        cache["evals"] += 1
        L, g = table_log_likelihood(sol, C, beta)
        return L, g, sol

    if total == 0.0:
        L, _, sol = evaluate(theta0)
        return FitResult(theta0, L, L, cache["evals"], 0, True, time.perf_counter() - t0, sol)

    if method == "lbfgs":
        scale = 1.0 / total   # keeps the objective O(1) whatever the data size

        def neg(theta):
            L, g, _ = evaluate(theta)
            obj = L - 0.5 * lam * theta @ theta
            return -obj * scale, -(g - lam * theta) * scale

        res = so.minimize(neg, theta0, jac=True, method="L-BFGS-B", bounds=[(-bound, bound)] * m,
                          options={"maxiter": max_iter, "ftol": tol * 1e-2, "gtol": tol})
        theta, iterations, converged = res.x, int(res.nit), bool(res.success)
    elif method == "gradient":
        theta = theta0
        converged = False
        for iterations in range(1, max_iter + 1):
            _, g, _ = evaluate(theta)
            step = lr * (g - lam * theta) / total
            theta = np.clip(theta + step, -bound, bound)
            if np.abs(step).max() <= tol * max(1.0, np.abs(theta).max()):
                converged = True
                break
    else:
        raise ValueError(f"method: expected 'lbfgs' or 'gradient', got {method!r}")
    L, _, sol = evaluate(theta)
    return FitResult(theta, L, L - 0.5 * lam * theta @ theta, cache["evals"], iterations, converged,
                     time.perf_counter() - t0, sol)


def mlirl(mdp: TabularMDP, pairs, beta, theta0=None, *, weights=None, full_output=False, **options):
    """MLIRL (§3): θ maximising the likelihood of demonstration ``pairs (N, 2)``.

    Options go to :func:`fit_table` (``method``, ``l2``, ``max_iter``, ``tol``, ``lr``).
    ``full_output=True`` returns the :class:`FitResult` instead of θ.
    """
    C = weight_table(pairs, weights, mdp.n_states, mdp.n_actions)
    result = fit_table(mdp, C, beta, theta0, **options)
    return result if full_output else result.theta
