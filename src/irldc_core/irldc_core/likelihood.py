"""The (weighted) demonstration likelihood and MLIRL (ALGORITHM.md §3, §5).

    L(θ)  = Σ_i w_i log π_θ(a_i | s_i)
    ∇L(θ) = β Σ_i w_i ( dQ(s_i, a_i) − Σ_b π_θ(b | s_i) dQ(s_i, b) )

Pairs enter only through the weight table ``C[s, a] = Σ_{i: (s_i,a_i)=(s,a)} w_i``,
so the gradient is one contraction ``β Σ_{s,a} (C − c_s π) dQ`` with
``c_s = Σ_a C[s, a]``: the cost does not grow with the number of pairs.

The optimiser is L-BFGS (scipy) on the exact gradient by default; plain
gradient ascent, the paper's choice, is ``method="gradient"``.

**Restarted fits (project rule).** ``L`` of MLIRL is concave in the policy but
not in θ, and ``L_DC`` of §5 changes shape with every critique (enhancement
moves pairs, ``π_T`` reweights them); a fit warm-started from the previous θ
can settle in a poor local maximum and stay in it update after update (a
robot that ignores its teacher: measured at A5, 1 run in 12 kept a
normalised score of 0.20 for 300 critiques; in arena A 4 of 10 library runs
never learned). Every fit therefore also starts from ``restarts`` random
points ``θ0 ~ N(0, σ² I)`` (``σ = RESTART_SCALE``), each screened for
``screen_iter`` iterations, and keeps the start whose optimum has the highest
objective (:func:`fit_table`). The random starts are drawn from a
generator keyed by ``seed`` and the weight table ``C`` itself, so a fit is a
pure function of its data, its warm start and its seed: a replay of a session
reproduces the live θ bit for bit (the planning warm start moves it only within
the optimiser's tolerance, where a restarted estimator starts cold). MLIRLDC runs the restarts only when the
warm start's optimum contradicts more of the critiques than the teacher's
error ε explains (``restart="contradicted"``,
:func:`irldc_core.feedback.contradiction`; docs/RESULTS.md, "Restarted fits"). Four screened starts free 20 of 30 stuck
fits against 8 of 30 for one start fitted to the end. θ = 0 is no
useful extra start: on these domains it is a symmetric point that leads into
the same basin as the warm start. ``restarts=0`` is the plain warm-started
fit, kept as an ablation.

**The critiques' own start (project rule; issue 28).** The random starts are blind; a fit the
critiques contradict was mostly led there by the demonstrations (ALGORITHM.md §11: habitual
errors repeat the same wrong pair at every visit), and the basin that obeys the critiques is
where the critiques alone lead. So when MLIRLDC's restarts run, one more start is the optimum
of ``L_DC`` on the learner's critiqued steps ``D_L`` alone (§5 with ``D_T`` left out, from
θ = 0; :func:`irldc_core.feedback.critique_starts`), screened and compared on the full
objective like the random ones (``data_starts`` of :func:`fit_table`). It changes nothing when
the restarts do not run, and nothing in the objective: only which of its local maxima is found
(docs/RESULTS.md, "A teacher who slips": at A5 it freed the stuck runs that kept Fig. 4a's
default at 0.966 after 50 critiques). A weak
Gaussian prior ``(l2 / 2) · Σ_i w_i · ‖θ‖²`` **(project rule)** keeps the
maximiser finite when the data are separable (otherwise ``‖θ‖ → ∞``, as only
``β θ`` matters); it scales with the total weight so that multiplying every
weight by a constant — a uniform ``π_T`` in MLIRLDC — leaves ``θ̂`` unchanged.
"""

from __future__ import annotations

import dataclasses
import time
import zlib
from typing import Callable, NamedTuple, Optional

import numpy as np

from .mdp import TabularMDP
from .planning import SoftSolution, soft_solve, tangent_start

DEFAULT_BETA = 5.0
DEFAULT_L2 = 1e-3
DEFAULT_RESTARTS = 4
# σ of the random starts: the size of the fitted θ on the shipped domains (|θ̂| ≈ 0.1–1.5; β θ is what
# the policy sees); far larger starts drive the soft Bellman solve into slow, saturated regimes.
RESTART_SCALE = 0.3
TIE = 1e-9          # relative objective difference below which two optima are the same one
SCREEN_ITER = 5     # iterations of each restart before the best one may be fitted to the end


