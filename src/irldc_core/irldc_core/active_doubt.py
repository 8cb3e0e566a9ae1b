"""Step 6 of active critiques (:mod:`irldc_core.active`, docs/LIBRARY.md, "Active critiques, step by step"):
doubting the critiques that decide a state, by refitting the estimate without them."""

from __future__ import annotations

import inspect
from typing import NamedTuple

import numpy as np

from .feedback import DEFAULT_XI, dc_weight_table
from .likelihood import DEFAULT_L2, fit_from, fit_table, validate_weights
from .mdp import TabularMDP
from .planning import hard_q
from .active_posterior import optimal_sets

LEVERAGE = 2.0                # pairs of §5 weight a state's critiques must move to be doubted (step 6)
DOUBT_REFITS = 4              # refits per estimate at most, the states of largest leverage first (step 6);
# 8 measured on the feedback-error study's active arms (100 repetitions, seed 0): ε = 0.1 within 0.002 of 4,
# ε = 0.3 up to 0.038 below it from 50 to 260 critiques and 0.013 above at 300 — no gain for twice the refits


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


def local_fit_options(options) -> dict:
    """The options of ``options`` that the single-start optimiser
    :func:`irldc_core.likelihood.fit_from` takes (``method``, ``max_iter``, ``tol``, …), without
    ``l2`` (passed on its own) and without those of the restarts, which a refit of step 6 does not run."""
    own = {name for name, p in inspect.signature(fit_from).parameters.items() if p.kind is p.KEYWORD_ONLY}
    return {key: value for key, value in dict(options).items() if key in own - {"l2", "warm"}}
