"""Active critiques: act where a "good" or "bad" teaches the learner the most (issue 15).

The learner of ALGORITHM.md §6 explores by its Boltzmann policy, greedily or at
random. ``exploration="active"`` instead keeps a posterior over θ around the
MLIRLDC estimate and, in the state it stands in, takes the action whose
critique is expected to tell it the most about which actions are optimal.
Four steps, each computed once per MLIRLDC update except the last two, which
are refreshed after every critique of the batch.

1. **Laplace posterior** (:func:`laplace_posterior`). The §5 objective with
   the prior of :func:`irldc_core.likelihood.fit_table`,

       J(θ) = Σ_{s,a} C[s,a] log π_θ(a|s) − (λ/2) ‖θ‖²,   λ = l2 · Σ C,

   is read as a log posterior; expanding it to second order at its maximiser
   θ̂ gives ``p(θ | D, F) ≈ N(θ̂, H⁻¹)`` with ``H = −∇²J(θ̂)``. The gradient is
   exact (§3: ``∇J = β Σ (C − c_s π) dQ − λ θ``, from planning's ``dQ``); ``H``
   is its central difference, column ``i``:

       H[:, i] = −(∇J(θ̂ + h e_i) − ∇J(θ̂ − h e_i)) / (2h),

   an error of O(h²) from truncation and O(δ/h) from the gradient's own
   rounding δ, symmetrised as ``(H + Hᵀ)/2``. Where the data leave a direction
   free — a constant added to every weight of one-hot state features shifts
   every reward by the same amount and changes no policy — the likelihood's
   curvature is 0 and at θ̂ it may be slightly negative; every eigenvalue is
   floored at ``1/prior_scale²`` so that the covariance stays proper (with no
   data at all, point C, the posterior is ``N(0, prior_scale² I)``).
   ``temper`` scales the covariance: the critiques and the enhanced pairs are
   not independent draws of the likelihood (§5 weights them by ``π_T``), so
   its curvature is a guide, not a calibrated count.

2. **Greedy policies of the posterior** (:func:`optimal_sets`). ``J`` draws
   ``θ_j = θ̂ + chol(temper · H⁻¹) z_j``, ``z_j ~ N(0, I)``, from a seeded
   generator; for each, the optimal action sets ``O_j[s, a]`` of hard planning
   (§8; ties kept, as the simulated teacher keeps them), by policy iteration
   batched over the draws.

3. **Expected information gain** (:func:`information_gain`). Let
   ``p[s, a] = Σ_j w_j O_j[s, a]`` be the posterior share of draws in which
   ``a`` is optimal at ``s`` (weights ``w_j``, uniform until critiques arrive),
   and ``q_s = p[s, ·] / Σ_b p[s, b]`` the posterior over which action is
   optimal there (exact when the draws' optima are unique; a state where every
   share is 0 or 1 — the goal, where every action is optimal — has nothing to
   learn and scores 0). Its entropy is ``H_s = −Σ_b q_b log₂ q_b``. The teacher
   of §4 says "good" to the optimal action and flips its answer with
   probability ε, so a critique of ``a`` is "good" with probability
   ``g = ε + (1 − 2ε) q_a`` and leaves, by Bayes,

       after "good":  q⁺_a = (1 − ε) q_a / g,        q⁺_b = ε q_b / g          (b ≠ a)
       after "bad":   q⁻_a = ε q_a / (1 − g),         q⁻_b = (1 − ε) q_b / (1 − g)

   The score is the expected fall of the entropy, a "bad" counted with weight ``w``:

       I_w(s, a) = g (H_s − H(q⁺)) + w (1 − g) (H_s − H(q⁻)).

   With ``w = 1`` it is the mutual information of the answer and the optimal
   action (BALD: Houlsby et al. 2011), which reduces to
   ``H_b(ε + (1 − 2ε) q_a) − H_b(ε)`` (the answer depends on the optimal action
   only through "is it a?"): largest where the draws disagree, 0 where they
   agree, 0 at ε = ½; with ε = 0 it is ``H_b(q_a)``, the disagreement of the
   posterior's greedy policies. ``w < 1`` says what MLIRLDC makes of the
   answers: a "good" becomes a pair of full weight ``π_T ≈ 1`` (§5), a "bad"
   spreads its pair over the ``k − 1`` other actions at ``π_T ≈ 1/(k − 1)``
   each, so it moves θ less than its bits suggest. Measured on the A5 grid
   study (48 repetitions, 60 critiques, tuning seeds, not the studies' seed):
   ``w = ½`` reached a mean of 0.98 at 40 critiques with no run below 0.93 at
   60; ``w = 1`` had a mean of 0.96 at 40 and a run stuck at 0.12; ``w = ¼``
   kept runs at 0.20.

   The critiques of the running batch arrive before the next MLIRLDC update,
   so they reweight the draws at once (a particle update of the same model):
   ``w_j ∝ Π_{(s,a,f)} P(f | θ_j)``, ``P(good | θ_j) = ε + (1 − 2ε) O_j[s, a]``
   with ε floored at ``min_epsilon`` (the draws are an approximation, and one
   contradicted answer must not wipe out a draw). A pair just answered then
   scores little and the learner moves on.

4. **Steering within the task** (:func:`steer`). The learner cannot jump to
   the states where the posterior disagrees; it acts from where it stands, and
   every step costs a critique. The query value of an action is the
   information it buys now plus what it leads to,

       U(s, a) = I(s, a) + γ_q Σ_s' T[s, a, s'] V(s'),   V(s) = max_b U(s, b),

   a hard Bellman equation with reward ``I`` and discount ``γ_q`` (value
   iteration, a contraction), in which an absorbing state (the goal) ends the
   episode and the next one starts from ``μ0`` (§6): there ``V(s) = Σ μ0 V``.
   ``γ_q = 0`` takes the most informative action here and now; ``γ_q`` near
   the batch's ``1 − 1/N`` values the information reachable before the next
   update. The learner takes ``argmax_a U(s, a)``; ties (nothing to learn here
   or within reach) go by the Boltzmann policy
   (:func:`irldc_core.framework.choose_action`).

5. **Asking only when it matters** (:func:`worth_asking`, the optional budget
   mode). In §6 the teacher critiques whatever the learner does; a person's
   critiques are the scarce resource, so the learner may ask only where the
   answer is worth it: a critique of the chosen ``(s, a)`` is requested when

       I_w(s, a) ≥ τ      (bits; τ = ``ask_threshold``),

   the expected information of that very critique (step 3) — not ``U``, whose
   steering part is bought by later critiques, not this one. Elsewhere the
   learner acts without waiting and the step carries no critique (§6: "if the
   teacher critiques"). ``τ = 0`` asks at every decision (``I_w ≥ 0``
   always): the behaviour without budget mode. Where no pair of the table
   reaches ``τ`` (:func:`anything_to_ask`) the learner has nothing left to
   ask under this posterior. A reader holding only ``U`` (the learner node,
   from ``irldc/query``) recovers ``I_w`` with :func:`information_from_table`.

6. **Doubting a critique that decides a state** (:func:`doubts`). In §5 the
   critiques of a state decide the action of every pair there (enhancement),
   so one answer — wrong with probability ε — can override many demonstrated
   pairs, and the draws, all fitted to it, agree with it: the learner never
   asks there again. (Measured: repetition 60 of the feedback-error study's
   active ε = 0.1 arm, seed 0. One flipped "good" at a state with 24
   demonstration pairs took the fit from 1.000 to 0.006, and the run stayed
   near 0 for the next 100 critiques.)

   *Which states.* The critiques at ``s`` move ``ℓ_s = Σ_a |C₋ₛ[s, a] − C[s, a]|``
   of §5 weight (``C₋ₛ`` is the table without the critiques at ``s``, whose
   other rows are unchanged, ``π_T`` being per state). For the states with
   ``ℓ_s ≥`` :data:`LEVERAGE`, at most :data:`DOUBT_REFITS` of them, largest
   first, the estimate is refitted without their critiques, warm from ``θ̂``
   with the fit's own local options and no restarts: ``θ₋ₛ``. (At ε = 0.1 an
   active run has about 14 such states, 28 at most, over 3 repetitions of
   300 critiques; the collapse above had ``ℓ_s`` ≈ 30.) ``ℓ_s`` also counts a
   critique that confirms the demonstrated action, by the weight it adds; a
   measure of the pairs moved to other actions only (``N_s`` times the total
   variation of the row's action shares) was tried instead, on the
   feedback-error study's active arms (100 repetitions, seed 0). It gave the
   same curve at ε = 0.1 (within 0.0012) and a worse one at ε = 0.3 (0.935
   against 0.960 at 300 critiques, up to 0.056 below), so the weight moved
   stays. Counting the decided states by their occupancy under the two
   policies (from ``μ0``) instead of one each was no better either: ε = 0.1
   up to 0.0075 below, ε = 0.3 up to 0.043 below from 130 to 260 critiques. A one-step (influence-function) estimate ``θ̂ + H⁻¹∇J₋ₛ(θ̂)`` is not
   enough: in the case above it stays at the collapsed action, while the
   refit returns to the demonstrated one and to a score of 1.000.

   *The doubt.* Where the optimal actions ``O⁻`` of ``θ₋ₛ`` at ``s`` share
   none with the estimate's ``O⁺``, two hypotheses about the critiques at
   ``s`` are weighed under §4, with equal prior:

       δ_s = Λ⁻ / (Λ⁻ + Λ⁺),   Λ^± = Π_{(s,a,f) at s} P(f | O^±),
       P(good | O) = 1 − ε if a ∈ O, else ε;  P(bad | O) = 1 − P(good | O).

   One answer that agrees with the estimate gives ``δ = ε``, the chance that
   it was the teacher's mistake. Only the critiques at ``s`` count. The
   hypothesis is about them, and the rest of the evidence is what the fit
   already weighed; counting the other states' critiques would make ``δ``
   side with ``θ₋ₛ``, and the learner would stop asking at ``s`` while the
   fit still follows the doubted answer. Critiques of the running batch at
   ``s`` update ``Λ^±`` as they reweight the draws (step 3): a confirmation
   settles the doubt, a contradiction raises it.

   *What a critique there is worth.* The share becomes
   ``p_s ← (1 − δ_s) p_s + δ_s O⁻_s``, so ``I_w(s, ·)`` of step 3 sees the doubt.
   The answer also decides the ``r_s`` other states where ``O⁺`` and ``O⁻``
   share no action (:attr:`Doubt.reach`). Its information about the
   hypotheses, ``I_w`` of the two-way share ``(1 − δ_s, δ_s)`` for an action in
   exactly one of the two sets (0 for an action in both or neither), is
   counted once for each of them:

       I(s, a) = I_w(s, a) + r_s · I_w^{(1 − δ_s, δ_s)}(a).

   So at a doubted state ``I`` is not the bits of one binary answer (at most
   1) but a sum over the states the answer decides: for each of the ``r_s``
   others, the expected fall of the entropy of the two-way choice between
   ``O⁺`` and ``O⁻`` there, weighted ``(1 − δ_s, δ_s)`` (the draws' own
   uncertainty at those states stays with their own ``I_w``). It is what
   steering (step 4) and budget mode (step 5, whose threshold ``τ`` then
   compares the same sum) read. Without the ``r_s`` term the run above stayed
   near 0 for 60 critiques more, since one state's bits did not outweigh the
   rest of the grid. At ε = 0 nothing is doubted and the rule is unchanged.

:class:`QueryTable` holds steps 1–2 (and the doubts of step 6) for one estimate
and returns the ``(n, k)`` table ``U`` for the critiques received since (a
lookup when none arrived).
"""

