"""Boltzmann ("soft") planning with gradients, and hard planning for evaluation.

ALGORITHM.md §2 (after Babeş-Vroman et al., ICML 2011, "MLIRL"): for reward
``R_θ = θ · φ`` and inverse temperature ``β``

    Q(s,a) = R_θ(s,a) + γ Σ_s' T[s,a,s'] V(s')
    π(a|s) = exp(β Q(s,a)) / Σ_b exp(β Q(s,b))
    V(s)   = Σ_a π(a|s) Q(s,a)

and its Jacobian ``dQ = ∂Q/∂θ`` from the differentiated recursion. Writing
``w(s,a) = π(a|s) (1 + β (Q(s,a) − V(s)))`` the §2 recursion for ``dV`` is
``dV(s) = Σ_a w(s,a) dQ(s,a)``: substituting ``dπ`` and using ``Σ_a π Q = V``.
So at the fixed point ``(I − γ W P) dV = W Φ`` — a linear system with the
very matrix that is the Jacobian of the soft Bellman residual in ``V``.

Two solvers for the same fixed point:

* ``method="newton"`` (default): Newton's method on ``F(V) = V − B(V)``,
  with ``J = I − γ W P`` factorised once per iteration (dense LU for small
  ``n``, sparse LU otherwise). It converges quadratically, warm starts from a
  previous ``V``, and the factorisation at the solution gives ``dV`` exactly.
  A Newton step that does not shrink the residual is replaced by a plain
  sweep (the soft backup is not a non-expansion for every β — Asadi &
  Littman, ICML 2017 — so both are guarded by an iteration cap).
* ``method="sweep"``: the §2 recursion as written: ``[V | dV]`` advanced
  together by one sparse product per iteration until the relative change of
  ``Q`` and ``dQ`` is below ``tol``.

On maps of up to ``DENSE_MAX_STATES`` states the whole solve runs compiled
(:func:`irldc_core._kernels.solve_dense`: the sweeps before Newton, Newton and the drift bound of
:func:`_newton`), its Newton (:func:`irldc_core._kernels.newton_dense`, when numba is there: the same
guarded steps, the step rule shared as :func:`irldc_core._kernels.step_verdict`,
chord steps also on the warm start's LU factors, :class:`~irldc_core.planning_compiled.DenseFactors`); a
compiled solve that gives up hands over to the general path below, from the
start. :func:`hard_q` likewise (:func:`irldc_core._kernels.policy_iteration`).

Non-convergence within ``max_iter`` is reported (``converged=False`` and a
``ConvergenceWarning``), never looped on.
"""

from __future__ import annotations

import warnings
from typing import NamedTuple, Optional

import numpy as np
import scipy.linalg as sla
import scipy.sparse as sp
import scipy.sparse.linalg as spla

from .mdp import TabularMDP

DENSE_MAX_STATES = 800
# Plain sweeps before Newton (irldc_core.sweeps, "Which fixed point"): to SWEEP_UNTIL·|V| from a start
# farther than SWEEP_NEAR·|V| from its fixed point: cold, or on a map of up to DENSE_MAX_STATES states (a
# warm start on a larger map sweeps to SWEEP_NEAR: where the sweeps contract slowly, 1e-5 made the cold fit
# on 100×100, whose L-BFGS steps start warm but far, 230 s against 30 s).
# At 1e-3 Newton still ended at another, near-degenerate fixed point 0.54 from the sweeps' on one map of
# test/core/test_fixed_point.py; at 1e-5 on none.
SWEEP_UNTIL = 1e-5
SWEEP_NEAR = 1e-3
MAX_SWEEPS = 20_000
NEWTON_TRIES = 40
NONMONOTONE = 100.0
# Iterative refinement of dV on a reused sparse factorisation goes on only while each step gains two digits;
# slower, a fresh factorisation costs less (50×50 default update 0.22 → 0.18 s, 100×100 1.7 → 1.6 s; at 0.1
# the refinement ran about ten solves a Jacobian).
REFINE_CONTRACTION = 0.01
# The sparse LU's fill-reducing ordering: minimum degree on the pattern of Aᵀ + A (a map's Jacobian is
# near-symmetric in pattern), pivoting off the diagonal only below 1 % of the column's largest entry (full
# partial pivoting undoes the ordering: 5 M entries of fill instead of 0.4 M on 100×100 in the saturated
# regime). On the 100×100 grid: 40 % less fill than COLAMD, about 1.5× faster (docs/RESULTS.md, "Performance").
SPARSE_LU = dict(permc_spec="MMD_AT_PLUS_A", diag_pivot_thresh=0.01, options={"SymmetricMode": True})