@dataclasses.dataclass(frozen=True)
class FitResult:
    """What every fit returns (:func:`mlirl`, :func:`irldc_core.feedback.mlirldc`, :func:`fit_table`):
    θ̂ and how it was found."""
    theta: np.ndarray          # (m,)
    log_likelihood: float      # L(θ̂), the weighted sum, without the prior
    objective: float           # L(θ̂) − prior
    n_evals: int               # soft-planning solves used
    iterations: int            # optimiser iterations
    converged: bool
    seconds: float
    solution: Optional[SoftSolution]    # soft planning at θ̂ (Q, dQ, π, ...)
    starts: int = 1            # starting points tried (the warm start and the restarts)
    best_start: int = 0        # which won: 0 the warm start (or θ = 0), i ≥ 1 the i-th restart (data's starts first)
    epsilon: float = 0.0       # the teacher's feedback error the fit assumed (MLIRLDC; known or estimated)


class SlipTable(NamedTuple):
    """The weights of ``L_DC`` when a state's critiques may all be slips
    (:func:`irldc_core.feedback.dc_table`; its module docstring has the formulas): per state the
    mixture ``J_s = log((1 − ρ_s) e^{L^R_s} + ρ_s e^{L^W_s})``, ``L^h_s = Σ_a C^h[s, a] log π_θ(a|s)``.
    Where ``log_wrong`` is −inf the row is ``right``'s alone."""
    right: np.ndarray          # (n, k) C^R: the §5 table with the critiques
    wrong: np.ndarray          # (n, k) C^W: the rows as if the critiques there had not come
    log_right: np.ndarray      # (n,) log(1 − ρ_s)
    log_wrong: np.ndarray      # (n,) log ρ_s (−inf: no mixture at s)

    def sum(self):
        """The total weight (of ``right``): what the prior and the optimiser's scale see."""
        return self.right.sum()

    def terms(self, log_pi):
        """``(J, C_eff)``: ``Σ_s J_s`` and the table ``γ_s C^R[s] + (1 − γ_s) C^W[s]`` whose §3 gradient is ∇J."""
        mixed = np.isfinite(self.log_wrong)
        Lr = np.sum(self.right * log_pi, axis=1)
        Lw = np.sum(self.wrong * log_pi, axis=1)
        a, b = self.log_right + Lr, np.where(mixed, self.log_wrong + Lw, -np.inf)
        J = np.logaddexp(a, b)
        gamma = np.where(mixed, np.exp(a - J), 1.0)[:, None]
        return float(np.sum(np.where(mixed, J, Lr))), gamma * self.right + (1.0 - gamma) * self.wrong


def effective_table(C, log_pi):
    """The fixed table whose §3 gradient at ``log_pi`` is the gradient of ``C`` there: ``C`` itself,
    or a :class:`SlipTable`'s responsibility-weighted table."""
    return C.terms(log_pi)[1] if isinstance(C, SlipTable) else C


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


def validate_weights(weights, n):
    """Per-pair ``weights`` as ``n`` finite non-negative floats (``None``: 1 each), or ValueError."""
    if weights is None:
        return np.ones(int(n))
    w = np.asarray(weights, dtype=float)
    if w.shape != (int(n),):
        raise ValueError(f"weights: expected shape ({int(n)},), got {w.shape}")
    if not np.all(np.isfinite(w)) or np.any(w < 0):
        raise ValueError("weights: must be finite and non-negative")
    return w


def weight_table(pairs, weights, n_states, n_actions):
    """``C (n, k)``: the summed weight of every (state, action) pair."""
    pairs = validate_pairs(pairs, n_states, n_actions)
    weights = validate_weights(weights, len(pairs))
    flat = np.bincount(pairs[:, 0] * n_actions + pairs[:, 1], weights=weights, minlength=n_states * n_actions)
    return flat.reshape(n_states, n_actions)