from __future__ import annotations

import inspect
from typing import NamedTuple

import numpy as np

from .feedback import (DEFAULT_XI, ESTIMATE, dc_table, dc_weight_table, observed_epsilon, resolve_epsilon,
                       validate_critiques)
from .likelihood import (DEFAULT_L2, SlipTable, effective_table, fit_from, fit_table, table_log_likelihood,
                         validate_weights)
from .mdp import TabularMDP
from .planning import hard_q, soft_solve

# Defaults of the query rule, chosen on small A5 grid runs (12–48 repetitions of 60 critiques, tuning
# seeds): γ_q 0.8 against 0, 0.5, 0.95; temper 1 against ¼ and 4; 32 draws against 64; min_epsilon
# 0.05 against 0.2; bad_weight ½ against ¼ and 1 (step 3). Differences other than bad_weight's were
# within the noise of those runs.
SAMPLES = 32
TEMPER = 1.0
PRIOR_SCALE = 1.0
MIN_EPSILON = 0.05
BAD_WEIGHT = 0.5
QUERY_DISCOUNT = 0.8
ASK_THRESHOLD = 0.0           # bits; 0: every decision asks for a critique (step 5)
FD_STEP = 1e-4
BATCHED_MAX_STATES = 200      # policy iteration batched over the draws (dense n × n) up to this size
LEVERAGE = 2.0                # pairs of §5 weight a state's critiques must move to be doubted (step 6)
DOUBT_REFITS = 4              # refits per estimate at most, the states of largest leverage first (step 6);
# 8 measured on the feedback-error study's active arms (100 repetitions, seed 0): ε = 0.1 within 0.002 of 4,
# ε = 0.3 up to 0.038 below it from 50 to 260 critiques and 0.013 above at 300 — no gain for twice the refits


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


