"""§2 and §3: soft planning and the likelihood, checked against finite differences."""

import numpy as np
import pytest
import scipy.sparse as sp

from irldc_core import TabularMDP, log_likelihood, soft_q, soft_solve


def random_mdp(n, k, m, seed, branching=3, gamma=0.9):
    rng = np.random.default_rng(seed)
    T = np.zeros((n, k, n))
    for s in range(n):
        for a in range(k):
            nxt = rng.choice(n, size=branching, replace=False)
            T[s, a, nxt] = rng.dirichlet(np.ones(branching))
    phi = rng.normal(size=(n, k, m))
    return TabularMDP(T, phi, gamma, np.full(n, 1.0 / n)), rng


def central_diff(f, theta, h):
    grads = []
    for i in range(len(theta)):
        e = np.zeros_like(theta)
        e[i] = h
        grads.append((f(theta + e) - f(theta - e)) / (2 * h))
    return np.stack(grads, axis=-1)


@pytest.mark.parametrize("seed", [0, 1, 2, 3])
@pytest.mark.parametrize("beta", [0.5, 3.0, 10.0])
@pytest.mark.parametrize("method", ["newton", "sweep"])
def test_dQ_matches_finite_differences(seed, beta, method):
    mdp, rng = random_mdp(12, 4, 3, seed)
    theta = rng.normal(size=3)
    _, dQ, _ = soft_q(mdp, theta, beta, method=method, tol=1e-13)
    fd = central_diff(lambda t: soft_q(mdp, t, beta, tol=1e-13)[0], theta, 1e-5)
    np.testing.assert_allclose(dQ, fd, rtol=1e-5, atol=1e-6 * max(1, np.abs(fd).max()))


@pytest.mark.parametrize("seed", [0, 1, 2])
@pytest.mark.parametrize("beta", [0.5, 5.0, 20.0])
def test_log_likelihood_gradient_matches_finite_differences(seed, beta):
    mdp, rng = random_mdp(15, 5, 4, seed)
    theta = rng.normal(size=4)
    pairs = np.column_stack([rng.integers(15, size=40), rng.integers(5, size=40)])
    weights = rng.uniform(0.1, 2.0, size=40)
    L, grad = log_likelihood(mdp, theta, pairs, weights, beta, tol=1e-13)
    fd = central_diff(lambda t: log_likelihood(mdp, t, pairs, weights, beta, tol=1e-13)[0], theta, 1e-6)
    np.testing.assert_allclose(grad, fd, rtol=1e-5, atol=1e-6 * max(1, np.abs(fd).max()))
    assert L == pytest.approx(np.sum(weights * np.log(soft_q(mdp, theta, beta)[2][pairs[:, 0], pairs[:, 1]])))


def test_newton_and_sweep_reach_the_same_fixed_point():
    mdp, rng = random_mdp(30, 5, 4, 7)
    theta = rng.normal(size=4)
    a = soft_solve(mdp, theta, 4.0, method="newton", tol=1e-12)
    b = soft_solve(mdp, theta, 4.0, method="sweep", tol=1e-13)
    np.testing.assert_allclose(a.Q, b.Q, rtol=1e-9, atol=1e-9)
    np.testing.assert_allclose(a.dQ, b.dQ, rtol=1e-8, atol=1e-8)
    assert a.iterations < b.iterations


def test_fixed_point_satisfies_the_soft_bellman_equations():
    mdp, rng = random_mdp(20, 3, 2, 11)
    theta = rng.normal(size=2)
    Q, _, pi = soft_q(mdp, theta, 2.0)
    V = (pi * Q).sum(1)
    np.testing.assert_allclose(Q, mdp.reward(theta) + mdp.gamma * (mdp.P @ V).reshape(20, 3), atol=1e-9)
    z = np.exp(2.0 * (Q - Q.max(1, keepdims=True)))
    np.testing.assert_allclose(pi, z / z.sum(1, keepdims=True), atol=1e-12)


