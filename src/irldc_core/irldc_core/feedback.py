"""The teacher's feedback model and MLIRLDC (ALGORITHM.md §4, §5).

§4: each critique ``(s, a_f, f)`` credits ``f (1 − ε)`` to ``a_f`` and
``f ε / (k − 1)`` to every other action of ``s``; ``U`` sums the credits and

    π_T(a|s) = (U(s,a) − min_b U(s,b) + ξ) / Σ_c (U(s,c) − min_b U(s,b) + ξ)

§5: every pair of ``D_T ∪ D_L`` is enhanced to the teacher's preferred action
(tie rule below) and the likelihood is weighted by ``w · π_T(a*|s)``.

**Demonstration weight (project rule).** ``w`` of §5 step 3 is the pair's share of
step 2 times the pair's own weight: :data:`DEMO_WEIGHT` for a demonstration of
``D_T``, 1 for a critiqued step of the learner's ``D_L`` (:func:`pair_weights`). The
demonstrations are "often not optimal" (ALGORITHM.md §11: at A5 the teacher has wrong
habits in 40 % of the states, and every visit of such a state repeats the same wrong
pair), while a critique judges the action in front of the teacher; with equal weights
100 habitual demonstration pairs outvote the critiques for longer than they should.
Measured on the runs' own data and then along their own paths (docs/RESULTS.md,
"Demonstration weight"): ¼ brings the A5 mean to teacher level after 50 critiques
instead of 80. It changes nothing without critiques (a uniform weight only scales the
objective, and its prior scales with it), so stage 1 is MLIRL as before; ``1`` is the
paper's weighting, kept as an ablation. Against a teacher who only says "bad", use 1: a
"bad" names no action, its pair is split over the others, and at ¼ those split pairs
pull θ toward the uniform policy sooner (the highway study, docs/RESULTS.md). ``mlirldc``
itself weighs every pair 1 unless given ``weights``: it does not know which pairs were
demonstrated (``IRLDCLearner`` and the ``Estimator`` do).
"""

from __future__ import annotations

import numpy as np

from .likelihood import DEFAULT_BETA, FitResult, fit_table, validate_pairs, validate_weights
from .mdp import TabularMDP
from .planning import hard_q, optimal_action_sets

DEFAULT_XI = 1e-3
DEMO_WEIGHT = 0.25      # a demonstration pair's weight in L_DC against a critiqued learner pair's 1 (module docstring)


def pair_weights(demonstrated, demo_weight=DEMO_WEIGHT):
    """The pairs' own weights in ``L_DC`` (module docstring): ``demo_weight`` where
    ``demonstrated`` (a demonstration of ``D_T``), 1 elsewhere (a critiqued step of ``D_L``)."""
    demo_weight = float(demo_weight)
    if not (np.isfinite(demo_weight) and demo_weight > 0):
        raise ValueError(f"demo_weight: must be a positive finite number, got {demo_weight}")
    return np.where(np.asarray(demonstrated, dtype=bool).ravel(), demo_weight, 1.0)


def split_weights(n_demos, n_experience, demo_weight=DEMO_WEIGHT):
    """:func:`pair_weights` of ``D_T`` (``n_demos`` pairs) followed by ``D_L`` (``n_experience``)."""
    return pair_weights(np.arange(int(n_demos) + int(n_experience)) < int(n_demos), demo_weight)


def validate_critiques(critiques, n_states, n_actions, name="critiques"):
    """Integer (M, 3) array of (state, action, ±1), or ValueError naming the row."""
    arr = np.asarray(critiques)
    if arr.size == 0:
        return np.zeros((0, 3), dtype=np.int64)
    if arr.ndim != 2 or arr.shape[1] != 3:
        raise ValueError(f"{name}: expected shape (M, 3) of (state, action, ±1), got {arr.shape}")
    if not np.issubdtype(arr.dtype, np.integer):
        if not np.all(np.isfinite(arr)) or np.any(arr != np.round(arr)):
            raise ValueError(f"{name}: entries must be integers")
    arr = arr.astype(np.int64)
    validate_pairs(arr[:, :2], n_states, n_actions, name)
    bad = np.flatnonzero((arr[:, 2] != 1) & (arr[:, 2] != -1))
    if bad.size:
        raise ValueError(f"{name}: row {bad[0]} has value {arr[bad[0], 2]}, expected +1 (good) or -1 (bad)")
    return arr


