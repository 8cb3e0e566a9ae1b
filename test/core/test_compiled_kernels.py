"""The compiled dense solvers (irldc_core._kernels) against the numpy/scipy paths they replace.

Each compiled kernel runs the same iteration as the Python code beside it (planning's guarded
Newton for §2, hard_q's policy iteration for §8, active's steering sweeps); with
``_kernels.COMPILED`` off the Python path runs, so the two are compared on the same inputs.
"""

import numpy as np
import pytest

from irldc_core import GridWorld, _kernels, active, planning
from irldc_core.likelihood import fit_table

from test_planning_gradients import random_mdp


@pytest.fixture
def python_path(monkeypatch):
    """Run a callable with the compiled kernels switched off."""
    def run(fn, *args, **kwargs):
        with monkeypatch.context() as m:
            m.setattr(_kernels, "COMPILED", False)
            return fn(*args, **kwargs)
    return run


def worlds():
    return [GridWorld(), random_mdp(60, 4, 3, 3)[0], random_mdp(30, 6, 5, 8, gamma=0.97)[0]]


def test_this_machine_runs_the_compiled_kernels():
    assert _kernels.COMPILED         # numba is in requirements.txt; without it the tests below compare a path with itself


@pytest.mark.parametrize("world", range(3))
@pytest.mark.parametrize("beta", [0.5, 5.0, 40.0])
def test_compiled_newton_reaches_the_scipy_fixed_point_and_jacobian(world, beta, python_path):
    w = worlds()[world]
    mdp = w.mdp if isinstance(w, GridWorld) else w
    rng = np.random.default_rng(world)
    for theta in (np.zeros(mdp.n_features), rng.normal(size=mdp.n_features), 3 * rng.normal(size=mdp.n_features)):
        fast = planning.soft_solve(mdp, theta, beta)
        slow = python_path(planning.soft_solve, mdp, theta, beta)
        assert fast.converged and slow.converged
        assert isinstance(fast.factor, planning.DenseFactors)
        scale = max(1.0, np.abs(slow.Q).max())
        assert np.abs(fast.Q - slow.Q).max() <= 1e-9 * scale
        assert np.abs(fast.V - slow.V).max() <= 1e-9 * scale
        assert np.abs(fast.log_pi - slow.log_pi).max() <= 1e-8 * max(1.0, beta * scale)
        assert np.abs(fast.dQ - slow.dQ).max() <= 1e-7 * max(1.0, np.abs(slow.dQ).max())


def test_a_warm_start_reuses_the_factors_and_ends_at_the_cold_solution():
    mdp, rng = random_mdp(80, 4, 3, 11)
    theta = rng.normal(size=3)
    prev = planning.soft_solve(mdp, theta, 5.0)
    step = theta + 1e-3 * rng.normal(size=3)
    lu, piv = prev.factor.lu.copy(), prev.factor.piv.copy()
    far = planning.soft_solve(mdp, -3 * theta, 5.0, warm=prev)       # its chord steps fail: refactorised
    assert far.converged and far.factor.lu is not prev.factor.lu
    np.testing.assert_array_equal(prev.factor.lu, lu)                  # the warm start's factors untouched
    np.testing.assert_array_equal(prev.factor.piv, piv)
    warm = planning.soft_solve(mdp, step, 5.0, warm=prev)
    cold = planning.soft_solve(mdp, step, 5.0)
    assert warm.converged and warm.iterations <= cold.iterations
    np.testing.assert_allclose(warm.Q, cold.Q, rtol=0, atol=1e-9 * max(1.0, np.abs(cold.Q).max()))
    np.testing.assert_allclose(warm.dQ, cold.dQ, rtol=0, atol=1e-7 * max(1.0, np.abs(cold.dQ).max()))
    # factors of another MDP of the same size are never used as chord steps for this one
    other, _ = random_mdp(80, 4, 3, 12)
    foreign = planning.soft_solve(other, theta, 5.0)
    np.testing.assert_allclose(planning.soft_solve(mdp, step, 5.0, warm=foreign._replace(V=prev.V)).Q, cold.Q,
                               rtol=0, atol=1e-9 * max(1.0, np.abs(cold.Q).max()))