def table_log_likelihood(sol: SoftSolution, C, beta, gradient=True):
    """``L`` and ``∇L`` from a soft solution and a weight table ``C (n, k)`` (§3), or a
    :class:`SlipTable` (its mixture objective; the gradient is §3's of its effective table)."""
    if isinstance(C, SlipTable):
        L, C = C.terms(sol.log_pi)
    else:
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


def restart_starts(C, n_features, restarts, seed):
    """``(restarts, m)`` random starting points ``N(0, σ² I)``, keyed by ``seed`` and the data ``C``."""
    data = C.right if isinstance(C, SlipTable) else C
    key = zlib.crc32(np.ascontiguousarray(data, dtype=float).tobytes())
    rng = np.random.default_rng([int(seed) & 0xFFFFFFFF, key])
    return RESTART_SCALE * rng.normal(size=(int(restarts), n_features))


def best_of_starts(fit: Callable[[np.ndarray, bool], FitResult], theta0, starts) -> FitResult:
    """The highest-objective fit over ``theta0`` (warm) and each row of ``starts``.

    ``fit(theta, warm)`` fits from ``theta``; ``warm`` says whether it is the warm start
    (whose previous planning solution may be reused). Ties keep the warm start, so a run
    never leaves a basin for an equally good one. The result counts every start's solves
    and time.
    """
    best = fit(theta0, True)
    evals, seconds, winner = best.n_evals, best.seconds, 0
    for i, start in enumerate(starts, start=1):
        other = fit(start, False)
        evals += other.n_evals
        seconds += other.seconds
        if other.objective > best.objective + TIE * max(1.0, abs(best.objective)):
            best, winner = other, i
    return dataclasses.replace(best, n_evals=evals, seconds=seconds, starts=1 + len(starts), best_start=winner)


def fit_table(mdp: TabularMDP, C, beta, theta0=None, *, restarts=DEFAULT_RESTARTS, seed=0, warm=None,
              screen_iter=SCREEN_ITER, on_warm=None, restart_if=None, data_starts=None, **options) -> FitResult:
    """Maximise ``Σ C log π_θ − (l2/2) ΣC ‖θ‖²`` over θ from ``theta0`` and ``restarts`` random
    starts (see the module docstring), keeping the best objective.

    ``theta0`` (default θ = 0) is the warm start, fitted to the end; ``warm`` a
    :class:`SoftSolution` near it (e.g. the previous fit's ``solution``) to start its first
    planning solve from. Each restart runs ``screen_iter`` optimiser iterations; the best of
    them is fitted to the end only when it is already above the warm start's optimum (the
    optimiser only climbs, so it can then only end higher). ``screen_iter=0`` fits every
    restart to the end. ``options`` go to the single-start optimiser :func:`fit_from`
    (``method``, ``l2``, ``max_iter``, ``tol``, ``lr``, ``bound``, ``solver_tol``).

    ``on_warm(fit)``, when given and there are restarts, is called with the warm start's
    optimum before any restart runs: an anytime answer (the ``reward_estimator`` publishes it,
    so the robot reacts to a critique at the cost of the plain fit, and again if a restart wins).
    It does not change the result. ``restart_if(fit)``, when given, is asked after the warm fit
    whether the restarts should run at all (:func:`irldc_core.feedback.contradiction`); ``False``
    returns the warm fit. ``data_starts()``, when given, returns ``(r, m)`` starting points taken
    from the data (MLIRLDC's critiques' own optimum, :func:`irldc_core.feedback.critique_starts`):
    called only when the restarts run, they are screened and compete like the random starts, and
    come first (``best_start`` 1…r).
    """
    m = mdp.n_features
    theta0 = np.zeros(m) if theta0 is None else np.asarray(theta0, dtype=float).copy()
    if theta0.shape != (m,) or not np.all(np.isfinite(theta0)):
        raise ValueError(f"theta0: expected {m} finite weights, got {theta0!r}")
    if int(restarts) < 0:
        raise ValueError(f"restarts: must be ≥ 0, got {restarts}")
    starts = restart_starts(C, m, restarts, seed) if float(C.sum()) > 0 else np.zeros((0, m))

    first = fit_from(mdp, C, beta, theta0, warm=warm, **options)      # the warm start, fitted once
    if not len(starts) or (restart_if is not None and not restart_if(first)):
        return dataclasses.replace(first, starts=1)
    if on_warm is not None:
        on_warm(first)
    if data_starts is not None:     # the data's own starts first (module docstring), then the random ones
        starts = np.concatenate([np.asarray(data_starts(), dtype=float).reshape(-1, m), starts])

    def fit(theta, is_warm):
        return first if is_warm else fit_from(mdp, C, beta, theta, **options)

    def screened(theta):        # a start's first planning solve continues the warm optimum's (fit_from)
        return fit_from(mdp, C, beta, theta, warm=first.solution, warm_theta=first.theta,
                        **dict(options, max_iter=int(screen_iter)))

    if not screen_iter:
        return best_of_starts(fit, theta0, starts)
    from . import coarse
    if coarse.applies(mdp):         # a large map screens its starts on a coarsened one (irldc_core.coarse)
        return coarse.screen(mdp, C, beta, first, starts, screened, options)
    best = fit(theta0, True)
    short = [screened(start) for start in starts]
    spent = [best] + short
    top = max(range(len(short)), key=lambda i: short[i].objective)
    if short[top].objective > best.objective + TIE * max(1.0, abs(best.objective)):
        polished = fit_from(mdp, C, beta, short[top].theta, warm=short[top].solution, warm_theta=short[top].theta,
                            **options)
        spent.append(polished)
        if polished.objective > best.objective:
            best = dataclasses.replace(polished, best_start=top + 1)
    return dataclasses.replace(best, n_evals=sum(f.n_evals for f in spent), seconds=sum(f.seconds for f in spent),
                               starts=1 + len(starts))


