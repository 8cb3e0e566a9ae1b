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
