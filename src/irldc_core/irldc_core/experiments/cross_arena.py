"""The two-arena objective of the e-puck study's use (b) (paper §5.3; ALGORITHM.md §5, §12): demonstrations in
arena A on A's model, critiqued experience in arena B on B's, one θ maximising the §5 objective over both."""

from __future__ import annotations

import math

import numpy as np
import scipy.optimize as so

from ..feedback import DEFAULT_XI, DEMO_WEIGHT, dc_weight_table, pair_weights
from ..framework import IRLDCLearner
from ..likelihood import (DEFAULT_BETA, DEFAULT_L2, DEFAULT_RESTARTS, FitResult, best_of_starts, mlirl,
                          restart_starts, table_log_likelihood, weight_table)
from ..planning import soft_solve


def cross_arena_objective(parts, theta, beta, warm=None):
    """``(L, ∇L, solutions)`` of ``Σ_i Σ C_i log π_θ^{(i)}`` over ``parts = [(mdp_i, C_i (n_i, k))]``.

    One θ, one soft solve per MDP (§2); each term is the §3/§5 weighted log-likelihood of that
    arena's pairs, so the gradient is the sum of the per-arena exact gradients.
    """
    L, g, sols = 0.0, np.zeros(len(theta)), []
    for i, (mdp, C) in enumerate(parts):
        sol = soft_solve(mdp, theta, beta, warm=None if warm is None else warm[i])
        Li, gi = table_log_likelihood(sol, C, beta)
        L, g = L + Li, g + gi
        sols.append(sol)
    return L, g, sols


def cross_arena_fit(parts, beta=DEFAULT_BETA, theta0=None, *, restarts=DEFAULT_RESTARTS, seed=0, l2=DEFAULT_L2,
                    max_iter=200, tol=1e-7, bound=100.0):
    """θ maximising :func:`cross_arena_objective` ``− (l2/2) ΣC ‖θ‖²`` (L-BFGS-B from ``theta0`` and
    ``restarts`` random starts, keeping the best objective, as :func:`irldc_core.likelihood.fit_table`)."""
    m = parts[0][0].n_features
    theta0 = np.zeros(m) if theta0 is None else np.asarray(theta0, dtype=float)
    total = float(sum(C.sum() for _, C in parts))
    if total == 0.0:
        return theta0.copy()
    lam, scale = l2 * total, 1.0 / total

    def fit(start, _warm):
        cache = {"sols": None}

        def neg(theta):
            L, g, cache["sols"] = cross_arena_objective(parts, theta, beta, cache["sols"])
            return -(L - 0.5 * lam * theta @ theta) * scale, -(g - lam * theta) * scale

        res = so.minimize(neg, start, jac=True, method="L-BFGS-B", bounds=[(-bound, bound)] * m,
                          options={"maxiter": max_iter, "ftol": tol * 1e-2, "gtol": tol})
        return FitResult(res.x, math.nan, float(-res.fun / scale), int(res.nfev), int(res.nit), bool(res.success),
                         0.0, None)

    data = np.concatenate([np.ravel(C) for _, C in parts])
    return best_of_starts(fit, theta0, restart_starts(data, m, restarts, seed)).theta


def cross_arena_parts(mdp_demo, demos, mdp_teach, experience, critiques, epsilon=0.0, xi=DEFAULT_XI,
                      demo_weight=DEMO_WEIGHT):
    """The weight tables of (b): A's demonstrations, B's critiqued experience ``D_L`` and critiques ``F``.

    B's pairs get the §5 weights (enhanced, ``π_T`` from B's critiques). No critique is ever given in
    A, so ``π_T`` is uniform there and every demonstration pair carries ``demo_weight / k`` (§5 with
    ``U ≡ 0``, and the demonstration weight of :mod:`irldc_core.feedback`).
    """
    k = mdp_demo.n_actions
    demos = np.asarray(demos, dtype=np.int64).reshape(-1, 2)
    C_demo = weight_table(demos, pair_weights(np.ones(len(demos), bool), demo_weight), mdp_demo.n_states, k) / k
    C_teach, _ = dc_weight_table(experience, critiques, mdp_teach.n_states, mdp_teach.n_actions, epsilon, xi)
    return [(mdp_demo, C_demo), (mdp_teach, C_teach)]


class CrossArenaLearner(IRLDCLearner):
    """IRLDC taught in one arena with demonstrations from another (Table 4 (b)).

    ``start`` fits MLIRL on the other arena's ``demos`` on its MDP; every ``update`` maximises the
    two-arena §5 objective (:func:`cross_arena_parts`) warm-started at the previous θ.
    """

    name = "IRLDC, demonstrations from another arena"

    def __init__(self, mdp, demo_mdp, demos, **kwargs):
        super().__init__(mdp, **kwargs)
        self.demo_mdp, self.foreign_demos = demo_mdp, np.asarray(demos, dtype=np.int64).reshape(-1, 2)

    def start(self, demos):
        if len(demos):
            raise ValueError("CrossArenaLearner: the demonstrations come from the other arena (pass none here)")
        self.theta = (mlirl(self.demo_mdp, self.foreign_demos, self.beta, **self.fit_options).theta
                      if len(self.foreign_demos) else np.zeros(self.mdp.n_features))
        self._plan()

    def update(self, demos, experience, critiques):
        parts = cross_arena_parts(self.demo_mdp, self.foreign_demos, self.mdp, experience, critiques,
                                  self.epsilon, self.xi, self.demo_weight)
        self.theta = cross_arena_fit(parts, self.beta, self.theta, **self.fit_options)
        self._plan()