def binary_entropy(p):
    """``H_b(p)`` in bits, 0 at p ∈ {0, 1}."""
    p = np.clip(np.asarray(p, dtype=float), 0.0, 1.0)
    with np.errstate(divide="ignore", invalid="ignore"):
        h = -(p * np.log2(p) + (1.0 - p) * np.log2(1.0 - p))
    return np.nan_to_num(h, nan=0.0)


def information_gain(share, epsilon, bad_weight=1.0):
    """``I_w (n, k)`` from the optimal-share table ``p (n, k)`` (step 3 of the module docstring).

    ``bad_weight = 1`` is the mutual information ``H_b(ε + (1 − 2ε) q_a) − H_b(ε)``.
    """
    p = np.clip(np.asarray(share, dtype=float), 0.0, 1.0)
    if p.ndim == 1:
        p = p[None, :]
    eps = float(epsilon)
    total = p.sum(axis=1, keepdims=True)
    q = np.divide(p, total, out=np.zeros_like(p), where=total > 0)
    Hs = _entropy(q).sum(axis=1, keepdims=True)
    g = eps + (1.0 - 2.0 * eps) * q
    with np.errstate(divide="ignore", invalid="ignore"):
        after_good = _entropy_after(q, Hs, (1.0 - eps) / g, eps / g)
        after_bad = _entropy_after(q, Hs, eps / (1.0 - g), (1.0 - eps) / (1.0 - g))
    gain_good = np.where(g > 1e-15, g * (Hs - after_good), 0.0)
    gain_bad = np.where(1.0 - g > 1e-15, (1.0 - g) * (Hs - after_bad), 0.0)
    out = np.maximum(gain_good + float(bad_weight) * gain_bad, 0.0)
    settled = np.all((p <= 1e-12) | (p >= 1.0 - 1e-12), axis=1)      # every answer known in advance
    out[settled] = 0.0
    return out


