"""§2 on large maps: the sparse LU, the cold-start sweeps and the sparse refinement.

Above ``planning.DENSE_MAX_STATES`` states ``soft_solve`` takes another path than every
small-map test: cheap sweeps from a cold start, Newton on a *sparse* LU of
``I − γ W P``, and ``dV`` by iterative refinement on the reused sparse factorisation
(else a fresh one). These tests run that path on MDPs of 1 225 and 3 000 states and check
it against finite differences, against the §2 sweep recursion and against the dense
path forced on the same MDP.
"""

import numpy as np
import pytest
import scipy.sparse as sp

from irldc_core import GridWorld, TabularMDP, log_likelihood, soft_solve
from irldc_core import planning
from irldc_core.likelihood import table_log_likelihood, weight_table
from irldc_core.planning import hard_q
from test_planning_gradients import central_diff

BETA = 5.0


@pytest.fixture(scope="module")
def grid():
    g = GridWorld.random(35, 35, seed=1)          # 1 225 states, γ = 0.95
    assert g.n_states > planning.DENSE_MAX_STATES
    return g


def random_sparse_mdp(n, k, m, seed, branching=3, reach=30, gamma=0.95):
    """A random MDP built sparse (a dense T would be n·k·n doubles) with continuous features.

    Each (s, a) moves to ``branching`` states within ``reach`` of ``s`` on a ring: a local
    graph like a map's, whose sparse LU stays sparse (a random graph's fills in).
    """
    rng = np.random.default_rng(seed)
    rows = np.repeat(np.arange(n * k), branching)
    cols = np.concatenate([(s + rng.choice(np.arange(-reach, reach + 1), size=branching, replace=False)) % n
                           for s in np.repeat(np.arange(n), k)])
    vals = rng.dirichlet(np.ones(branching), size=n * k).ravel()
    P = sp.csr_matrix((vals, (rows, cols)), shape=(n * k, n))
    return TabularMDP(P, rng.normal(size=(n, k, m)), gamma, np.full(n, 1.0 / n)), rng


def style_theta(g, rng):
    """The grid's style with noise: a θ whose soft policy is far from uniform."""
    return g.true_theta * 0.5 + rng.normal(scale=0.3, size=g.mdp.n_features)


def test_cold_solve_takes_the_sweep_and_sparse_lu_path(grid):
    theta = style_theta(grid, np.random.default_rng(0))
    sol = soft_solve(grid.mdp, theta, BETA, tol=1e-12)
    assert sol.converged
    assert sol.factor is not None and not sol.factor.dense          # sparse LU, not the dense one
    # The cold start swept first: far more iterations than Newton's few steps.
    assert sol.iterations > planning.NEWTON_TRIES
    V = sol.V
    np.testing.assert_allclose(sol.Q, grid.mdp.reward(theta) + grid.mdp.gamma * (grid.mdp.P @ V).reshape(sol.Q.shape),
                               atol=1e-9 * max(1, np.abs(sol.Q).max()))


def test_large_grid_dQ_matches_finite_differences(grid):
    theta = style_theta(grid, np.random.default_rng(1))
    sol = soft_solve(grid.mdp, theta, BETA, tol=1e-13)
    fd = central_diff(lambda t: soft_solve(grid.mdp, t, BETA, tol=1e-13, jacobian=False).Q, theta, 1e-5)
    scale = np.abs(fd).max()
    assert scale > 1.0                                      # a Jacobian worth checking
    np.testing.assert_allclose(sol.dQ, fd, rtol=1e-5, atol=1e-6 * scale)


def test_large_random_mdp_likelihood_gradient_matches_finite_differences():
    mdp, rng = random_sparse_mdp(3000, 4, 3, seed=2)
    theta = rng.normal(size=3)
    pairs = np.column_stack([rng.integers(3000, size=300), rng.integers(4, size=300)])
    weights = rng.uniform(0.1, 2.0, size=300)
    L, grad = log_likelihood(mdp, theta, pairs, weights, BETA, tol=1e-13)
    centre = soft_solve(mdp, theta, BETA, tol=1e-13, jacobian=False)     # the differences start warm from here
    C = weight_table(pairs, weights, mdp.n_states, mdp.n_actions)

    def L_at(t):
        sol = soft_solve(mdp, t, BETA, tol=1e-13, warm=centre, jacobian=False)
        return table_log_likelihood(sol, C, BETA, gradient=False)[0]

    fd = central_diff(L_at, theta, 1e-6)
    np.testing.assert_allclose(grad, fd, rtol=1e-5, atol=1e-6 * max(1, np.abs(fd).max()))


def test_newton_sweeps_and_the_dense_path_agree_on_a_large_map(grid, monkeypatch):
    theta = style_theta(grid, np.random.default_rng(3))
    sparse = soft_solve(grid.mdp, theta, BETA, tol=1e-12)
    sweep = soft_solve(grid.mdp, theta, BETA, tol=1e-13, method="sweep")
    monkeypatch.setattr(planning, "DENSE_MAX_STATES", 10 * grid.n_states)
    dense = soft_solve(grid.mdp, theta, BETA, tol=1e-12)
    assert dense.factor.dense and not sparse.factor.dense
    assert sparse.converged and sweep.converged and dense.converged
    for other in (sweep, dense):
        np.testing.assert_allclose(sparse.Q, other.Q, rtol=1e-9, atol=1e-9)
        np.testing.assert_allclose(sparse.dQ, other.dQ, rtol=1e-7, atol=1e-7 * np.abs(other.dQ).max())


def test_warm_start_refines_dQ_on_the_reused_sparse_factorisation(grid):
    rng = np.random.default_rng(4)
    theta = style_theta(grid, rng)
    first = soft_solve(grid.mdp, theta, BETA, tol=1e-12)
    step = theta + rng.normal(scale=0.05, size=theta.shape)
    warm = soft_solve(grid.mdp, step, BETA, warm=first, tol=1e-12)
    cold = soft_solve(grid.mdp, step, BETA, tol=1e-12)
    assert warm.converged and 5 * warm.iterations < cold.iterations     # warm: no sweeps, few steps
    np.testing.assert_allclose(warm.Q, cold.Q, rtol=1e-8, atol=1e-8 * np.abs(cold.Q).max())
    np.testing.assert_allclose(warm.dQ, cold.dQ, rtol=1e-7, atol=1e-7 * np.abs(cold.dQ).max())


def test_hard_planning_on_a_large_map_matches_the_dense_solve(grid, monkeypatch):
    R = grid.mdp.reward(grid.true_theta)
    Q, policy = hard_q(grid.mdp, R)
    monkeypatch.setattr(planning, "DENSE_MAX_STATES", 10 * grid.n_states)
    Q_dense, policy_dense = hard_q(grid.mdp, R)
    np.testing.assert_allclose(Q, Q_dense, rtol=1e-10, atol=1e-10)
    np.testing.assert_array_equal(policy, policy_dense)
    # Q* satisfies the hard Bellman equation.
    V = Q.max(axis=1)
    np.testing.assert_allclose(Q, R + grid.mdp.gamma * (grid.mdp.P @ V).reshape(Q.shape), atol=1e-8)
