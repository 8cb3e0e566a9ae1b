"""Steps 1–2 of active critiques (:mod:`irldc_core.active`, docs/LIBRARY.md, "Active critiques, step by step"):
the Laplace posterior over θ around an MLIRLDC estimate, and the optimal action sets of its draws."""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from .likelihood import DEFAULT_L2, SlipTable, table_log_likelihood
from .mdp import TabularMDP
from .planning import soft_solve

TEMPER = 1.0
PRIOR_SCALE = 1.0
FD_STEP = 1e-4
BATCHED_MAX_STATES = 200      # policy iteration batched over the draws (dense n × n) up to this size


class Objective(NamedTuple):
    value: float            # J(θ)
    gradient: np.ndarray    # ∇J(θ), (m,)
    solution: object        # the SoftSolution at θ (warm start for the next)


def objective(mdp: TabularMDP, C, beta, theta, *, l2=DEFAULT_L2, warm=None, solver_tol=1e-12) -> Objective:
    """``J(θ) = Σ C log π_θ − (λ/2)‖θ‖²``, ``λ = l2 ΣC``, and its exact gradient (§3, §5).

    The objective :func:`irldc_core.likelihood.fit_table` maximises, before its scaling; ``C`` may
    be a :class:`~irldc_core.likelihood.SlipTable` (a teacher who slips, :mod:`irldc_core.feedback`).
    """
    theta = np.asarray(theta, dtype=float)
    lam = l2 * float(C.sum() if isinstance(C, SlipTable) else np.sum(C))
    sol = soft_solve(mdp, theta, beta, warm=warm, tol=solver_tol)
    L, g = table_log_likelihood(sol, C, beta)
    return Objective(L - 0.5 * lam * theta @ theta, g - lam * theta, sol)


def negative_hessian(mdp: TabularMDP, C, beta, theta, *, l2=DEFAULT_L2, warm=None, step=FD_STEP):
    """``H = −∇²J(θ)`` (m × m) by central differences of the exact gradient, symmetrised.

    ``2m`` gradient evaluations, each a soft-planning solve warm-started at ``θ``.
    """
    theta = np.asarray(theta, dtype=float)
    m = theta.size
    if warm is None:
        warm = objective(mdp, C, beta, theta, l2=l2).solution
    H = np.empty((m, m))
    for i in range(m):
        e = np.zeros(m)
        e[i] = step * max(1.0, abs(theta[i]))
        gp = objective(mdp, C, beta, theta + e, l2=l2, warm=warm).gradient
        gm = objective(mdp, C, beta, theta - e, l2=l2, warm=warm).gradient
        H[:, i] = -(gp - gm) / (2.0 * e[i])
    return 0.5 * (H + H.T)


class Posterior(NamedTuple):
    mean: np.ndarray            # θ̂ (m,)
    precision: np.ndarray       # the floored −∇²J(θ̂) (m, m)
    covariance: np.ndarray      # temper · precision⁻¹
    root: np.ndarray            # covariance = root @ root.T
    hessian: np.ndarray         # −∇²J(θ̂) as computed, before the floor

    def sample(self, rng, count):
        """``count`` draws θ_j (count, m)."""
        z = np.random.default_rng(rng).standard_normal((count, self.mean.size))
        return self.mean + z @ self.root.T


def gaussian(mean, covariance) -> Posterior:
    """A :class:`Posterior` ``N(mean, covariance)`` given directly (tests, hand-built priors)."""
    mean = np.asarray(mean, dtype=float)
    cov = np.asarray(covariance, dtype=float)
    return Posterior(mean, np.linalg.inv(cov), cov, np.linalg.cholesky(cov), np.linalg.inv(cov))


def laplace_posterior(mdp: TabularMDP, C, beta, theta, *, l2=DEFAULT_L2, warm=None, temper=TEMPER,
                      prior_scale=PRIOR_SCALE) -> Posterior:
    """``N(θ̂, temper · H⁻¹)`` around the estimate ``theta`` (step 1 of the module docstring)."""
    theta = np.asarray(theta, dtype=float)
    if not (temper > 0 and prior_scale > 0):
        raise ValueError(f"temper and prior_scale must be positive, got {temper}, {prior_scale}")
    H = negative_hessian(mdp, C, beta, theta, l2=l2, warm=warm)
    vals, vecs = np.linalg.eigh(H)
    vals = np.maximum(vals, 1.0 / prior_scale ** 2)
    precision = (vecs * vals) @ vecs.T
    root = vecs * np.sqrt(temper / vals)
    return Posterior(theta, precision, root @ root.T, root, H)


