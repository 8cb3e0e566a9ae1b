"""A teacher who slips (issue 28; irldc_core.feedback's module docstring): the feedback error ε
estimated from the critiques, and the per-state slip mixture that forgives one wrong critique."""

import functools

import numpy as np
import pytest

from irldc_core import GridWorld, TabularMDP, framework
from irldc_core.estimator import DEFAULTS, Estimator, Experience, ModeChange
from irldc_core.experiments import STUDIES
from irldc_core.experiments.grid import run_grid_task
from irldc_core.feedback import (EPSILON_PRIOR, ESTIMATE, critique_starts, dc_table, dc_weight_table,
                                 epsilon_log_posterior, estimate_epsilon, mlirldc, slip_log_priors, split_weights)
from irldc_core.framework import IRLDCLearner
from irldc_core.likelihood import SlipTable, fit_from, table_log_likelihood
from irldc_core.planning import hard_q, soft_solve
from irldc_core.teachers import SimulatedTeacher, demonstrations, optimal_actions

BETA = 5.0


def flipped_stream(epsilon, pairs=400, repeats=5, seed=0):
    """``pairs`` random (state, action) pairs, each critiqued ``repeats`` times by §11's teacher with error ε."""
    rng = np.random.default_rng(seed)
    optimal = rng.random((50, 5)) < 0.3
    teacher = SimulatedTeacher(optimal, epsilon, rng=seed + 1)
    s, a = rng.integers(50, size=pairs), rng.integers(5, size=pairs)
    rows = [(x, y, teacher.critique(x, y)) for x, y in zip(s, a) for _ in range(repeats)]
    return np.array(rows, dtype=np.int64)


@pytest.mark.parametrize("epsilon", [0.0, 0.1, 0.3])
def test_the_estimated_error_is_near_the_true_flip_rate_on_enough_data(epsilon):
    """2000 critiques, 5 on each of 400 pairs: the estimate is within 0.02 of the teacher's flip rate."""
    assert estimate_epsilon(flipped_stream(epsilon)) == pytest.approx(epsilon, abs=0.02)


def test_ten_percent_flips_are_told_apart_from_none_on_a_short_stream():
    """60 critiques (20 pairs, 3 each): 10 % flips give a clearly higher estimate than none."""
    none, some = (estimate_epsilon(flipped_stream(e, pairs=20, repeats=3, seed=4)) for e in (0.0, 0.1))
    assert none < 0.05 < some


def test_without_a_repeated_pair_the_estimate_is_the_priors_mode():
    a, b = EPSILON_PRIOR
    assert estimate_epsilon(np.zeros((0, 3), dtype=int)) == pytest.approx((a - 1) / (a + b - 2))
    assert estimate_epsilon([[0, 1, 1], [0, 2, -1], [3, 1, 1]]) == pytest.approx((a - 1) / (a + b - 2))


def test_the_error_posteriors_derivative_matches_finite_differences():
    goods, bads = np.array([3.0, 1, 0, 2]), np.array([0.0, 2, 4, 1])
    for eps in (0.02, 0.1, 0.27, 0.45):
        h = 1e-6
        numeric = (epsilon_log_posterior(eps + h, goods, bads)[0] - epsilon_log_posterior(eps - h, goods, bads)[0]) / (2 * h)
        assert epsilon_log_posterior(eps, goods, bads)[1] == pytest.approx(numeric, rel=1e-6, abs=1e-6)


def test_the_slip_prior_falls_with_every_critique_at_a_state():
    """ρ_s = ε^n / (ε^n + (1 − ε)^n), by hand; 0 where no critique came, and everywhere at ε = 0."""
    crit = [[0, 1, 1], [2, 0, -1], [2, 1, 1]]
    log_right, log_wrong = slip_log_priors(crit, 4, 0.1)
    np.testing.assert_allclose(np.exp(log_wrong), [0.1, 0, 0.01 / 0.82, 0])
    np.testing.assert_allclose(np.exp(log_right) + np.exp(log_wrong), [1, 1, 1, 1])
    assert np.all(np.isneginf(slip_log_priors(crit, 4, 0.0)[1]))


def test_with_no_error_the_table_is_the_papers_and_the_fit_unchanged():
    """ε = 0: no mixture, the §5 table itself (so 'ε = 0 known' is the learner before issue 28)."""
    pairs, crit = np.array([[0, 0], [0, 1], [1, 2]]), np.array([[0, 1, 1]])
    table, _ = dc_table(pairs, crit, 3, 3, 0.0)
    np.testing.assert_array_equal(table, dc_weight_table(pairs, crit, 3, 3, 0.0)[0])
    assert isinstance(dc_table(pairs, crit, 3, 3, 0.1)[0], SlipTable)