def _entropy(x):
    """Elementwise ``−x log₂ x``, 0 at x = 0."""
    x = np.asarray(x, dtype=float)
    safe = np.where(x > 0, x, 1.0)
    return np.where(x > 0, -x * np.log2(safe), 0.0)


def _entropy_after(q, Hs, c_a, c):
    """``H(q')`` for ``q'_a = c_a q_a`` and ``q'_b = c q_b`` (b ≠ a), for every (s, a) at once.

    With ``R = −Σ_{b≠a} q_b log q_b = H_s + q_a log q_a`` and ``x = c_a q_a``:
    ``H(q') = −x log x + c R − c (1 − q_a) log c``.
    """
    x = np.nan_to_num(c_a * q, nan=0.0, posinf=0.0)
    c = np.nan_to_num(c, nan=0.0, posinf=0.0)
    rest = np.clip(Hs - _entropy(q), 0.0, None)
    return _entropy(x) + c * rest + _entropy(c) * (1.0 - q)


def absorbing_states(mdp: TabularMDP):
    """Boolean ``(n,)``: states that every action keeps with probability 1 (the goal of a grid)."""
    n, k = mdp.n_states, mdp.n_actions
    stay = np.asarray(mdp.P[np.arange(n * k), np.repeat(np.arange(n), k)]).reshape(n, k)
    return np.all(stay >= 1.0 - 1e-12, axis=1)


def steer(mdp: TabularMDP, info, discount=QUERY_DISCOUNT, *, restart=None, tol=1e-6, max_iter=1000, warm=None):
    """``U = I + γ_q P max U`` by value iteration (step 4); returns ``(U (n, k), V (n,))``.

    ``restart`` (n,) boolean: states where an episode ends (§6) and the next starts from
    ``μ0``; their value is the start distribution's, ``V(s) = Σ μ0(s') V(s')``.
    """
    n, k = info.shape
    if (n, k) != (mdp.n_states, mdp.n_actions):
        raise ValueError(f"info: expected shape ({mdp.n_states}, {mdp.n_actions}), got {info.shape}")
    if int(max_iter) < 1:
        raise ValueError(f"max_iter: must be ≥ 1, got {max_iter}")
    if discount == 0:
        return info.copy(), info.max(axis=1)
    V = np.zeros(n) if warm is None else warm
    scale = max(1.0, float(np.abs(info).max()))
    restart = None if restart is None or not np.any(restart) else np.asarray(restart, dtype=bool)
    if restart is not None and restart.shape != (n,):
        raise ValueError(f"restart: expected {n} booleans, got shape {restart.shape}")
    if warm is not None and np.shape(warm) != (n,):
        raise ValueError(f"warm: expected {n} values, got shape {np.shape(warm)}")
    from . import _kernels
    if _kernels.COMPILED:                # the same sweeps, compiled
        P = mdp.P
        ends = np.zeros(n, dtype=bool) if restart is None else restart
        return _kernels.query_value_iteration(P.indptr, P.indices, P.data, k, np.ascontiguousarray(info, dtype=float),
                                              float(discount), np.asarray(V, dtype=float), ends,
                                              np.asarray(mdp.start, dtype=float), tol * scale * (1.0 - discount),
                                              int(max_iter))
    for _ in range(max_iter):
        U = info + discount * (mdp.P @ V).reshape(n, k)
        V_new = U.max(axis=1)
        if restart is not None:
            V_new[restart] = mdp.start @ V_new
        done = np.abs(V_new - V).max() <= tol * scale * (1.0 - discount)
        V = V_new
        if done:
            break
    return U, V