class ConvergenceWarning(RuntimeWarning):
    """A fixed-point iteration hit its cap before reaching its tolerance."""


class SoftSolution(NamedTuple):
    """The soft Bellman fixed point for one θ (shapes: n states, k actions, m features)."""

    Q: np.ndarray              # (n, k)
    dQ: Optional[np.ndarray]   # (n, k, m), None when not requested
    pi: np.ndarray             # (n, k)  Boltzmann policy
    log_pi: np.ndarray         # (n, k)  log-softmax of β Q, never log(π)
    V: np.ndarray              # (n,)
    iterations: int
    converged: bool
    residual: float
    factor: Optional["LinearSolver"] = None   # last factorisation of I − γWP, reused by warm starts


def soft_q(mdp: TabularMDP, theta, beta, *, warm=None, tol=1e-10, max_iter=None, method="newton"):
    """``(Q, dQ, pi)`` for ``θ`` at inverse temperature ``β`` (ALGORITHM.md §2).

    ``Q (n, k)``, ``dQ (n, k, m)`` with ``dQ[s, a, i] = ∂Q(s,a)/∂θ_i``, ``pi (n, k)``.
    ``warm`` is a previous :class:`SoftSolution` (or a ``V`` array) to start from.
    """
    sol = soft_solve(mdp, theta, beta, warm=warm, tol=tol, max_iter=max_iter, method=method)
    return sol.Q, sol.dQ, sol.pi


def soft_solve(mdp: TabularMDP, theta, beta, *, warm=None, tol=1e-10, max_iter=None,
               method="newton", jacobian=True) -> SoftSolution:
    """The full :class:`SoftSolution`; see :func:`soft_q`."""
    beta = float(beta)
    if not (beta > 0 and np.isfinite(beta)):
        raise ValueError(f"beta: must be a positive finite number, got {beta}")
    R = mdp.reward(theta)
    if not np.all(np.isfinite(R)):
        raise ValueError("theta: gives a non-finite reward")
    V0, factor = None, None
    if warm is not None:
        V0 = np.asarray(warm.V if isinstance(warm, SoftSolution) else warm, dtype=float)
        if V0.shape != (mdp.n_states,) or not np.all(np.isfinite(V0)):
            V0 = None
        elif isinstance(warm, SoftSolution) and warm.factor is not None and warm.factor.mdp is mdp:
            factor = warm.factor
    if method == "newton":
        sol = _newton(mdp, R, beta, V0, factor, tol, 100 if max_iter is None else max_iter, jacobian)
    elif method == "sweep":
        from .sweeps import recursion
        sol = recursion(mdp, R, beta, V0, tol, 100_000 if max_iter is None else max_iter, jacobian)
    else:
        raise ValueError(f"method: expected 'newton' or 'sweep', got {method!r}")
    if not sol.converged:
        warnings.warn(f"soft_q: no convergence after {sol.iterations} iterations "
                      f"(residual {sol.residual:.3g}, β={beta})", ConvergenceWarning, stacklevel=3)
    return sol


def tangent_start(sol: SoftSolution, beta, dtheta) -> SoftSolution:
    """``sol`` (the soft fixed point at θ, with its Jacobian) as the warm start for ``θ + Δθ``: its ``V``
    continued along the tangent, ``V + dV Δθ`` with ``dV(s) = Σ_a w(s,a) dQ(s,a)``, ``w = π (1 + β (Q − V))``
    (ALGORITHM.md §2, the differentiated recursion), and its factorisation kept for chord steps. The
    fixed point is still the sweeps' limit from the start (:mod:`irldc_core.sweeps`, "Which fixed point");
    the start is only nearer: a first-order continuation in θ, which leaves more of an optimiser's solves
    near enough for Newton after two sweeps (docs/LIBRARY.md, "Which fixed point"). Without ``dQ``,
    ``sol`` itself."""
    if sol is None or sol.dQ is None:
        return sol
    W = sol.pi * (1.0 + beta * (sol.Q - sol.V[:, None]))
    dV = np.einsum("sa,sam->sm", W, sol.dQ)
    return sol._replace(V=sol.V + dV @ np.asarray(dtheta, dtype=float))


