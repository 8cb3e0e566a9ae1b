"""§3, §5, §6, §8: MLIRL, MLIRLDC and the teaching loop on the grid world."""

import numpy as np
import pytest

from irldc_core import GridWorld, IRLDCLearner, Scorer, SimulatedTeacher, mlirl, mlirldc, run_teaching
from irldc_core.feedback import dc_weight_table
from irldc_core.teachers import demonstrations, optimal_actions
from style_checks import assert_style_learned, best_one_feature_score


@pytest.fixture(scope="module")
def world():
    g = GridWorld()
    return g, Scorer(g.mdp, g.true_theta), optimal_actions(g.mdp, g.true_theta)


def test_mlirldc_without_critiques_equals_mlirl(world):
    g, _, opt = world
    d = demonstrations(g, opt, 60, 0.7, np.random.default_rng(1))
    a = mlirl(g.mdp, d.pairs, 5.0).theta
    b = mlirldc(g.mdp, d.pairs, np.zeros((0, 3), dtype=int), 5.0, 0.0).theta
    np.testing.assert_allclose(a, b, rtol=1e-4, atol=1e-4)


def test_mlirldc_weights_reduce_to_eq7_for_error_free_critiques():
    # Good pair: weight ≈ 1 on the pair; bad pair: ≈ 1/(k−1) on each alternative.
    C, _ = dc_weight_table([[0, 1], [1, 1]], [[0, 1, 1], [1, 1, -1]], 2, 3, 0.0, xi=1e-9)
    np.testing.assert_allclose(C[0], [0, 1, 0], atol=1e-6)
    np.testing.assert_allclose(C[1], [0.25, 0, 0.25], atol=1e-6)


def test_mlirl_from_abundant_optimal_demonstrations_recovers_the_style(world):
    g, scorer, opt = world
    d = demonstrations(g, opt, 1000, 1.0, np.random.default_rng(0))
    assert d.optimality == 1.0
    theta = mlirl(g.mdp, d.pairs, 5.0).theta
    assert scorer.normalised(theta) >= 0.95
    assert_style_learned(theta, g.feature_names)


def test_mlirldc_from_critiques_alone_improves_on_random(world):
    g, scorer, opt = world
    rng = np.random.default_rng(3)
    teacher = SimulatedTeacher(opt, 0.0, rng=4)
    states = rng.integers(g.n_states, size=150)
    actions = rng.integers(g.n_actions, size=150)
    crit = np.array([(s, a, teacher.critique(s, a)) for s, a in zip(states, actions)])
    theta = mlirldc(g.mdp, crit[:, :2], crit, 5.0, 0.0).theta
    assert scorer.normalised(theta) > best_one_feature_score(scorer, g.mdp.n_features) + 0.03   # "+goal": 0.921
    assert_style_learned(theta, g.feature_names)


def test_habitual_demonstrations_at_A5_fall_short_of_the_teacher(world):
    g, scorer, opt = world
    scores = [scorer.normalised(mlirl(g.mdp, demonstrations(g, opt, 100, 0.6, np.random.default_rng(s)).pairs,
                                      5.0).theta) for s in range(6)]
    assert np.mean(scores) < 0.9


def test_algorithm1_at_A5_reaches_0_9_within_300_critiques(world):
    g, scorer, opt = world
    rng = np.random.default_rng(2)
    d = demonstrations(g, opt, 100, 0.6, rng)
    run = run_teaching(g, IRLDCLearner(g.mdp), SimulatedTeacher(opt, 0.0, rng=5), d.pairs,
                       budget=300, batch=10, scorer=scorer, rng=6)
    crit, score = run.curve()
    assert crit[-1] <= 300
    assert score[-1] >= 0.9
    assert_style_learned(run.records[-1].theta, g.feature_names)
    assert len(run.critiques) == crit[-1] and len(run.experience) == crit[-1]


@pytest.mark.parametrize("exploration", ["probabilistic", "greedy", "random"])
@pytest.mark.parametrize("batch_mode", ["steps", "critiques"])
def test_teaching_loop_runs_every_exploration_and_batch_mode(world, exploration, batch_mode):
    g, scorer, opt = world
    run = run_teaching(g, IRLDCLearner(g.mdp), SimulatedTeacher(opt, 0.0, rng=1), None, budget=40, batch=10,
                       batch_mode=batch_mode, exploration=exploration, scorer=scorer, rng=1)
    crit, score = run.curve()
    assert crit[-1] == 40 and np.all(np.diff(crit) > 0)
    assert np.all(np.isfinite(score))


def test_satisfied_teacher_stops_the_loop(world):
    g, scorer, opt = world
    d = demonstrations(g, opt, 200, 1.0, np.random.default_rng(0))
    run = run_teaching(g, IRLDCLearner(g.mdp), SimulatedTeacher(opt, 0.0, rng=1), d.pairs, budget=300,
                       scorer=scorer, satisfied_at=0.9, rng=1)
    assert run.satisfied and run.curve()[0][-1] < 300
    assert_style_learned(run.records[-1].theta, g.feature_names)


def test_bad_loop_options_are_rejected(world):
    g, scorer, opt = world
    with pytest.raises(ValueError, match="exploration"):
        run_teaching(g, IRLDCLearner(g.mdp), SimulatedTeacher(opt), None, exploration="soft")
    with pytest.raises(ValueError, match="batch_mode"):
        run_teaching(g, IRLDCLearner(g.mdp), SimulatedTeacher(opt), None, batch_mode="episodes")


def test_plain_gradient_ascent_also_climbs(world):
    g, scorer, opt = world
    d = demonstrations(g, opt, 200, 1.0, np.random.default_rng(0))
    res = mlirl(g.mdp, d.pairs, 5.0, method="gradient", lr=0.5, max_iter=100)
    assert res.log_likelihood > mlirl(g.mdp, d.pairs, 5.0, method="gradient", max_iter=1).log_likelihood