def test_a_failed_compiled_newton_hands_over_to_the_general_solver(python_path):
    from irldc_core import ConvergenceWarning
    mdp, rng = random_mdp(12, 3, 2, 1)
    theta = rng.normal(size=2)
    # one Newton step is not enough from V = 0: the compiled call gives up and the general path
    # (Anderson sweeps, then Newton) runs under the same cap, exactly as without the kernels
    with pytest.warns(ConvergenceWarning):
        fast = planning.soft_solve(mdp, theta, 3.0, max_iter=1)
    with pytest.warns(ConvergenceWarning):
        slow = python_path(planning.soft_solve, mdp, theta, 3.0, max_iter=1)
    assert not fast.converged and fast.iterations == slow.iterations
    np.testing.assert_array_equal(fast.Q, slow.Q)


def test_a_fit_is_the_same_either_way(python_path):
    world = GridWorld()
    rng = np.random.default_rng(4)
    C = rng.poisson(0.3, size=(world.n_states, world.n_actions)).astype(float)
    fast = fit_table(world.mdp, C, 5.0, seed=3)
    slow = python_path(fit_table, world.mdp, C, 5.0, seed=3)
    np.testing.assert_allclose(fast.theta, slow.theta, rtol=0, atol=1e-7)
    assert fast.best_start == slow.best_start


@pytest.mark.parametrize("world", range(3))
def test_compiled_policy_iteration_gives_hard_q_of_the_python_loop(world, python_path):
    w = worlds()[world]
    mdp = w.mdp if isinstance(w, GridWorld) else w
    rng = np.random.default_rng(10 + world)
    for _ in range(5):
        R = mdp.reward(rng.normal(size=mdp.n_features))
        Q, policy = planning.hard_q(mdp, R)
        Q0, policy0 = python_path(planning.hard_q, mdp, R)
        np.testing.assert_array_equal(policy, policy0)
        np.testing.assert_allclose(Q, Q0, rtol=0, atol=1e-9 * max(1.0, np.abs(Q0).max()))
        np.testing.assert_array_equal(planning.optimal_action_sets(Q), planning.optimal_action_sets(Q0))


def test_compiled_optimal_sets_of_the_draws_match_the_batched_numpy_ones(python_path):
    world = GridWorld()
    rng = np.random.default_rng(2)
    thetas = world.true_theta + 0.5 * rng.normal(size=(24, world.mdp.n_features))
    start = planning.hard_q(world.mdp, world.mdp.reward(world.true_theta))[1]
    for kwargs in ({}, {"start": start}):
        fast = active.optimal_sets(world.mdp, thetas, **kwargs)
        slow = python_path(active.optimal_sets, world.mdp, thetas, **kwargs)
        np.testing.assert_array_equal(fast, slow)
        for j in range(0, 24, 6):        # and each draw's sets are hard planning's
            Q = planning.hard_q(world.mdp, world.mdp.reward(thetas[j]))[0]
            np.testing.assert_array_equal(fast[j], planning.optimal_action_sets(Q))


@pytest.mark.parametrize("discount", [0.5, 0.8, 0.95])
def test_compiled_steering_sweeps_match_the_numpy_ones(discount, python_path):
    world = GridWorld()
    rng = np.random.default_rng(7)
    info = rng.random((world.n_states, world.n_actions)) * (rng.random((world.n_states, 1)) < 0.3)
    ends = active.absorbing_states(world.mdp)
    assert ends.any()
    for restart in (None, ends):
        U, V = active.steer(world.mdp, info, discount, restart=restart)
        U0, V0 = python_path(active.steer, world.mdp, info, discount, restart=restart)
        np.testing.assert_allclose(U, U0, rtol=0, atol=1e-12)
        np.testing.assert_allclose(V, V0, rtol=0, atol=1e-12)