def utilities(critiques, n_states, n_actions, epsilon):
    """``U (n, k)``: the summed credits of §4 (with ε = 0, #good − #bad)."""
    epsilon = float(epsilon)
    if not (0.0 <= epsilon < 1.0):
        raise ValueError(f"epsilon: must be in [0, 1), got {epsilon}")
    c = validate_critiques(critiques, n_states, n_actions)
    k = n_actions
    U = np.zeros((n_states, k))
    if len(c) == 0:
        return U
    f = c[:, 2].astype(float)
    other = f * epsilon / (k - 1) if k > 1 else np.zeros_like(f)
    # Every action of s gets the "other" share; the criticised one gets f(1-ε) instead.
    np.add.at(U, c[:, 0], other[:, None] * np.ones(k))
    np.add.at(U, (c[:, 0], c[:, 1]), f * (1.0 - epsilon) - other)
    return U


def teacher_model(critiques, n_states, n_actions, epsilon, xi=DEFAULT_XI):
    """``π_T (n, k)``: the teacher's preference model of §4 (uniform where no critique)."""
    if not xi > 0:
        raise ValueError(f"xi: must be positive, got {xi}")
    U = utilities(critiques, n_states, n_actions, epsilon)
    shifted = U - U.min(axis=1, keepdims=True) + xi
    return shifted / shifted.sum(axis=1, keepdims=True)


def enhance(pairs, pi_T, rtol=1e-9, weights=None):
    """Enhanced demonstrations (§5 step 2): ``(pairs (N', 2), shares (N',))``.

    Each ``(s, a)`` becomes ``(s, a*)``, ``a* = argmax_b π_T(b|s)``. **(project rule)**
    If ``a`` is among the maximisers it is kept; otherwise the pair is split evenly
    over the tied maximisers, each part carrying ``1/#ties``. ``weights (N,)``: the
    pairs' own weights (default 1), carried into their parts' shares.
    """
    n, k = pi_T.shape
    pairs = validate_pairs(pairs, n, k)
    weights = validate_weights(weights, len(pairs))
    if len(pairs) == 0:
        return pairs, np.zeros(0)
    rows = pi_T[pairs[:, 0]]
    best = rows.max(axis=1, keepdims=True)
    is_max = rows >= best * (1.0 - rtol)
    keep = is_max[np.arange(len(pairs)), pairs[:, 1]]
    kept = pairs[keep]
    split_idx, split_act = np.nonzero(is_max[~keep])
    moved_states = pairs[~keep][split_idx, 0]
    ties = is_max[~keep].sum(axis=1)[split_idx]
    out = np.concatenate([kept, np.column_stack([moved_states, split_act])]).astype(np.int64)
    shares = np.concatenate([weights[keep], weights[~keep][split_idx] / ties])
    return out, shares


def dc_weight_table(demos, critiques, n_states, n_actions, epsilon, xi=DEFAULT_XI, *, enhanced=True,
                    weights=None):
    """``C[s, a] = Σ w · π_T(a|s)`` over the enhanced pairs: the weights of ``L_DC`` (§5 step 3).

    ``weights (N,)``: the pairs' own weights (:func:`pair_weights`; default 1 each).
    ``enhanced=False`` (an ablation) skips step 2 and weights the pairs as demonstrated.
    """
    pi_T = teacher_model(critiques, n_states, n_actions, epsilon, xi)
    if enhanced:
        pairs, shares = enhance(demos, pi_T, weights=weights)
    else:
        pairs = validate_pairs(demos, n_states, n_actions, "demos")
        shares = validate_weights(weights, len(pairs))
    w = shares * pi_T[pairs[:, 0], pairs[:, 1]] if len(pairs) else shares
    flat = np.bincount(pairs[:, 0] * n_actions + pairs[:, 1], weights=w, minlength=n_states * n_actions)
    return flat.reshape(n_states, n_actions), pi_T