def optimal_sets(mdp: TabularMDP, thetas, *, start=None, rtol=1e-8, max_iter=100):
    """Boolean ``(J, n, k)``: the optimal actions (ties kept) of hard planning under each θ_j.

    Policy iteration (§8) batched over the draws: one dense ``n × n`` solve per draw and
    iteration (``BATCHED_MAX_STATES`` and below); larger maps take value iteration batched
    over the draws (:func:`_optimal_sets_by_value_iteration`: the dense solves would cost
    more than the sweeps there). ``start`` (n,) is a policy to start from (the greedy policy of the posterior
    mean: draws near it need one or two iterations; the immediate reward's argmax needs
    about as many as the map is wide). Ties as :func:`irldc_core.planning.optimal_action_sets`
    keeps them.
    """
    thetas = np.atleast_2d(np.asarray(thetas, dtype=float))
    n, k = mdp.n_states, mdp.n_actions
    R = np.einsum("sam,jm->jsa", mdp.features, thetas)
    if n > BATCHED_MAX_STATES:
        return _optimal_sets_by_value_iteration(mdp, R)
    J = len(thetas)
    if start is not None:
        start = np.asarray(start)
        if start.shape != (n,) or not np.issubdtype(start.dtype, np.integer) or start.min() < 0 or start.max() >= k:
            raise ValueError(f"start: expected {n} action indices in [0, {k}), got {start!r}")
    policy = R.argmax(axis=2) if start is None else np.tile(start.astype(np.int64), (J, 1))
    from . import _kernels               # numba: imported on first use, as planning imports it
    if _kernels.COMPILED:               # planning.hard_q's policy iteration, compiled, draw by draw
        P = mdp.P
        Q, done = _kernels.policy_iteration_many(P.indptr, P.indices, P.data, k, float(mdp.gamma),
                                                 np.ascontiguousarray(R), policy, int(max_iter))
        if done.all():
            return _ties(Q, rtol)
    Pd = mdp.dense_transitions()
    I_n = np.eye(n)
    rows = np.arange(n)
    Q = np.empty((J, n, k))
    todo = np.arange(J)                  # draws whose policy may still improve
    for _ in range(max_iter):
        pol = policy[todo]
        P_pi = Pd[rows[None, :], pol]                                            # (J', n, n)
        R_pi = np.take_along_axis(R[todo], pol[..., None], axis=2)[..., 0]       # (J', n)
        V = np.linalg.solve(I_n - mdp.gamma * P_pi, R_pi[..., None])[..., 0]
        Qt = R[todo] + mdp.gamma * (mdp.P @ V.T).T.reshape(len(todo), n, k)
        Q[todo] = Qt
        best = Qt.max(axis=2)
        scale = np.maximum(1.0, np.abs(best).max(axis=1))[:, None]     # planning.hard_q's rule
        current = np.take_along_axis(Qt, pol[..., None], axis=2)[..., 0]
        improve = best > current + 1e-10 * scale
        policy[todo] = np.where(improve, Qt.argmax(axis=2), pol)
        todo = todo[improve.any(axis=1)]
        if len(todo) == 0:
            break
    return _ties(Q, rtol)


def _ties(Q, rtol):
    """Boolean ``(J, n, k)``: :func:`irldc_core.planning.optimal_action_sets` of each ``Q[j]``."""
    best = Q.max(axis=2, keepdims=True)
    scale = np.maximum(1.0, np.abs(Q).max(axis=(1, 2)))[:, None, None]
    return Q >= best - rtol * scale


def _optimal_sets_by_value_iteration(mdp, R, rtol=1e-6, max_iter=100_000):
    """The optimal sets for large maps: value iteration for every draw at once, one sparse product
    ``P (nk × n) @ V (n × J)`` a sweep, until the Bellman residual bounds the error of Q* by
    ``γ/(1 − γ) · residual ≤ 1e-3 · rtol · scale``; actions within ``rtol · scale`` of the best are
    kept as ties (a far looser tolerance than the error, so rounding does not split a true tie)."""
    J, n, k = R.shape
    Rt = R.transpose(1, 2, 0).reshape(n * k, J)
    scale = max(1.0, float(np.abs(R).max()) / (1.0 - mdp.gamma))
    bound = 1e-3 * rtol * scale * (1.0 - mdp.gamma) / max(mdp.gamma, 1e-12)
    V = np.zeros((n, J))
    for _ in range(max_iter):
        Q = Rt + mdp.gamma * (mdp.P @ V)
        V_new = Q.reshape(n, k, J).max(axis=1)
        done = np.abs(V_new - V).max() <= bound
        V = V_new
        if done:
            break
    Q = (Rt + mdp.gamma * (mdp.P @ V)).reshape(n, k, J).transpose(2, 0, 1)
    return Q >= Q.max(axis=2, keepdims=True) - rtol * scale