def _softmax(Q, beta):
    """π and log π by a max-shifted log-sum-exp: large β·Q never overflows."""
    z = beta * Q
    z = z - z.max(axis=1, keepdims=True)
    e = np.exp(z)
    Z = e.sum(axis=1, keepdims=True)
    return e / Z, z - np.log(Z)


def _backup(mdp, R, V, beta):
    """``(Q, π, log π, B(V))`` at ``V`` (§2): compiled where numba is (:func:`irldc_core._kernels._soft_backup`,
    one pass; numpy's temporaries cost 8× more on 10⁴ states), else numpy's same arithmetic."""
    from . import _kernels
    if _kernels.COMPILED:
        n, k = R.shape
        Q, pi, log_pi, BV = np.empty((n, k)), np.empty((n, k)), np.empty((n, k)), np.empty(n)
        P = mdp.P
        _kernels._soft_backup(P.indptr, P.indices, P.data, k, float(mdp.gamma), float(beta),
                              np.ascontiguousarray(R, dtype=float), np.ascontiguousarray(V, dtype=float), Q, pi, log_pi, BV)
        return Q, pi, log_pi, BV
    Q = R + mdp.gamma * (mdp.P @ V).reshape(R.shape)
    pi, log_pi = _softmax(Q, beta)
    return Q, pi, log_pi, np.einsum("sa,sa->s", pi, Q)


class LinearSolver:
    """Factorisation of ``I − γ W P`` for an (n, k) weight table ``W``.

    ``W = π`` gives policy evaluation; ``W = π (1 + β (Q − V))`` gives the
    Newton / Jacobian system of §2. Dense LU below ``DENSE_MAX_STATES`` states,
    sparse LU above.
    """

    def __init__(self, mdp: TabularMDP, W):
        n, k = mdp.n_states, mdp.n_actions
        self.mdp = mdp
        if n <= DENSE_MAX_STATES:
            Pd = mdp.dense_transitions()
            A = np.eye(n) - mdp.gamma * np.einsum("sa,sat->st", W, Pd)
            self._lu = sla.lu_factor(A, check_finite=False)
            self.dense = True
        else:
            Wm = sp.csr_matrix((W.ravel(), np.arange(n * k), np.arange(0, n * k + 1, k)), shape=(n, n * k))
            A = sp.identity(n, format="csc") - mdp.gamma * (Wm @ mdp.P).tocsc()
            self._lu = spla.splu(A, **SPARSE_LU)
            self.dense = False

    @staticmethod
    def apply(mdp, W, x):
        """``(I − γ W P) x`` for the weights ``W (n, k)``; ``x`` is (n,) or (n, m)."""
        n, k = W.shape
        Px = (mdp.P @ x).reshape((n, k) + x.shape[1:])
        return x - mdp.gamma * np.einsum("sa,sa...->s...", W, Px)

    def solve(self, b, trans=False):
        if self.dense:
            return sla.lu_solve(self._lu, b, trans=1 if trans else 0, check_finite=False)
        return self._lu.solve(np.asarray(b, dtype=float), trans="T" if trans else "N")


class _Newton(NamedTuple):
    V: np.ndarray
    Q: np.ndarray
    pi: np.ndarray
    log_pi: np.ndarray
    BV: np.ndarray
    residual: float
    iterations: int
    converged: bool
    solver: Optional["LinearSolver"]