def test_the_rows_without_the_critiques_keep_the_demonstrations_and_drop_the_learners_steps():
    """C^W at a critiqued state: each demonstration pair at its own action with weight w/k; the
    learner's own critiqued step is not there (it joined D_L with its critique, §6)."""
    pairs = np.array([[0, 0], [0, 0], [0, 1], [0, 2], [1, 1]])
    own = np.array([False, False, False, True, False])
    table, _ = dc_table(pairs, [[0, 2, 1]], 2, 3, 0.1, weights=[0.25, 0.25, 0.25, 1.0, 0.25], own=own)
    np.testing.assert_allclose(table.wrong[0], np.array([0.5, 0.25, 0]) / 3)
    np.testing.assert_allclose(table.right[0, 2], table.right[0].sum())      # §5: every pair at → 2
    np.testing.assert_allclose(table.wrong[1], table.right[1])         # an uncritiqued row is §5's


def test_the_slip_mixtures_gradient_matches_finite_differences():
    """∇ of Σ_s log((1 − ρ_s) e^{L^R_s} + ρ_s e^{L^W_s}) − the §3 gradient of its effective table — against
    central differences of the mixture objective, on A5-like data with critiques of both signs."""
    g = GridWorld()
    opt = optimal_actions(g.mdp, g.true_theta)
    rng = np.random.default_rng(7)
    demos = demonstrations(g, opt, 60, 0.6, rng).pairs
    exp = demos[rng.choice(len(demos), 12, replace=False)]
    crit = np.column_stack([exp, np.where(rng.random(12) < 0.5, 1, -1)])
    pairs = np.concatenate([demos, exp])
    table, _ = dc_table(pairs, crit, g.n_states, g.n_actions, 0.2, weights=split_weights(len(demos), len(exp)),
                        own=np.arange(len(pairs)) >= len(demos))
    theta = np.array([0.3, -0.4, 0.5, -0.8, 1.0])
    _, grad = table_log_likelihood(soft_solve(g.mdp, theta, BETA), table, BETA)
    value = lambda t: table_log_likelihood(soft_solve(g.mdp, t, BETA, tol=1e-13), table, BETA, gradient=False)[0]
    h = 1e-5
    numeric = np.array([(value(theta + h * e) - value(theta - h * e)) / (2 * h) for e in np.eye(5)])
    np.testing.assert_allclose(grad, numeric, rtol=1e-5, atol=1e-7)
    # the mixture is not the §5 objective: its gradient differs where the critiques' responsibility is < 1
    assert not np.allclose(grad, table_log_likelihood(soft_solve(g.mdp, theta, BETA), table.right, BETA)[1])


def twin_chain():
    """S0 leads to M or to its twin M2 (same feature, same moves): at each → X (0), → Y (1) or stay (2).

    States 0 S0, 1 M, 2 M2, 3 X, 4 Y, 5 W; features one-hot (m, x, y, w). S0: 0 → M, 1 → M2, 2 → W.
    M and M2 share θ's say about x against y: one state's critiques are judged by the other's data.
    """
    n, k = 6, 3
    T = np.zeros((n, k, n))
    T[0, 0, 1] = T[0, 1, 2] = T[0, 2, 5] = 1.0
    for s in (1, 2):
        T[s, 0, 3] = T[s, 1, 4] = T[s, 2, s] = 1.0
    for s in (3, 4, 5):
        T[s, :, s] = 1.0
    return TabularMDP(T, np.eye(4)[[0, 0, 0, 1, 2, 3]], 0.9, np.array([1.0, 0, 0, 0, 0, 0]))


TWIN_DEMOS = np.array([[0, 0]] * 10 + [[0, 1]] * 10 + [[0, 2]] + [[1, 0]] * 20 + [[1, 2]] + [[2, 0]] * 20 + [[2, 2]])


def twin_fit(goods, epsilon):
    """The default fit (restarts on) of the demonstrations (weighted ¼) and ``goods`` "good"s for M → Y."""
    pairs = np.concatenate([TWIN_DEMOS, [[1, 1]] * goods])
    own = np.arange(len(pairs)) >= len(TWIN_DEMOS)
    return mlirldc(twin_chain(), pairs, [[1, 1, 1]] * goods, BETA, epsilon, own=own,
                   weights=split_weights(len(TWIN_DEMOS), goods))


def act_at_m(fit):
    mdp = twin_chain()
    return int(hard_q(mdp, mdp.reward(fit.theta))[1][1])


def test_one_wrong_good_that_the_other_states_contradict_is_forgiven():
    """20 demonstrations each at M and M2 say → X; one "good" says → Y at M. With ε = 0 known, §5 moves M's
    20 pairs to → Y at 5× their weight and the fit follows the one critique (at M2 too); with ε estimated
    (or 0.05 known) ignoring it costs −log ρ ≈ 3 nats, following it costs M2's data more, so it is
    forgiven — with the restarts on, so not for want of a basin."""
    assert act_at_m(twin_fit(1, 0.0)) == 1
    assert act_at_m(twin_fit(1, ESTIMATE)) == 0 and act_at_m(twin_fit(1, 0.05)) == 0