def test_large_beta_Q_never_overflows_and_log_pi_stays_finite():
    mdp, rng = random_mdp(10, 4, 2, 3)
    sol = soft_solve(mdp, np.array([300.0, -300.0]), 50.0)
    assert np.all(np.isfinite(sol.pi)) and np.all(np.isfinite(sol.log_pi))
    assert np.all(np.isfinite(sol.dQ))
    assert sol.pi.min() == 0.0 or sol.log_pi.min() < -100   # underflowed π, finite log π


def test_warm_start_converges_in_fewer_iterations():
    mdp, rng = random_mdp(40, 5, 3, 5)
    theta = rng.normal(size=3)
    cold = soft_solve(mdp, theta, 5.0)
    warm = soft_solve(mdp, theta + 1e-3, 5.0, warm=cold)
    assert warm.converged and warm.iterations < cold.iterations


def test_sparse_and_dense_transitions_give_the_same_plan():
    mdp, rng = random_mdp(12, 3, 2, 9)
    sparse = TabularMDP(sp.csr_matrix(mdp.dense_transitions().reshape(36, 12)), mdp.features, mdp.gamma, mdp.start)
    theta = rng.normal(size=2)
    np.testing.assert_allclose(soft_q(mdp, theta, 3.0)[0], soft_q(sparse, theta, 3.0)[0])


def test_iteration_cap_reports_non_convergence():
    from irldc_core import ConvergenceWarning
    mdp, rng = random_mdp(12, 3, 2, 1)
    with pytest.warns(ConvergenceWarning):
        sol = soft_solve(mdp, rng.normal(size=2), 3.0, method="sweep", max_iter=5)
    assert not sol.converged and sol.iterations == 5


@pytest.mark.parametrize("beta", [0.5, 5.0])
def test_the_tangent_start_is_the_first_order_continuation_in_theta(beta):
    """planning.tangent_start: V + dV·Δθ, dV = Σ_a w dQ (§2), is V(θ + Δθ) to second order; the error of the
    plain warm start V(θ) is first order (finite differences along a direction, two step sizes)."""
    from irldc_core.planning import tangent_start
    mdp, rng = random_mdp(12, 4, 3, 5)
    theta, d = rng.normal(size=3), rng.normal(size=3)
    sol = soft_solve(mdp, theta, beta, tol=1e-13)
    errors = []
    for h in (2e-3, 1e-3):
        exact = soft_solve(mdp, theta + h * d, beta, tol=1e-13, jacobian=False).V
        errors.append((np.abs(tangent_start(sol, beta, h * d).V - exact).max(), np.abs(sol.V - exact).max()))
    (tangent_2h, plain_2h), (tangent_h, plain_h) = errors
    assert 3.0 < tangent_2h / tangent_h < 5.0          # O(h²)
    assert 1.6 < plain_2h / plain_h < 2.4              # O(h)
    assert tangent_h < 1e-2 * plain_h
    bare = sol._replace(dQ=None)
    assert tangent_start(bare, beta, d) is bare            # without dQ: the solution itself


def test_a_fit_from_a_solution_at_its_own_theta_reuses_it():
    """fit_from's warm_theta: the warm solution is that θ's, so at θ0 = that θ it is reused as it is: one
    planning solve fewer than the same fit told only the solution, and the same optimum."""
    from irldc_core.likelihood import fit_from, weight_table
    mdp, rng = random_mdp(12, 4, 3, 6)
    pairs = np.column_stack([rng.integers(12, size=40), rng.integers(4, size=40)])
    C = weight_table(pairs, None, 12, 4)
    first = fit_from(mdp, C, 2.0, np.zeros(3))
    again = fit_from(mdp, C, 2.0, first.theta, warm=first.solution, warm_theta=first.theta)
    told_less = fit_from(mdp, C, 2.0, first.theta, warm=first.solution)
    assert first.converged and again.converged and told_less.converged
    assert again.n_evals == told_less.n_evals - 1
    np.testing.assert_allclose(again.theta, told_less.theta, rtol=0, atol=1e-6)     # the optimiser's tolerance