def _newton_local(mdp, R, beta, V, tol, max_iter, solver=None, slack=NONMONOTONE):
    """Newton on ``F(V) = V − B(V)`` from ``V``; stops when a step fails.

    A factorisation from a nearby problem is first reused for chord steps
    ``V ← V − J_old⁻¹ F(V)`` while each halves the residual; otherwise ``J = I − γWP``
    is refactorised at the current point. Far from the solution Newton behaves like
    policy iteration — the residual may grow for a few steps before it collapses — so a
    fresh step is taken unless it leaves the residual above ``slack`` × the best seen
    (halved up to three times); if none qualifies, Newton is outside its basin.
    """
    from . import _kernels
    Q, pi, log_pi, BV = _backup(mdp, R, V, beta)
    res = np.abs(V - BV).max()
    best = res
    fresh = False
    it = 0
    while True:
        if res <= tol * max(1.0, np.abs(BV).max()):
            return _Newton(V, Q, pi, log_pi, BV, res, it, True, solver)
        if it >= max_iter:
            return _Newton(V, Q, pi, log_pi, BV, res, it, False, solver)
        if solver is None:
            solver, fresh = _factor(mdp, pi * (1.0 + beta * (Q - BV[:, None]))), True
            if solver is None:
                return _Newton(V, Q, pi, log_pi, BV, res, it, False, None)
        step = _safe_solve(solver, V - BV)
        accepted = False
        t = 1.0
        while step is not None and t >= _kernels.SHORTEST_STEP:
            V_n = V - t * step
            Q_n, pi_n, log_pi_n, BV_n = _backup(mdp, R, V_n, beta)
            res_n = np.abs(V_n - BV_n).max()
            verdict = _kernels.step_verdict(fresh, float(res_n), float(res), float(best), float(slack))
            if verdict != 0:                    # a chord step is never halved: it contracts or is refactorised
                accepted = verdict > 0
                break
            t *= 0.5
        if not accepted:
            if fresh:
                return _Newton(V, Q, pi, log_pi, BV, res, it, False, solver)
            solver = None                       # stale factorisation: retry with a fresh one
            continue
        it += 1
        V, Q, pi, log_pi, BV, res = V_n, Q_n, pi_n, log_pi_n, BV_n, res_n
        best = min(best, res)
        fresh = False


def _newton(mdp, R, beta, V0, factor, tol, max_iter, jacobian):
    """The soft fixed point for reward ``R`` that the sweeps from ``V0`` reach (:mod:`irldc_core.sweeps`,
    "Which fixed point"), accelerated.

    1. Plain sweeps from the start (``V0``, else 0), at least ``sweeps.MIN_SWEEPS``: until the residual
       is ``SWEEP_UNTIL``·|V| (``SWEEP_NEAR`` from a warm start on a map above ``DENSE_MAX_STATES``), or
       ``SWEEP_NEAR``·|V| when the start was that near already (a warm start for a nearby θ). Far from the solution Newton behaves like policy iteration, needing about as many
       steps as the map is wide, and may end at another fixed point; a sweep costs far less.
    2. :func:`_accelerated` from there: Newton, and Anderson-accelerated sweeps where Newton fails.
    3. Its answer is kept if it lies within :func:`irldc_core.sweeps.drift_bound` of the sweep iterate;
       else the sweeps go on to a residual a hundred times smaller and 2. runs again, down to ``tol`` (or
       until the sweeps hit ``MAX_SWEEPS``: then the last answer stands).
    ``max_iter`` caps the Newton steps; the reported ``iterations`` add the sweeps.
    """
    from . import _kernels, sweeps
    if R.shape[0] <= DENSE_MAX_STATES and _kernels.COMPILED:
        sol = _solve_compiled(mdp, R, beta, V0, factor, tol, max_iter, jacobian)
        if sol is not None:
            return sol
    V = np.zeros(R.shape[0]) if V0 is None else V0
    V, swept, res, rate = sweeps.until(mdp, R, beta, V, SWEEP_NEAR, MAX_SWEEPS)
    far = SWEEP_UNTIL if V0 is None or R.shape[0] <= DENSE_MAX_STATES else SWEEP_NEAR   # warm, large: cost
    residual = SWEEP_NEAR if swept <= sweeps.MIN_SWEEPS else far             # a start near the fixed point
    capped = swept >= MAX_SWEEPS
    while True:
        if res > max(residual, tol) * max(1.0, np.abs(V).max()) and not capped:
            V, used, res, rate = sweeps.until(mdp, R, beta, V, max(residual, tol), MAX_SWEEPS)
            swept += used
            capped = used >= MAX_SWEEPS          # the sweeps do not get there: no tighter iterate to offer
        sol = _accelerated(mdp, R, beta, V, factor, tol, max_iter, jacobian, compiled=False)
        if residual <= tol or capped or np.abs(sol.V - V).max() <= sweeps.drift_bound(res, rate, mdp.gamma):
            return sol._replace(iterations=sol.iterations + swept)
        residual *= 1e-2