def fit_from(mdp: TabularMDP, C, beta, theta0, *, method="lbfgs", l2=DEFAULT_L2,
             max_iter=200, tol=1e-7, lr=0.01, bound=100.0, solver_tol=1e-10, warm=None, warm_theta=None) -> FitResult:
    """One local maximisation of ``Σ C log π_θ − (l2/2) ΣC ‖θ‖²`` from ``theta0``, warm-starting
    every planning solve from the last (continued along its tangent, :func:`irldc_core.planning.tangent_start`).
    ``warm`` is a planning solution to start from; ``warm_theta``, when given, the θ it solves (it is then
    continued to ``theta0`` likewise, and reused as it is when ``theta0`` is that θ).

    ``method``: ``"lbfgs"`` (L-BFGS-B within ``±bound``) or ``"gradient"`` (plain ascent, rate ``lr``).
    """
    beta = float(beta)
    m = mdp.n_features
    theta0 = np.asarray(theta0, dtype=float).copy()
    total = float(C.sum())
    lam = l2 * total
    t0 = time.perf_counter()
    cache = {"sol": warm, "theta": None if warm is None or warm_theta is None else np.array(warm_theta, dtype=float),
             "evals": 0}

    def evaluate(theta):
        theta = np.array(theta, dtype=float)
        warm = cache["sol"]
        if cache["theta"] is not None:      # the last solve, continued to θ along its tangent (planning.tangent_start)
            if np.array_equal(theta, cache["theta"]):
                L, g = table_log_likelihood(warm, C, beta)
                return L, g, warm
            warm = tangent_start(warm, beta, theta - cache["theta"])
        sol = soft_solve(mdp, theta, beta, warm=warm, tol=solver_tol)
        cache["sol"], cache["theta"] = sol, theta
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

        import scipy.optimize as so       # here, not at import: ~0.4 s that a node which never fits does not pay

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


def mlirl(mdp: TabularMDP, pairs, beta, theta0=None, *, weights=None, restart="always", **options) -> FitResult:
    """MLIRL (§3): the fit maximising the likelihood of demonstration ``pairs (N, 2)``; θ̂ is ``.theta``.

    Options go to :func:`fit_table` (``restarts``, ``seed``, ``method``, ``l2``, ``max_iter``, ``tol``, ``lr``).
    ``restart`` is MLIRLDC's option (:func:`irldc_core.feedback.mlirldc`); with no critiques to
    contradict, MLIRL runs its restarts either way.
    """
    C = weight_table(pairs, weights, mdp.n_states, mdp.n_actions)
    return fit_table(mdp, C, beta, theta0, **options)