def test_the_same_good_said_twice_is_followed():
    """Repetition is what a slip lacks: two "good"s for → Y at M (ρ = ε²/(ε² + (1 − ε)²) ≈ 0.003 at
    ε = 0.05) outweigh M2's demonstrations."""
    assert act_at_m(twin_fit(2, 0.05)) == 1


def test_one_wrong_good_after_stage_1_changes_the_grid_policy_little():
    """A5 demonstrations (seed 3), stage 1, then one wrong "good" at the state with the most
    demonstration pairs: with ε estimated the greedy policy changes at no more than 3 of the 100
    states; with ε = 0 known (the learner before issue 28) at more than 10 (seen: 0 and 35)."""
    g = GridWorld()
    opt = optimal_actions(g.mdp, g.true_theta)
    rng = np.random.default_rng(3)
    demos = demonstrations(g, opt, 100, 0.6, rng).pairs
    s = int(np.bincount(demos[:, 0]).argmax())
    a = int(np.flatnonzero(~opt[s])[0])
    changed = {}
    for mode in ("estimate", "known"):
        learner = IRLDCLearner(g.mdp, epsilon_mode=mode)
        learner.start(demos)
        before = learner.eval_policy().copy()
        learner.update(demos, [[s, a]], [[s, a, 1]])
        changed[mode] = int(np.sum(learner.eval_policy() != before))
    assert changed["estimate"] <= 3 and changed["known"] > 10, changed


def test_the_estimator_estimates_the_error_by_default_and_takes_it_as_known_when_told():
    assert DEFAULTS["epsilon_mode"] == ESTIMATE
    g = GridWorld()
    events = [Experience(i, s, 0, s, 0, 0) for i, s in enumerate(range(5))] + [ModeChange(5, "learn")]
    events += [Experience(6 + i, 3, 1, 3, c, 1) for i, c in enumerate((1, 1, -1, 1))]
    for params, want in (({}, estimate_epsilon([[3, 1, 1], [3, 1, 1], [3, 1, -1], [3, 1, 1]])),
                         ({"epsilon_mode": "known", "epsilon": 0.2}, 0.2)):
        est = Estimator(g.mdp, dict(params, batch=100, restarts=0))
        for ev in events:
            (est.mode if isinstance(ev, ModeChange) else est.add)(ev)
        update = est.update()
        assert est.epsilon_hat == pytest.approx(want) and update.fit.epsilon == pytest.approx(want)
    assert 0.1 < want < 0.5 or want == 0.2


def test_the_critiques_own_start_is_the_fit_of_the_learners_critiqued_steps_alone():
    """critique_starts (irldc_core.likelihood, "The critiques' own start"): the §5 fit from θ = 0 of
    D_L's pairs and the critiques, D_T left out; no start when no pair is the learner's."""
    g = GridWorld()
    demos = np.array([[0, 1], [1, 2], [2, 3]])
    exp = np.array([[3, 1], [4, 0]])
    crit = np.array([[3, 1, 1], [4, 0, -1]])
    pairs, own = np.concatenate([demos, exp]), np.arange(5) >= 3
    start = critique_starts(g.mdp, pairs, crit, BETA, 0.05, weights=split_weights(3, 2), own=own)
    alone, _ = dc_weight_table(exp, crit, g.n_states, g.n_actions, 0.05)
    np.testing.assert_allclose(start[0], fit_from(g.mdp, alone, BETA, np.zeros(g.mdp.n_features)).theta)
    assert critique_starts(g.mdp, pairs, crit, BETA, 0.05, own=np.zeros(5, bool)).shape == (0, g.mdp.n_features)


def test_the_critiques_own_start_frees_a_run_the_demonstrations_hold_in_a_wandering_basin(monkeypatch):
    """Fig. 4a's repetition 60 (seed 0): stage 1 and the first 40 critiques leave θ with the goal's
    weight ≈ 0 (normalised 0.206, the greedy policy wanders). At 50 critiques the warm optimum
    contradicts 12 % of them and the restarts run: without the critiques' own start none of the
    random starts wins and the run stays at 0.206 (until 60); with it the fit leaves at 50."""
    task = next(t for t in STUDIES["compare-a5"].tasks(61, 0, 50) if t.method == "IRLDC" and t.repetition == 60)
    task = task._replace(budgets=(40, 50))
    assert [round(r.normalised, 2) for r in run_grid_task(task)][1] >= 0.98
    monkeypatch.setattr(framework, "mlirldc", functools.partial(mlirldc, critique_start=False))
    assert [r.normalised for r in run_grid_task(task)][1] < 0.3