# ---------------------------------------------------------------- the demonstration weight (irldc_core.feedback)
def test_a_pair_weight_scales_the_pair_and_each_part_of_its_split():
    """§5 steps 2–3 with the pairs' own weights: the table is linear in them, and a pair split over
    tied actions carries its weight into each part (1/#ties of it)."""
    pairs = [[0, 1], [0, 1], [1, 2], [1, 0]]
    crit = [[0, 1, -1], [1, 2, 1]]                    # state 0: actions 0 and 2 tie; state 1: action 2 wins
    w = np.array([0.25, 1.0, 0.5, 2.0])
    C, pi_T = dc_weight_table(pairs, crit, 2, 3, 0.0, weights=w)
    single = [dc_weight_table([p], crit, 2, 3, 0.0)[0] for p in pairs]
    np.testing.assert_allclose(C, sum(wi * c for wi, c in zip(w, single)), rtol=1e-12)
    np.testing.assert_allclose(C[0], [1.25 / 2 * pi_T[0, 0], 0.0, 1.25 / 2 * pi_T[0, 2]], rtol=1e-12)
    np.testing.assert_allclose(C[1], [0.0, 0.0, 2.5 * pi_T[1, 2]], rtol=1e-12)
    plain = dc_weight_table(pairs, crit, 2, 3, 0.0, weights=w, enhanced=False)[0]
    np.testing.assert_allclose(plain[1], [2.0 * pi_T[1, 0], 0.0, 0.5 * pi_T[1, 2]], rtol=1e-12)
    with pytest.raises(ValueError, match="weights"):
        dc_weight_table(pairs, crit, 2, 3, 0.0, weights=w[:3])
    with pytest.raises(ValueError, match="weights"):
        dc_weight_table(pairs, crit, 2, 3, 0.0, weights=-w)


def test_demonstrations_weigh_demo_weight_and_critiqued_steps_one():
    from irldc_core.feedback import DEMO_WEIGHT, pair_weights, split_weights
    np.testing.assert_array_equal(split_weights(2, 3), [DEMO_WEIGHT] * 2 + [1.0] * 3)
    np.testing.assert_array_equal(pair_weights([False, True, False], 0.5), [1.0, 0.5, 1.0])
    for bad in (0.0, -1.0, float("nan"), float("inf")):
        with pytest.raises(ValueError, match="demo_weight"):
            pair_weights([True], bad)


def test_the_demonstration_weight_changes_nothing_without_critiques(world):
    """A uniform weight only scales L and its prior: stage 1 and MLIRLDC without critiques stay MLIRL."""
    g, _, opt = world
    d = demonstrations(g, opt, 60, 0.7, np.random.default_rng(1))
    a = mlirl(g.mdp, d.pairs, 5.0).theta
    b = mlirldc(g.mdp, d.pairs, np.zeros((0, 3), dtype=int), 5.0, 0.0, weights=np.full(len(d.pairs), 0.25)).theta
    np.testing.assert_allclose(a, b, rtol=1e-4, atol=1e-4)


def test_the_learner_weights_its_demonstrations_and_weight_one_is_the_papers_fit(world):
    from irldc_core.feedback import split_weights
    g, _, opt = world
    rng = np.random.default_rng(3)
    demos = demonstrations(g, opt, 40, 0.6, rng).pairs
    exp = np.column_stack([rng.integers(g.mdp.n_states, size=15), rng.integers(g.mdp.n_actions, size=15)])
    crit = np.column_stack([exp, np.where(opt[exp[:, 0], exp[:, 1]], 1, -1)])
    pairs = np.concatenate([demos, exp])
    for weight, expected in ((1.0, None), (0.25, split_weights(len(demos), len(exp), 0.25))):
        learner = IRLDCLearner(g.mdp, demo_weight=weight, restarts=0)
        learner.update(demos, exp, crit)
        np.testing.assert_array_equal(learner.theta, mlirldc(g.mdp, pairs, crit, 5.0, "estimate", restarts=0,
                                                             weights=expected, own=np.arange(len(pairs)) >= len(demos)).theta)
    with pytest.raises(ValueError, match="demo_weight"):
        IRLDCLearner(g.mdp, demo_weight=0.0)


def test_the_weighted_objective_gradient_matches_finite_differences(world):
    """∇ of Σ C log π_θ with a table weighted by the demonstration weight (§3, §5), against central
    differences of the objective."""
    from irldc_core.feedback import split_weights
    from irldc_core.likelihood import table_log_likelihood
    from irldc_core.planning import soft_solve
    g, _, opt = world
    rng = np.random.default_rng(5)
    demos = demonstrations(g, opt, 30, 0.6, rng).pairs
    crit = np.column_stack([demos[:8], np.where(opt[demos[:8, 0], demos[:8, 1]], 1, -1)])
    C, _ = dc_weight_table(np.concatenate([demos, crit[:, :2]]), crit, g.mdp.n_states, g.mdp.n_actions, 0.0,
                           weights=split_weights(len(demos), len(crit)))
    theta = rng.normal(scale=0.5, size=g.mdp.n_features)
    _, grad = table_log_likelihood(soft_solve(g.mdp, theta, 5.0), C, 5.0)
    h = 1e-5
    fd = [(table_log_likelihood(soft_solve(g.mdp, theta + h * e, 5.0), C, 5.0, gradient=False)[0]
           - table_log_likelihood(soft_solve(g.mdp, theta - h * e, 5.0), C, 5.0, gradient=False)[0]) / (2 * h)
          for e in np.eye(g.mdp.n_features)]
    np.testing.assert_allclose(grad, fd, rtol=1e-5, atol=1e-6)