class Doubt(NamedTuple):
    """The doubted states of step 6 and what their critiques' being wrong would mean."""
    states: np.ndarray          # (D,) critiqued states whose refit without their critiques acts otherwise
    alternative: np.ndarray     # (D, k) boolean: the optimal actions O⁻ of that refit at each
    estimate: np.ndarray        # (D, k) boolean: the estimate's optimal actions O⁺ there
    log_odds: np.ndarray        # (D,) log Λ⁻ − log Λ⁺ of the critiques given so far; δ = 1 / (1 + e^(−log_odds))
    reach: np.ndarray           # (D,) the other states where the refit's optimal actions share none with the estimate's
    thetas: np.ndarray          # (D, m) the refits θ₋ₛ

    def words(self) -> str:
        """One log line: which critiques are doubted, and why a critique there again is worth more."""
        return ("doubting the critiques at state(s) " + ", ".join(
            f"{s} (they decide {r} other states)" for s, r in zip(self.states.tolist(), self.reach.tolist()))
            + ": a critique there again is now worth more to an active learner")


def doubt_log_odds(critiques, states, alternative, estimate, epsilon):
    """``log Λ⁻ − log Λ⁺`` (D,) of ``critiques (M, 3)`` at each doubted state (step 6)."""
    c = np.asarray(critiques, dtype=np.int64).reshape(-1, 3)
    states = np.asarray(states, dtype=np.int64)
    out = np.zeros(len(states))
    if not len(c) or not len(states):
        return out
    eps = float(epsilon)
    if not 0.0 < eps < 1.0:
        raise ValueError(f"epsilon: a doubt needs 0 < ε < 1, got {epsilon}")
    if c[:, 0].min() < 0 or states.min() < 0:
        raise ValueError("doubt_log_odds: states must be indices ≥ 0")
    row = np.full(int(max(states.max(), c[:, 0].max())) + 1, -1)
    row[states] = np.arange(len(states))
    i = row[c[:, 0]]
    c, i = c[i >= 0], i[i >= 0]
    in_alt, in_est = alternative[i, c[:, 1]], estimate[i, c[:, 1]]
    good = c[:, 2] > 0
    step = np.where(in_alt == good, np.log1p(-eps), np.log(eps)) - np.where(in_est == good, np.log1p(-eps), np.log(eps))
    np.add.at(out, i, np.where(in_alt != in_est, step, 0.0))
    return out


def doubts(mdp: TabularMDP, pairs, critiques, beta, theta, *, epsilon=0.0, xi=DEFAULT_XI, enhance=True,
           l2=DEFAULT_L2, warm=None, leverage=LEVERAGE, refits=DOUBT_REFITS, table=None, local=None, weights=None):
    """The :class:`Doubt` of an MLIRLDC estimate ``theta`` of ``pairs`` and ``critiques`` (step 6),
    or ``None`` when nothing is doubted (always with ``epsilon = 0``: the teacher does not err).
    ``weights``: the pairs' own weights (:func:`irldc_core.feedback.pair_weights`; default 1 each);
    ``table``: their §5 weight table when the caller has it; ``local``: the estimate's own options
    of the single-start optimiser (:func:`local_fit_options`), so a refit climbs as its fit did."""
    crit = np.asarray(critiques).reshape(-1, 3).astype(np.int64)
    if not 0.0 < float(epsilon) < 1.0 or not len(crit):
        return None
    pairs = np.asarray(pairs).reshape(-1, 2)
    n, k = mdp.n_states, mdp.n_actions
    weights = validate_weights(weights, len(pairs))
    C = (dc_weight_table(pairs, crit, n, k, epsilon, xi, enhanced=enhance, weights=weights)[0] if table is None
         else table)
    moved = []
    for s in np.unique(crit[:, 0]):
        at = pairs[:, 0] == s
        row = dc_weight_table(pairs[at], crit[:0], n, k, epsilon, xi, enhanced=enhance, weights=weights[at])[0][s]
        lev = float(np.abs(row - C[s]).sum())
        if lev >= float(leverage):
            moved.append((-lev, int(s), row))
    if not moved or int(refits) < 1:
        return None
    tables = []
    for _, s, row in sorted(moved, key=lambda m: m[:2])[:int(refits)]:
        without = C.copy()
        without[s] = row
        tables.append((s, without))
    local = dict(local or {}, l2=l2)
    refits = np.array([fit_table(mdp, without, beta, theta, restarts=0, warm=warm, **local).theta
                       for _, without in tables])
    sets = optimal_sets(mdp, np.vstack([theta, refits]), start=hard_q(mdp, mdp.reward(theta))[1])
    picked = [i for i, (s, _) in enumerate(tables) if not np.any(sets[1 + i, s] & sets[0, s])]
    if not picked:
        return None
    where = np.array([tables[i][0] for i in picked], dtype=np.int64)
    alternative = np.array([sets[1 + i, s] for i, s in zip(picked, where)])
    estimate = sets[0, where]
    apart = ~np.any(sets[1:][picked] & sets[0][None], axis=2)                     # (D, n)
    return Doubt(where, alternative, estimate, doubt_log_odds(crit, where, alternative, estimate, epsilon),
                 apart.sum(axis=1) - 1, refits[picked])


