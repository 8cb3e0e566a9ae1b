"""The baselines the paper compares against (ALGORITHM.md §9).

* :func:`mlirl_extra_optimal` — standard MLIRL on ``D_T`` plus extra optimal pairs.
* :class:`PolicyCombinationLearner` — Advise-style policy from critiques
  (Griffith et al., NeurIPS 2013) combined with MLIRL's Boltzmann policy on ``D_T``:
  ``π_F(a|s) ∝ C^Δ / (C^Δ + (1 − C)^Δ)``, ``Δ = #good − #bad``, ``π ∝ π_D · π_F``.
* :class:`FilteringLearner` — MLIRL on ``D_T`` without the pairs critiqued bad, and
  no learner experience.

The learners follow the interface of :mod:`irldc_core.framework`.
"""

from __future__ import annotations

import numpy as np

from .evaluation import greedy_policy
from .likelihood import DEFAULT_BETA, mlirl
from .planning import soft_solve


def mlirl_extra_optimal(mdp, demos, extra, beta=DEFAULT_BETA, theta0=None, **options):
    """MLIRL on ``demos`` plus the ``extra (N, 2)`` optimal demonstration pairs."""
    pairs = np.concatenate([np.asarray(demos, dtype=np.int64).reshape(-1, 2),
                            np.asarray(extra, dtype=np.int64).reshape(-1, 2)])
    if len(pairs) == 0:
        return np.zeros(mdp.n_features)
    return mlirl(mdp, pairs, beta, theta0, **options).theta


def advise_policy(critiques, n_states, n_actions, consistency=0.95):
    """``π_F (n, k)`` from ``Δ = #good − #bad`` per pair (Griffith et al. 2013)."""
    if not 0.5 < consistency < 1.0:
        raise ValueError(f"consistency: must be in (0.5, 1), got {consistency}")
    delta = np.zeros((n_states, n_actions))
    c = np.asarray(critiques, dtype=np.int64).reshape(-1, 3)
    np.add.at(delta, (c[:, 0], c[:, 1]), c[:, 2])
    C = consistency
    # C^Δ / (C^Δ + (1−C)^Δ) = 1 / (1 + ((1−C)/C)^Δ): a logistic in Δ, overflow-safe.
    score = 1.0 / (1.0 + np.exp(delta * np.log((1.0 - C) / C)))
    return score / score.sum(axis=1, keepdims=True)


class PolicyCombinationLearner:
    """``π ∝ π_D · π_F``: MLIRL's Boltzmann policy on ``D_T`` times the Advise policy."""

    name = "policy combination"

    def __init__(self, mdp, *, beta=DEFAULT_BETA, consistency=0.95, **fit_options):
        self.mdp, self.beta, self.consistency, self.fit_options = mdp, beta, consistency, fit_options
        self.theta = np.zeros(mdp.n_features)

    def start(self, demos):
        self.theta = (mlirl(self.mdp, demos, self.beta, **self.fit_options).theta if len(demos)
                      else np.zeros(self.mdp.n_features))
        sol = soft_solve(self.mdp, self.theta, self.beta, jacobian=False)
        self.pi_D = sol.pi
        self._set(np.full_like(self.pi_D, 1.0 / self.mdp.n_actions))

    def _set(self, pi_F):
        combined = self.pi_D * pi_F
        self.pi = combined / combined.sum(axis=1, keepdims=True)

    def update(self, demos, experience, critiques):
        self._set(advise_policy(critiques, self.mdp.n_states, self.mdp.n_actions, self.consistency))

    def act_policy(self):
        return self.pi

    def greedy_q(self):
        return self.pi

    def eval_policy(self):
        return self.pi.argmax(axis=1)


class FilteringLearner:
    """MLIRL on ``D_T`` with the critiqued-bad pairs removed; no learner experience."""

    name = "demonstration filtering"

    def __init__(self, mdp, *, beta=DEFAULT_BETA, **fit_options):
        self.mdp, self.beta, self.fit_options = mdp, beta, fit_options
        self.theta = np.zeros(mdp.n_features)

    def start(self, demos):
        self._fit(np.asarray(demos, dtype=np.int64).reshape(-1, 2))

    def _fit(self, pairs):
        if len(pairs):
            self.theta = mlirl(self.mdp, pairs, self.beta, self.theta, **self.fit_options).theta
        self._sol = soft_solve(self.mdp, self.theta, self.beta, jacobian=False)

    def update(self, demos, experience, critiques):
        n, k = self.mdp.n_states, self.mdp.n_actions
        net = np.zeros((n, k))
        c = np.asarray(critiques, dtype=np.int64).reshape(-1, 3)
        np.add.at(net, (c[:, 0], c[:, 1]), c[:, 2])
        demos = np.asarray(demos, dtype=np.int64).reshape(-1, 2)
        self._fit(demos[net[demos[:, 0], demos[:, 1]] >= 0])

    def act_policy(self):
        return self._sol.pi

    def greedy_q(self):
        return self._sol.Q

    def eval_policy(self):
        return greedy_policy(self.mdp, self.theta)
