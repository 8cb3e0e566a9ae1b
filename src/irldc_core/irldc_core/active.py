"""Active critiques: act where a "good" or "bad" teaches the learner the most (issue 15).

``exploration="active"`` keeps a posterior over θ around the MLIRLDC estimate and, in the state it
stands in, takes the action whose critique is expected to tell it the most about which actions are
optimal. Six steps (docs/LIBRARY.md, "Active critiques, step by step", has every formula and the
measurements behind the defaults):

1. the Laplace posterior of the §5 objective (:func:`laplace_posterior`, :mod:`.active_posterior`);
2. the optimal action sets of its draws (:func:`optimal_sets`);
3. the expected information gain of a critique, ``I_w(s, a)``, a "bad" weighted ``w``
   (:func:`information_gain`), the draws reweighted by each critique of the batch;
4. steering within the task: ``U(s, a) = I(s, a) + γ_q Σ T V(s')`` (:func:`steer`);
5. asking only when ``I_w(s, a) ≥ τ`` (:func:`worth_asking`, budget mode);
6. doubting a critique that decides a state (:func:`doubts`, :mod:`.active_doubt`).

:class:`QueryTable` holds steps 1–2 (and the doubts of step 6) for one estimate and returns the
``(n, k)`` table ``U`` for the critiques received since (a lookup when none arrived).
"""

from __future__ import annotations

import numpy as np

from .feedback import DEFAULT_XI, ESTIMATE, dc_table, observed_epsilon, resolve_epsilon, validate_critiques
from .likelihood import DEFAULT_L2, SlipTable, effective_table
from .mdp import TabularMDP
# steps 1–2 and 6 in their own modules, re-exported: the public API is this module's
from .active_doubt import (DOUBT_REFITS, LEVERAGE, Doubt, doubt_log_odds, doubts, local_fit_options)  # noqa: F401
from .active_posterior import (BATCHED_MAX_STATES, FD_STEP, PRIOR_SCALE, TEMPER, Objective, Posterior,  # noqa: F401
                               gaussian, laplace_posterior, negative_hessian, objective, optimal_sets)
from .planning import hard_q, soft_solve

# Defaults of the query rule, chosen on small A5 grid runs (12–48 repetitions of 60 critiques, tuning
# seeds): γ_q 0.8 against 0, 0.5, 0.95; temper 1 against ¼ and 4; 32 draws against 64; min_epsilon
# 0.05 against 0.2; bad_weight ½ against ¼ and 1 (step 3). Differences other than bad_weight's were
# within the noise of those runs.
SAMPLES = 32
MIN_EPSILON = 0.05
BAD_WEIGHT = 0.5
QUERY_DISCOUNT = 0.8
ASK_THRESHOLD = 0.0           # bits; 0: every decision asks for a critique (step 5)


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