class QueryTable:
    """The active rule for one posterior: its draws, their optimal sets, and the query
    table ``U (n, k)`` for the critiques received since (steps 2–4 of the module docstring).

    ``epsilon`` is the learner's assumed feedback error (§4). ``doubt`` the :class:`Doubt` of
    the estimate (step 6; :func:`doubts`), or ``None``. Deterministic for a given ``rng``.
    :func:`query_table` builds one from an MLIRLDC estimate.
    """

    def __init__(self, mdp: TabularMDP, posterior: Posterior, *, epsilon=0.0, rng=None, samples=SAMPLES,
                 min_epsilon=MIN_EPSILON, discount=QUERY_DISCOUNT, bad_weight=BAD_WEIGHT, restart=True,
                 doubt=None):
        if not 0.0 <= epsilon < 1.0:
            raise ValueError(f"epsilon: must be in [0, 1), got {epsilon}")
        if samples < 1:
            raise ValueError(f"samples: must be ≥ 1, got {samples}")
        if not 0.0 <= discount < 1.0:
            raise ValueError(f"discount: must be in [0, 1), got {discount}")
        if not 0.0 <= bad_weight <= 1.0:
            raise ValueError(f"bad_weight: must be in [0, 1], got {bad_weight}")
        if doubt is not None and not 0.0 < epsilon < 1.0:
            raise ValueError(f"doubt: needs a feedback error 0 < ε < 1 (the teacher may err), got ε = {epsilon}")
        self.mdp = mdp
        self.posterior = posterior
        self.epsilon = float(epsilon)
        self.discount = float(discount)
        self.noise = max(self.epsilon, float(min_epsilon))
        self.thetas = posterior.sample(rng, int(samples))
        start = hard_q(mdp, mdp.reward(posterior.mean))[1]
        self.optimal = optimal_sets(mdp, self.thetas, start=start)          # (J, n, k)
        self.bad_weight = float(bad_weight)
        self.restart = absorbing_states(mdp) if restart else None
        self._log_w = np.zeros(len(self.thetas))
        self.doubt = doubt
        self._seen = 0
        self._V = None
        self._refresh()

    def _refresh(self):
        w = np.exp(self._log_w - self._log_w.max())
        self.weights = w / w.sum()
        self.share = np.einsum("j,jsa->sa", self.weights, self.optimal)
        d = self.doubt
        if d is None:
            self.info = information_gain(self.share, self.epsilon, self.bad_weight)
        else:                                            # step 6
            from scipy.special import expit              # here, not at import: scipy.special is ~0.1 s
            delta = expit(d.log_odds)                    # the chance the critiques there mislead
            self.share[d.states] = (1.0 - delta[:, None]) * self.share[d.states] + delta[:, None] * d.alternative
            self.info = information_gain(self.share, self.epsilon, self.bad_weight)
            both = information_gain(np.column_stack([1.0 - delta, delta]), self.epsilon, self.bad_weight)
            side = np.where(d.estimate & ~d.alternative, both[:, :1],
                            np.where(d.alternative & ~d.estimate, both[:, 1:], 0.0))
            self.info[d.states] += d.reach[:, None] * side     # the answer decides the other states too
        self.table, self._V = steer(self.mdp, self.info, self.discount, restart=self.restart, warm=self._V)

    def observe(self, critiques):
        """Reweight the draws by the critiques ``(M, 3)`` received since the estimate (those
        already seen are skipped: pass the whole running list) and return :attr:`table`."""
        c = np.asarray(critiques).reshape(-1, 3)
        if len(c) > self._seen:
            new = validate_critiques(c[self._seen:], self.mdp.n_states, self.mdp.n_actions)
            agree = self.optimal[:, new[:, 0], new[:, 1]] == (new[:, 2] > 0)[None, :]   # (J, M')
            self._log_w += np.where(agree, np.log1p(-self.noise), np.log(self.noise)).sum(axis=1)
            if self.doubt is not None:
                d = self.doubt
                self.doubt = d._replace(log_odds=d.log_odds + doubt_log_odds(new, d.states, d.alternative,
                                                                             d.estimate, self.epsilon))
            self._seen = len(c)
            self._refresh()
        return self.table


