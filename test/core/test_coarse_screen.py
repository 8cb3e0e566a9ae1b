"""The restarts' screen on a coarsened map (irldc_core.coarse): the lumped MDP, its weight table, and a
fit that sticks on a 35×35 map and is freed by it as by the full-map screen."""

import numpy as np
import pytest

from irldc_core import GridWorld, coarse
from irldc_core.feedback import dc_weight_table
from irldc_core.likelihood import fit_table
from irldc_core.teachers import SimulatedTeacher, demonstrations, optimal_actions

BETA = 5.0


def a5_problem(size, case):
    """The data of benchmarks/bench_coarse_screen.py: A5-style demonstrations, 60 critiques of the
    error-free teacher, a warm start θ0 ~ N(0, 1)."""
    g = GridWorld.random(size, size, seed=case)
    rng = np.random.default_rng(case)
    opt = optimal_actions(g.mdp, g.true_theta)
    demos = demonstrations(g, opt, 100, 0.6, rng).pairs
    teacher = SimulatedTeacher(opt, 0.0, rng=case)
    s, a = rng.integers(g.n_states, size=60), rng.integers(g.n_actions, size=60)
    crit = np.column_stack([s, a, [teacher.critique(x, y) for x, y in zip(s, a)]])
    C, _ = dc_weight_table(np.concatenate([demos, crit[:, :2]]), crit, g.n_states, g.n_actions, 0.0)
    return g, C, rng.normal(size=g.mdp.n_features)


def test_the_lumped_mdp_is_an_mdp_of_aggregates_with_the_same_weight():
    g = GridWorld.random(35, 35, seed=3)
    assert coarse.applies(g.mdp) and not coarse.applies(GridWorld().mdp)
    c = coarse.coarsened(g.mdp)
    assert c is coarse.coarsened(g.mdp)                      # made once per MDP
    n_c = c.mdp.n_states
    assert coarse.COARSE_STATES // 4 <= n_c <= max(coarse.COARSE_STATES, g.n_states // coarse.COARSE_RATIO)
    assert set(np.unique(c.labels)) == set(range(n_c))
    np.testing.assert_allclose(np.asarray(c.mdp.P.sum(axis=1)).ravel(), 1.0, atol=1e-12)
    # φ_c is the mean over the aggregate, C_c the sum
    members = np.flatnonzero(c.labels == c.labels[100])
    np.testing.assert_allclose(c.mdp.features[c.labels[100]], g.mdp.features[members].mean(axis=0))
    C = np.random.default_rng(0).random((g.n_states, g.n_actions))
    Cc = c.table(C)
    assert Cc.shape == (n_c, g.n_actions) and Cc.sum() == pytest.approx(C.sum())
    np.testing.assert_allclose(Cc[c.labels[100]], C[members].sum(axis=0))
    # one step of the lumped chain from an aggregate: the mean of its states' one-step laws, lumped
    T = g.mdp.P.toarray().reshape(g.n_states, g.n_actions, g.n_states)
    lumped = np.zeros(n_c)
    np.add.at(lumped, c.labels, T[members, 2].mean(axis=0))
    np.testing.assert_allclose(c.mdp.P[c.labels[100] * g.n_actions + 2].toarray().ravel(), lumped, atol=1e-12)


def test_a_stuck_fit_on_a_large_map_is_freed_as_the_full_screen_frees_it():
    """Case 4 of benchmarks/bench_coarse_screen.py (35×35): the warm fit ends at −65.80; every start leads to
    −62.54, which the full-map screen and the coarse screen both reach."""
    g, C, theta0 = a5_problem(35, 4)
    warm = fit_table(g.mdp, C, BETA, theta0, restarts=0)
    fit = fit_table(g.mdp, C, BETA, theta0)
    assert warm.objective < -65.5 and fit.objective > -62.6, (warm.objective, fit.objective)
    assert fit.best_start > 0 and fit.starts == 5


def test_the_coarse_screen_never_returns_a_worse_fit_than_the_warm_one():
    g, C, theta0 = a5_problem(35, 2)
    warm = fit_table(g.mdp, C, BETA, theta0, restarts=0)
    fit = fit_table(g.mdp, C, BETA, theta0)
    assert fit.objective >= warm.objective - 1e-9
    np.testing.assert_array_equal(fit.theta, fit_table(g.mdp, C, BETA, theta0).theta)   # a pure function