def _accelerated(mdp, R, beta, V0, factor, tol, max_iter, jacobian, compiled=True):
    """Steps 2–3 of the solve from a sweep iterate ``V0``: Newton (:func:`_newton_local`, compiled on a
    dense map: :func:`_newton_compiled`), quadratic once in its basin, for up to ``NEWTON_TRIES`` steps.
    The Boltzmann backup is not a contraction for every β (Asadi & Littman 2017): near-degenerate fixed
    points exist whose Newton basin is tiny. There, sweeps with Anderson acceleration
    (:func:`irldc_core.sweeps.anderson_sweeps`) from ``V0`` still make steady progress; they run to the
    tolerance (at most ``MAX_SWEEPS``) and Newton polishes."""
    from . import _kernels, sweeps        # numba: imported on first use
    n, k = R.shape
    if compiled and n <= DENSE_MAX_STATES and _kernels.COMPILED:
        sol = _newton_compiled(mdp, R, beta, V0, factor, tol, min(max_iter, NEWTON_TRIES), jacobian)
        if sol is not None:
            return sol
    solver = None if factor is None or factor.dense else factor
    out = _newton_local(mdp, R, beta, V0.copy(), tol, min(max_iter, NEWTON_TRIES), solver)
    iterations, swept = out.iterations, 0
    if not out.converged and iterations < max_iter:
        scale = max(1.0, np.abs(out.BV).max())
        V, swept = sweeps.anderson_sweeps(mdp, R, beta, V0, tol * scale, MAX_SWEEPS)
        out = _newton_local(mdp, R, beta, V, tol, max_iter - iterations, out.solver, slack=1.0)
        iterations += out.iterations
    dQ = None
    solver = out.solver
    if jacobian:
        # Values at the last backup: Q and π are consistent with BV.
        W = out.pi * (1.0 + beta * (out.Q - out.BV[:, None]))
        Phi = mdp.features
        dV, solver = _jacobian_solve(mdp, W, np.einsum("sa,sam->sm", W, Phi), solver)
        dQ = Phi + mdp.gamma * (mdp.P @ dV).reshape(n, k, -1)
    return SoftSolution(out.Q, dQ, out.pi, out.log_pi, out.BV, iterations + swept, out.converged,
                        float(out.residual), solver)


def _factor(mdp, W):
    try:
        return LinearSolver(mdp, W)
    except (np.linalg.LinAlgError, RuntimeError, ValueError):
        return None


def _safe_solve(solver, b):
    try:
        x = solver.solve(b)
    except (np.linalg.LinAlgError, RuntimeError, ValueError):
        return None
    return x if np.all(np.isfinite(x)) else None


def _jacobian_solve(mdp, W, b, solver, rtol=1e-13, max_refine=25):
    """``(I − γ W P) dV = b``: iterative refinement on a reused sparse factorisation, else a
    fresh one (always fresh for dense problems, where factorising costs less than refining)."""
    if solver is not None and not solver.dense:
        x = _safe_solve(solver, b)
        scale = max(np.abs(b).max(), 1e-300)
        prev = np.inf
        for _ in range(max_refine if x is not None else 0):
            r = b - LinearSolver.apply(mdp, W, x)
            err = np.abs(r).max()
            if err <= rtol * scale:
                return x, solver
            if err > REFINE_CONTRACTION * prev:   # slow contraction: a fresh factorisation is cheaper
                break
            prev = err
            dx = _safe_solve(solver, r)
            if dx is None:
                break
            x = x + dx
    solver = LinearSolver(mdp, W)
    return solver.solve(b), solver


from .hard_planning import hard_q, optimal_action_sets, policy_evaluation  # noqa: E402,F401 -- §8, re-exported
from .planning_compiled import DenseFactors, _newton_compiled, _solve_compiled  # noqa: E402,F401
