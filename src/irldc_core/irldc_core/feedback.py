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

**A teacher who slips (project rule; issue 28).** With §4 alone one critique gives
``π_T ≈ 1`` to its action whatever ε is (the min-subtraction removes the equal credits of
the others), and §5 then moves every pair of its state there: one wrong key can outweigh
the demonstrations. So when ε > 0 the critiques of each critiqued state ``s`` are weighed
as two hypotheses (:class:`~irldc_core.likelihood.SlipTable`): they are right (the §5 row
``C^R[s]`` as above) or they are all slips (``C^W[s]``, the row as if no critique had come
at ``s``: every demonstration pair at its own action with ``π_T = 1/k``, and none of the
learner's steps there, which joined ``D_L`` only with their critiques, §6). With ``n_s`` critiques at ``s``
the prior of the slips is ``ρ_s = ε^{n_s} / (ε^{n_s} + (1 − ε)^{n_s})`` and the fit
maximises the per-state mixture

    J_s(θ) = log( (1 − ρ_s) exp L^R_s(θ) + ρ_s exp L^W_s(θ) ),   L^h_s = Σ_a C^h[s,a] log π_θ(a|s),

so ignoring a critique costs at most ``−log ρ_s`` (2.3 nats for one critique at ε = 0.1):
a wrong one the rest of the data contradict is outvoted, a right one they support is
followed. Its gradient is the §3 gradient of the responsibility-weighted table
``γ_s C^R[s] + (1 − γ_s) C^W[s]``, ``γ_s = (1 − ρ_s) e^{L^R_s} / e^{J_s}``. With ε = 0,
``ρ_s = 0`` and the objective is §5's exactly.

**ε estimated (project rule, the default of the Estimator and of IRLDCLearner).** The
error rate is not known in advance: ``epsilon="estimate"`` (:data:`ESTIMATE`) takes the
maximum a posteriori ε of the critiques themselves (:func:`estimate_epsilon`): two
critiques of the same pair disagree only if one of them is a slip (§11's teacher flips
each answer independently), whatever θ, so the repeated pairs identify ε without
trusting the fit; a Beta prior (:data:`EPSILON_PRIOR`, mode 0.1) stands in before any
pair is repeated. It never reads θ, so the learner cannot explain its own model's
errors away as the teacher's.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from .likelihood import DEFAULT_BETA, FitResult, SlipTable, fit_from, fit_table, validate_pairs, validate_weights
from .mdp import TabularMDP
from .planning import hard_q, optimal_action_sets

DEFAULT_XI = 1e-3
DEMO_WEIGHT = 0.25      # a demonstration pair's weight in L_DC against a critiqued learner pair's 1 (module docstring)
ESTIMATE = "estimate"   # epsilon="estimate": ε from the critiques (module docstring, "ε estimated")
EPSILON_MODES = (ESTIMATE, "known")     # the Estimator's epsilon_mode: estimated, or the number `epsilon`
# Beta(a, b) prior of the estimated ε: mode (a − 1)/(a + b − 2) = 0.05, about 10 critiques of evidence
# (docs/RESULTS.md, "A teacher who slips": mode 0.1 forgave more single slips but was slower at ε = 0).
EPSILON_PRIOR = (1.5, 10.5)
EPSILON_RANGE = (1e-3, 0.5)     # the estimate's range: above ½ the answers would mean their opposite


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


def _pair_counts(critiques):
    """``(goods, bads)`` per distinct critiqued (state, action) pair of ``critiques (M, 3)``."""
    c = np.asarray(critiques, dtype=np.int64).reshape(-1, 3)
    if not len(c):
        return np.zeros(0), np.zeros(0)
    _, inverse = np.unique(c[:, :2], axis=0, return_inverse=True)
    inverse = inverse.ravel()
    goods = np.bincount(inverse, weights=(c[:, 2] > 0).astype(float))
    bads = np.bincount(inverse, weights=(c[:, 2] < 0).astype(float))
    return goods, bads


def epsilon_log_posterior(epsilon, goods, bads, prior=EPSILON_PRIOR):
    """``(ℓ(ε), dℓ/dε)``: the log posterior of the teacher's error ε (up to a constant) given the
    ``goods`` and ``bads`` (arrays, one entry per critiqued pair) of each critiqued pair (module
    docstring, "ε estimated"). The teacher of §4/§11 answers each critique right with probability
    1 − ε; the pair's truth (optimal or not) is unknown, each with probability ½:

        ℓ(ε) = Σ_pairs log( ½ (1−ε)^g ε^b + ½ ε^g (1−ε)^b ) + (a−1) log ε + (b₀−1) log(1−ε)

    A pair critiqued once adds the constant log ½: only repeated pairs inform ε."""
    eps = float(epsilon)
    g, b = np.asarray(goods, dtype=float), np.asarray(bads, dtype=float)
    le, l1 = np.log(eps), np.log1p(-eps)
    x = g * l1 + b * le          # the pair is optimal: its goods right, its bads slips
    y = g * le + b * l1          # it is not
    top = np.logaddexp(x, y)
    r = np.exp(x - top)          # the responsibility of "optimal"
    a, b0 = prior
    value = float(np.sum(top + np.log(0.5)) + (a - 1) * le + (b0 - 1) * l1)
    # d/dε of x is b/ε − g/(1−ε); of y, g/ε − b/(1−ε)
    dx, dy = b / eps - g / (1 - eps), g / eps - b / (1 - eps)
    deriv = float(np.sum(r * dx + (1 - r) * dy) + (a - 1) / eps - (b0 - 1) / (1 - eps))
    return value, deriv


def estimate_epsilon(critiques, prior=EPSILON_PRIOR) -> float:
    """The maximum a posteriori feedback error ε of ``critiques (M, 3)``
    (:func:`epsilon_log_posterior`), within :data:`EPSILON_RANGE`; the prior's mode with no
    repeated pair."""
    goods, bads = _pair_counts(critiques)
    repeated = goods + bads > 1
    lo, hi = EPSILON_RANGE
    if not np.any(repeated):
        a, b0 = prior
        return float(np.clip((a - 1) / (a + b0 - 2), lo, hi))
    g, b = goods[repeated], bads[repeated]
    from scipy.optimize import minimize_scalar      # here, not at import (see likelihood.fit_from)
    res = minimize_scalar(lambda e: -epsilon_log_posterior(e, g, b, prior)[0], bounds=(lo, hi), method="bounded",
                          options={"xatol": 1e-5})
    return float(res.x)


def observed_epsilon(critiques) -> float:
    """The error the critiques themselves show, without the prior: 0 while no critiqued pair has
    both a "good" and a "bad", else the maximum likelihood ε of :func:`epsilon_log_posterior`
    (flat prior). What the active rule assumes of a teacher whose ε is estimated
    (:func:`irldc_core.active.assumed_epsilon`): the prior's 0.05 is the fit's reason to forgive
    a lone critique, not evidence that the teacher errs (docs/RESULTS.md, "A teacher who slips")."""
    goods, bads = _pair_counts(critiques)
    if not np.any((goods > 0) & (bads > 0)):
        return 0.0
    return estimate_epsilon(critiques, prior=(1.0, 1.0))


def resolve_epsilon(epsilon, critiques) -> float:
    """The ε a fit uses: ``epsilon`` itself when it is a number (ε known), else
    :func:`estimate_epsilon` of ``critiques`` (``epsilon="estimate"``)."""
    if isinstance(epsilon, str):
        if epsilon != ESTIMATE:
            raise ValueError(f"epsilon: expected a number in [0, 1) or {ESTIMATE!r}, got {epsilon!r}")
        return estimate_epsilon(critiques)
    return float(epsilon)


def slip_log_priors(critiques, n_states, epsilon):
    """``(log(1 − ρ), log ρ)`` (n,) each: the prior that the critiques at each state are all slips,
    ``ρ_s = ε^{n_s} / (ε^{n_s} + (1 − ε)^{n_s})`` with ``n_s`` critiques there (module docstring);
    ``ρ_s = 0`` (log −inf) where no critique came or ε = 0."""
    c = np.asarray(critiques, dtype=np.int64).reshape(-1, 3)
    n_s = np.bincount(c[:, 0], minlength=n_states).astype(float) if len(c) else np.zeros(n_states)
    log_right = np.zeros(n_states)
    log_wrong = np.full(n_states, -np.inf)
    eps = float(epsilon)
    if eps <= 0.0:
        return log_right, log_wrong
    at = n_s > 0
    a, b = n_s[at] * np.log(eps), n_s[at] * np.log1p(-eps)
    top = np.logaddexp(a, b)
    log_wrong[at], log_right[at] = a - top, b - top
    return log_right, log_wrong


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


def dc_table(demos, critiques, n_states, n_actions, epsilon, xi=DEFAULT_XI, *, enhanced=True, weights=None,
             own=None):
    """The weights of the fit of ``L_DC`` with a teacher who may slip (module docstring): the §5
    table :func:`dc_weight_table` with error ``epsilon`` (a number) when ε = 0 or there is no
    critique, else a :class:`~irldc_core.likelihood.SlipTable` of it and of the rows without
    the critiques. ``own (N,)``: True for the pairs of ``D_L`` (the learner's critiqued steps),
    left out of the rows without the critiques (default: none known, every pair kept).
    Returns ``(table, π_T)``."""
    C, pi_T = dc_weight_table(demos, critiques, n_states, n_actions, epsilon, xi, enhanced=enhanced, weights=weights)
    crit = validate_critiques(critiques, n_states, n_actions)
    if float(epsilon) <= 0.0 or not len(crit):
        return C, pi_T
    wrong = C.copy()
    at = np.unique(crit[:, 0])
    pairs = validate_pairs(demos, n_states, n_actions, "demos")
    w = validate_weights(weights, len(pairs))
    inside = np.isin(pairs[:, 0], at)
    if own is not None:
        own = np.asarray(own, dtype=bool).ravel()
        if own.shape != (len(pairs),):
            raise ValueError(f"own: expected {len(pairs)} flags, one per pair, got shape {own.shape}")
        inside &= ~own
    # the rows as if no critique had come there: each pair at its own action with π_T = 1/k (§4, U ≡ 0)
    plain = np.bincount(pairs[inside, 0] * n_actions + pairs[inside, 1], weights=w[inside] / n_actions,
                        minlength=n_states * n_actions).reshape(n_states, n_actions)
    wrong[at] = plain[at]
    log_right, log_wrong = slip_log_priors(crit, n_states, epsilon)
    return SlipTable(C, wrong, log_right, log_wrong), pi_T


RESTART_WHEN = ("always", "contradicted")
# When MLIRLDC runs the restarts of its fit (project rule; docs/RESULTS.md, "Restarted fits"): only when the
# warm start's optimum contradicts more than this share of the critiques, whatever ε (until issue 28 the
# limit was ε + margin; at ε = 0.2 known that restarted too rarely: docs/RESULTS.md, "A teacher who slips").
DEFAULT_RESTART = "contradicted"
RESTART_MARGIN = 0.1
# ... and only when at least this many critiques are contradicted: one contradicted critique is what one
# slip looks like, and a restart would find the basin that obeys it (issue 28; docs/RESULTS.md, "A teacher
# who slips"). A batch of 10 critiques needs 2 contradicted to exceed the margin anyway.
RESTART_MIN_CONTRADICTED = 2


def should_restart(share, n_critiques) -> bool:
    """Whether a fit whose warm optimum contradicts a ``share`` of its ``n_critiques`` critiques
    (:func:`contradiction`) runs its restarts: the share above :data:`RESTART_MARGIN` (with a
    tolerance of 1e-9) and at least :data:`RESTART_MIN_CONTRADICTED` critiques contradicted."""
    return share > RESTART_MARGIN + 1e-9 and share * n_critiques >= RESTART_MIN_CONTRADICTED - 1e-9


def contradiction(optimal, critiques) -> float:
    """The share of critiques ``(s, a, f)`` that the optimal actions ``optimal (n, k)`` (boolean, ties
    kept: :func:`irldc_core.planning.optimal_action_sets` of hard planning, §8) contradict: a "good"
    (+1) to an action that is not optimal at ``s``, or a "bad" (−1) to one that is (0 with none).

    The teacher of §4 answers against the optimal actions with probability ε, so a θ̂ with the
    teacher's optimal actions contradicts a share ε of the critiques in expectation; a fit that
    contradicts clearly more ignores what the teacher said, and a better basin may explain it
    (``restart="contradicted"`` of :func:`mlirldc`: restarts when the share exceeds
    ``RESTART_MARGIN``, whatever ε: with ε estimated, ε + margin restarted too rarely early on, and at
    ε = 0.2 known too rarely throughout; docs/RESULTS.md, "A teacher who slips"). Measured at A5 (16 repetitions, 240 fits): the 6 fits a restart
    improved contradicted 10–40 % of the critiques, 146 of the 240 under 5 %; at most 63 fits
    contradict more than 10 %, 94 more than 5 %. The margin 0.1 skips one of the 6 (exactly 1 of
    10, at the first update; the next update recovers) and at 100 repetitions ends as well as 0.05
    (93 and 91 runs at teacher level by 150; docs/RESULTS.md, "Restarted fits"); 0.2 (measured
    with a variant since reverted) delayed the mean's 0.98 from 80 to 120 critiques. The share is
    compared with a tolerance of 1e-9, so a share equal to the margin is not "more" whatever
    the rounding of the sum."""
    critiques = np.asarray(critiques)
    if critiques.size == 0:
        return 0.0
    s, a, f = critiques[:, 0].astype(np.int64), critiques[:, 1].astype(np.int64), critiques[:, 2]
    good = np.asarray(optimal, dtype=bool)[s, a]
    return float(np.mean(((f > 0) & ~good) | ((f < 0) & good)))


def critique_starts(mdp, demos, critiques, beta, epsilon, xi=DEFAULT_XI, *, enhanced=True, weights=None, own=None,
                    **options):
    """``(1, m)``: the critiques' own start of MLIRLDC's restarts (:mod:`irldc_core.likelihood`, "The
    critiques' own start"; ALGORITHM.md §5 step 4): the optimum from θ = 0 of the §5 table
    (:func:`dc_weight_table`) of the learner's critiqued steps ``D_L`` alone (``own``: the pairs of
    ``D_L``), ``D_T`` left out. ``(0, m)`` when no pair is the learner's. ``options``: those of
    :func:`irldc_core.likelihood.fit_from`."""
    pairs = validate_pairs(demos, mdp.n_states, mdp.n_actions, "demos")
    own = np.zeros(len(pairs), dtype=bool) if own is None else np.asarray(own, dtype=bool).ravel()
    if not own.any():
        return np.zeros((0, mdp.n_features))
    w = validate_weights(weights, len(pairs))
    C, _ = dc_weight_table(pairs[own], critiques, mdp.n_states, mdp.n_actions, epsilon, xi, enhanced=enhanced,
                           weights=w[own])
    return fit_from(mdp, C, beta, np.zeros(mdp.n_features), **options).theta[None, :]


FIT_OPTIONS = ("method", "l2", "max_iter", "tol", "lr", "bound", "solver_tol")   # fit_from's own options


def mlirldc(mdp: TabularMDP, demos, critiques, beta=DEFAULT_BETA, epsilon=0.0, theta0=None, *,
            xi=DEFAULT_XI, enhance=True, restart=DEFAULT_RESTART, weights=None, own=None, critique_start=True,
            **options) -> FitResult:
    """MLIRLDC (§5): the fit from demonstrations ``D_T ∪ D_L`` (``demos (N, 2)``) and
    ``critiques (M, 3)`` with assumed feedback error ``epsilon``, warm-started at ``theta0``;
    θ̂ is ``.theta`` of the :class:`~irldc_core.likelihood.FitResult`, the ε it used ``.epsilon``.

    ``epsilon``: a number (ε known) or ``"estimate"`` (:func:`estimate_epsilon` of the
    critiques). With ε > 0 a critiqued state's critiques may be slips (:func:`dc_table`, module
    docstring; ``own``: the pairs of ``D_L``); with ε = 0 this is §5 as written.

    ``weights (N,)``: the pairs' own weights (:func:`pair_weights`: ``demo_weight`` for the
    demonstrations of ``D_T``; default 1 each, the paper's weighting).
    ``enhance=False`` is the no-enhancement ablation. ``restart``: ``"always"`` runs the
    restarts of every fit; ``"contradicted"`` (:data:`DEFAULT_RESTART`) only when the warm
    start's optimum contradicts a share of the critiques above ``RESTART_MARGIN``
    (:func:`contradiction`); with ``own`` known, the restarts include the critiques' own start
    (:func:`critique_starts`; ``critique_start=False``, an ablation, leaves only the random ones). Options go to :func:`irldc_core.likelihood.fit_table`.
    """
    if restart not in RESTART_WHEN:
        raise ValueError(f"restart: expected one of {', '.join(RESTART_WHEN)}, got {restart!r}")
    crit = validate_critiques(critiques, mdp.n_states, mdp.n_actions)
    epsilon = resolve_epsilon(epsilon, crit)
    C, _ = dc_table(demos, crit, mdp.n_states, mdp.n_actions, epsilon, xi, enhanced=enhance, weights=weights,
                    own=own)
    if critique_start and own is not None:     # the critiques' own start, when the restarts run (irldc_core.likelihood)
        fit_opts = {key: value for key, value in options.items() if key in FIT_OPTIONS}
        options["data_starts"] = lambda: critique_starts(mdp, demos, crit, beta, epsilon, xi, enhanced=enhance,
                                                         weights=weights, own=own, **fit_opts)
    if restart == "contradicted":
        options["restart_if"] = lambda fit: should_restart(
            contradiction(optimal_action_sets(hard_q(mdp, mdp.reward(fit.theta))[0]), crit), len(crit))
    return dataclasses.replace(fit_table(mdp, C, beta, theta0, **options), epsilon=epsilon)