def query_table(mdp: TabularMDP, C, beta, theta, *, epsilon=0.0, l2=DEFAULT_L2, warm=None, temper=TEMPER,
                prior_scale=PRIOR_SCALE, **options) -> QueryTable:
    """The :class:`QueryTable` of the estimate ``theta`` of the §5 objective with weights ``C``."""
    posterior = laplace_posterior(mdp, np.asarray(C, dtype=float), beta, theta, l2=l2, warm=warm,
                                  temper=temper, prior_scale=prior_scale)
    return QueryTable(mdp, posterior, epsilon=epsilon, **options)


def for_data(mdp: TabularMDP, pairs, critiques, beta, theta, *, epsilon=0.0, xi=DEFAULT_XI, enhance=True,
             l2=DEFAULT_L2, warm=None, leverage=LEVERAGE, refits=DOUBT_REFITS, local=None, weights=None,
             own=None, fit_epsilon=None, **options) -> QueryTable:
    """The :class:`QueryTable` of an MLIRLDC estimate ``theta`` of ``D_T ∪ D_L`` (``pairs``, their
    own ``weights``: :func:`irldc_core.feedback.pair_weights`) and ``F`` (``critiques``): the §5
    weight table rebuilt as the fit built it, with the doubts of step 6 (``leverage=None``: none,
    an ablation; ``refits``, ``local``: :func:`doubts`). ``epsilon`` is the teacher's error the
    query rule assumes (steps 3 and 6); ``fit_epsilon`` the ε the fit used (default ``epsilon``; a
    number, or ``"estimate"``: estimated from ``critiques`` as the fit did). Where the fit weighed
    a state's critiques as possible slips (:func:`irldc_core.feedback.dc_table`), the posterior
    and the doubts read its responsibility-weighted table at θ̂ (the mixture's weights held there)."""
    epsilon = resolve_epsilon(epsilon, critiques)
    fit_epsilon = epsilon if fit_epsilon is None else resolve_epsilon(fit_epsilon, critiques)
    C, _ = dc_table(pairs, critiques, mdp.n_states, mdp.n_actions, fit_epsilon, xi, enhanced=enhance,
                    weights=weights, own=own)
    if isinstance(C, SlipTable):
        C = effective_table(C, soft_solve(mdp, theta, beta, warm=warm, jacobian=False).log_pi)
    doubt = None if leverage is None else doubts(mdp, pairs, critiques, beta, theta, epsilon=epsilon, xi=xi,
                                                 enhance=enhance, l2=l2, warm=warm, leverage=leverage,
                                                 refits=refits, table=C, local=local, weights=weights)
    return query_table(mdp, C, beta, theta, epsilon=epsilon, l2=l2, warm=warm, doubt=doubt, **options)


def local_fit_options(options) -> dict:
    """The options of ``options`` that the single-start optimiser
    :func:`irldc_core.likelihood.fit_from` takes (``method``, ``max_iter``, ``tol``, …), without
    ``l2`` (passed on its own) and without those of the restarts, which a refit of step 6 does not run."""
    own = {name for name, p in inspect.signature(fit_from).parameters.items() if p.kind is p.KEYWORD_ONLY}
    return {key: value for key, value in dict(options).items() if key in own - {"l2", "warm"}}


def for_learner(learner, demos, experience, critiques, **options) -> QueryTable:
    """The :class:`QueryTable` of an IRLDC learner (:class:`irldc_core.framework.IRLDCLearner`
    or a subclass) at its current θ, for the data it was fitted to."""
    try:
        mdp, beta, theta = learner.mdp, learner.beta, learner.theta
    except AttributeError:
        raise ValueError(f"exploration 'active' needs an IRLDC learner (θ, β, ε), not {type(learner).__name__}") from None
    weighted = getattr(learner, "weighted_pairs", None)
    if weighted is not None:
        pairs, weights = weighted(demos, experience)
        options.setdefault("own", np.arange(len(pairs)) >= len(demos))
    else:
        use_experience = getattr(learner, "use_experience", True)
        pairs = np.concatenate([demos, experience]) if use_experience and len(experience) else demos
        weights = None
    fit_options = getattr(learner, "fit_options", {})
    options.setdefault("local", local_fit_options(fit_options))
    hat = getattr(learner, "epsilon_hat", None)        # the ε of its last fit
    if hat is None:                                     # none yet: the ε its fits take
        hat = ESTIMATE if getattr(learner, "epsilon_mode", None) == ESTIMATE else getattr(learner, "epsilon", 0.0)
    options.setdefault("fit_epsilon", hat)
    return for_data(mdp, pairs, critiques, beta, theta, epsilon=assumed_epsilon(learner, critiques),
                    xi=getattr(learner, "xi", DEFAULT_XI), enhance=getattr(learner, "enhance", True),
                    l2=fit_options.get("l2", DEFAULT_L2), warm=getattr(learner, "_sol", None), weights=weights,
                    **options)