RESTART_WHEN = ("always", "contradicted")
# When MLIRLDC runs the restarts of its fit (project rule; docs/RESULTS.md, "Restarted fits"): only when the
# warm start's optimum contradicts more critiques than the teacher's assumed error ε explains, by this margin.
DEFAULT_RESTART = "contradicted"
RESTART_MARGIN = 0.1


def contradiction(optimal, critiques) -> float:
    """The share of critiques ``(s, a, f)`` that the optimal actions ``optimal (n, k)`` (boolean, ties
    kept: :func:`irldc_core.planning.optimal_action_sets` of hard planning, §8) contradict: a "good"
    (+1) to an action that is not optimal at ``s``, or a "bad" (−1) to one that is (0 with none).

    The teacher of §4 answers against the optimal actions with probability ε, so a θ̂ with the
    teacher's optimal actions contradicts a share ε of the critiques in expectation; a fit that
    contradicts clearly more ignores what the teacher said, and a better basin may explain it
    (``restart="contradicted"`` of :func:`mlirldc`: restarts when the share exceeds
    ``ε + RESTART_MARGIN``). Measured at A5 (16 repetitions, 240 fits): the 6 fits a restart
    improved contradicted 10–40 % of the critiques, 146 of the 240 under 5 %; at most 63 fits
    contradict more than 10 %, 94 more than 5 %. The margin 0.1 skips one of the 6 (exactly 1 of
    10, at the first update; the next update recovers) and at 100 repetitions ends as well as 0.05
    (93 and 91 runs at teacher level by 150; docs/RESULTS.md, "Restarted fits"); 0.2 (measured
    with a variant since reverted) delayed the mean's 0.98 from 80 to 120 critiques. The share is
    compared with a tolerance of 1e-9, so a share equal to ε + margin is not "more" whatever
    the rounding of the sum."""
    critiques = np.asarray(critiques)
    if critiques.size == 0:
        return 0.0
    s, a, f = critiques[:, 0].astype(np.int64), critiques[:, 1].astype(np.int64), critiques[:, 2]
    good = np.asarray(optimal, dtype=bool)[s, a]
    return float(np.mean(((f > 0) & ~good) | ((f < 0) & good)))


def mlirldc(mdp: TabularMDP, demos, critiques, beta=DEFAULT_BETA, epsilon=0.0, theta0=None, *,
            xi=DEFAULT_XI, enhance=True, restart=DEFAULT_RESTART, weights=None, **options) -> FitResult:
    """MLIRLDC (§5): the fit from demonstrations ``D_T ∪ D_L`` (``demos (N, 2)``) and
    ``critiques (M, 3)`` with assumed feedback error ``epsilon``, warm-started at ``theta0``;
    θ̂ is ``.theta`` of the :class:`~irldc_core.likelihood.FitResult`.

    ``weights (N,)``: the pairs' own weights (:func:`pair_weights`: ``demo_weight`` for the
    demonstrations of ``D_T``; default 1 each, the paper's weighting).
    ``enhance=False`` is the no-enhancement ablation. ``restart``: ``"always"`` runs the
    restarts of every fit; ``"contradicted"`` (:data:`DEFAULT_RESTART`) only when the warm
    start's optimum contradicts a share of the critiques above ``epsilon + RESTART_MARGIN``
    (:func:`contradiction`). Options go to
    :func:`irldc_core.likelihood.fit_table`.
    """
    if restart not in RESTART_WHEN:
        raise ValueError(f"restart: expected one of {', '.join(RESTART_WHEN)}, got {restart!r}")
    C, _ = dc_weight_table(demos, critiques, mdp.n_states, mdp.n_actions, epsilon, xi, enhanced=enhance,
                           weights=weights)
    if restart == "contradicted":
        crit = validate_critiques(critiques, mdp.n_states, mdp.n_actions)
        limit = float(epsilon) + RESTART_MARGIN
        options["restart_if"] = lambda fit: contradiction(
            optimal_action_sets(hard_q(mdp, mdp.reward(fit.theta))[0]), crit) > limit + 1e-9
    return fit_table(mdp, C, beta, theta0, **options)
