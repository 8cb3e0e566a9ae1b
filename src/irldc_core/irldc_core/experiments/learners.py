"""Learners of the studies that add one thing to irldc_core's: restarted fits.

The MLIRLDC objective ``L_DC`` (ALGORITHM.md §5) is not concave in θ. From
the stage-1 θ (or θ = 0) L-BFGS can settle in a poor local maximum and stay
there, since every update warm-starts from the last θ; one such run at A5
kept a normalised score of 0.20 for 300 critiques while a fit of the same
data from almost any other start reached an objective 77 nats higher and a
score of 0.997. ALGORITHM.md §3 welcomes any optimiser on the same exact
gradient that reaches a higher likelihood, so each update here fits from the
warm start *and* from ``restarts`` random starts ``θ0 ~ N(0, σ² I)``
(``σ = RESTART_SCALE``, the size of the fitted θ on this grid; larger starts
drive the soft Bellman solve into slow, saturated regimes) and keeps the fit
with the highest objective. ``restarts=0`` is irldc_core's learner
unchanged.
"""

from __future__ import annotations

import numpy as np

from ..baselines import FilteringLearner, mlirl_extra_optimal
from ..feedback import mlirldc
from ..framework import IRLDCLearner
from ..likelihood import mlirl
from ..planning import soft_solve


RESTART_SCALE = 0.3


def best_fit(fit, theta_warm, n_features, restarts, rng):
    """The highest-objective :class:`~irldc_core.likelihood.FitResult` of ``fit(theta0)``
    over the warm start and ``restarts`` draws of ``N(0, σ² I)``."""
    best = fit(theta_warm)
    for _ in range(restarts):
        other = fit(RESTART_SCALE * rng.normal(size=n_features))
        if other.objective > best.objective:
            best = other
    return best


class RestartingIRLDCLearner(IRLDCLearner):
    """:class:`~irldc_core.framework.IRLDCLearner` whose MLIRLDC updates also try random starts."""

    def __init__(self, mdp, *, restarts=1, rng=None, **options):
        super().__init__(mdp, **options)
        self.restarts = int(restarts)
        self.rng = np.random.default_rng(rng)

    def update(self, demos, experience, critiques):
        pairs = np.concatenate([demos, experience]) if self.use_experience else demos

        def fit(theta0):
            return mlirldc(self.mdp, pairs, critiques, self.beta, self.epsilon, theta0, xi=self.xi,
                           enhance=self.enhance, full_output=True, **self.fit_options)

        self.theta = best_fit(fit, self.theta, self.mdp.n_features, self.restarts, self.rng).theta
        self._plan()


class RestartingFilteringLearner(FilteringLearner):
    """Demonstration filtering (§9) with the same restarted fits, for a like-for-like comparison."""

    def __init__(self, mdp, *, restarts=1, rng=None, **options):
        super().__init__(mdp, **options)
        self.restarts = int(restarts)
        self.rng = np.random.default_rng(rng)

    def _fit(self, pairs):
        if len(pairs):
            def fit(theta0):
                return mlirl(self.mdp, pairs, self.beta, theta0, full_output=True, **self.fit_options)
            self.theta = best_fit(fit, self.theta, self.mdp.n_features, self.restarts, self.rng).theta
        self._sol = soft_solve(self.mdp, self.theta, self.beta, jacobian=False)


def extra_optimal_fit(mdp, demos, extra, beta, theta_warm, restarts, rng):
    """θ of MLIRL on ``demos`` plus ``extra`` optimal pairs (§9), with restarted fits."""
    pairs = np.concatenate([np.asarray(demos).reshape(-1, 2), np.asarray(extra).reshape(-1, 2)])
    if len(pairs) == 0:
        return np.zeros(mdp.n_features)
    if restarts == 0:
        return mlirl_extra_optimal(mdp, demos, extra, beta, theta_warm)

    def fit(theta0):
        return mlirl(mdp, pairs, beta, theta0, full_output=True)
    return best_fit(fit, theta_warm, mdp.n_features, restarts, rng).theta