def assumed_epsilon(learner, critiques) -> float:
    """The feedback error ε the query rule assumes of a learner's teacher: its ``epsilon`` when it is
    known; when the learner estimates it (``epsilon_mode="estimate"``, :class:`irldc_core.framework.IRLDCLearner`),
    the error its ``critiques`` show without the prior (:func:`irldc_core.feedback.observed_epsilon`:
    0 until a pair has been both approved and disapproved); 0 for a learner without one. (With the
    fit's estimate, prior included, the active arm reached teacher level at A5 10 critiques later on
    two of four seeds: docs/RESULTS.md, "A teacher who slips".)"""
    if getattr(learner, "epsilon_mode", None) == ESTIMATE:
        return observed_epsilon(critiques)
    return resolve_epsilon(getattr(learner, "epsilon", 0.0), critiques)


def for_estimator(estimator, **options) -> QueryTable:
    """The :class:`QueryTable` of an :class:`irldc_core.estimator.Estimator` at its last fit; the
    draws are seeded by its ``seed`` and update count, so a replay draws the same."""
    p = estimator.params
    pairs, critiques = estimator.data()
    fit = estimator.last_fit
    options.setdefault("rng", np.random.default_rng([int(p["seed"]), int(estimator.updates)]))
    options.setdefault("local", local_fit_options({"max_iter": p["max_iter"]}))
    options.setdefault("own", ~np.asarray(estimator._demonstrated, dtype=bool))
    epsilon = observed_epsilon(critiques) if p["epsilon_mode"] == ESTIMATE else float(p["epsilon"])   # assumed_epsilon
    options.setdefault("fit_epsilon", estimator.epsilon_hat)
    return for_data(estimator.mdp, pairs, critiques, p["beta"], estimator.theta, epsilon=epsilon, xi=p["xi"],
                    warm=None if fit is None else fit.solution, weights=estimator.pair_weights(), **options)


def worth_asking(information, threshold=ASK_THRESHOLD):
    """Whether a critique of a decision is worth requesting (step 5 of the module docstring):
    ``I_w(s, a) ≥ threshold`` bits, for the chosen pair's ``information`` (a number or an array,
    elementwise). ``threshold = 0`` always asks."""
    if not threshold >= 0.0:
        raise ValueError(f"ask_threshold: must be ≥ 0 bits, got {threshold}")
    return np.asarray(information, dtype=float) >= float(threshold)


def anything_to_ask(information, threshold=ASK_THRESHOLD) -> bool:
    """Whether some pair of the information table ``I_w (n, k)`` is worth a critique (step 5)."""
    return bool(np.any(worth_asking(information, threshold)))


def information_from_table(mdp: TabularMDP, table, discount=QUERY_DISCOUNT, *, restart=True):
    """``I_w (n, k)`` recovered from the query table ``U`` of :func:`steer` (step 4 inverted):

        I(s, a) = U(s, a) − γ_q Σ_s' T[s, a, s'] V(s'),   V(s) = max_b U(s, b)

    with ``V(s) = Σ μ0 V`` at the absorbing states (``restart``, as :class:`QueryTable` steers).
    ``U`` is the fixed point to the tolerance of :func:`steer`, so the recovery is exact to
    ``γ_q · tol · scale · (1 − γ_q)`` (below 1e-6 bit at its defaults); clipped at 0. It needs the
    MDP the estimator planned on: with another transition model it is off by ``γ_q (T − T') V``.
    """
    U = np.asarray(table, dtype=float)
    n, k = mdp.n_states, mdp.n_actions
    if U.shape != (n, k):
        raise ValueError(f"query table: expected shape ({n}, {k}), got {U.shape}")
    if discount == 0:
        return U.copy()
    V = U.max(axis=1)
    ends = absorbing_states(mdp) if restart else None
    if ends is not None and np.any(ends):
        V[ends] = mdp.start @ V
    return np.maximum(U - float(discount) * np.asarray(mdp.P @ V).reshape(n, k), 0.0)
