"""The fit's Gaussian prior (likelihood.fit_table, ALGORITHM.md §5 project rule), by hand.

One state, two actions, a self-loop and ``φ(s, a_i) = e_i``: then ``Q(s, a) = θ_a + γ V``
and ``π = softmax(β θ)`` whatever γ, so with weights ``C = (c0, c1)``, ``c = c0 + c1``

    L(θ)   = c0 log π0 + c1 log π1
    ∇L(θ)  = β (c0 − c π0, c1 − c π1)
    obj(θ) = L(θ) − (l2 / 2) · c · ‖θ‖²

``∇L`` is a multiple of (1, −1), so the maximiser is ``θ̂ = (t, −t)`` with
``π0 = σ(2 β t)`` and ``β (c0 − c σ(2 β t)) = l2 · c · t``: one equation in t, solved
here by bisection, independent of the code under test.
"""

import math

import numpy as np
import pytest
import scipy.optimize as so

from irldc_core import TabularMDP
from irldc_core.likelihood import fit_table, table_log_likelihood
from irldc_core.planning import soft_solve

BETA = 2.0


def one_state_mdp(gamma=0.9):
    return TabularMDP(np.ones((1, 2, 1)), np.eye(2)[None, :, :], gamma, np.ones(1))


def sigmoid(x):
    return 1.0 / (1.0 + math.exp(-x))


def hand_optimum(c0, c1, l2, beta=BETA):
    c = c0 + c1
    t = so.brentq(lambda t: beta * (c0 - c * sigmoid(2 * beta * t)) - l2 * c * t, -50, 50, xtol=1e-14)
    L = c0 * math.log(sigmoid(2 * beta * t)) + c1 * math.log(sigmoid(-2 * beta * t))
    return t, L, L - 0.5 * l2 * c * 2 * t * t


def test_likelihood_and_gradient_at_a_point_by_hand():
    mdp = one_state_mdp()
    theta = np.array([0.3, -0.2])
    C = np.array([[3.0, 1.0]])
    sol = soft_solve(mdp, theta, BETA, tol=1e-13)
    L, grad = table_log_likelihood(sol, C, BETA)
    e = np.exp(BETA * theta)
    pi = e / e.sum()
    assert L == pytest.approx(3 * math.log(pi[0]) + 1 * math.log(pi[1]), rel=1e-12)
    np.testing.assert_allclose(grad, BETA * (C[0] - 4 * pi), rtol=1e-10, atol=1e-12)


@pytest.mark.parametrize("l2", [1e-3, 0.1, 1.0])
@pytest.mark.parametrize("method", ["lbfgs", "gradient"])
def test_the_fit_maximises_likelihood_minus_the_scaled_prior(l2, method):
    c0, c1 = 3.0, 1.0
    t, L, obj = hand_optimum(c0, c1, l2)
    options = {"lr": 0.3, "max_iter": 20_000, "tol": 1e-10} if method == "gradient" else {"tol": 1e-10}
    res = fit_table(one_state_mdp(), np.array([[c0, c1]]), BETA, method=method, l2=l2, **options)
    np.testing.assert_allclose(res.theta, [t, -t], atol=1e-5)
    assert res.log_likelihood == pytest.approx(L, abs=1e-8)          # L(θ̂) without the prior
    assert res.objective == pytest.approx(obj, abs=1e-8)             # L(θ̂) − (l2/2)·ΣC·‖θ̂‖²
    assert res.log_likelihood - res.objective == pytest.approx(0.5 * l2 * (c0 + c1) * res.theta @ res.theta,
                                                               rel=1e-9)


def test_the_prior_scales_with_the_total_weight():
    # Multiplying every weight by 7 leaves θ̂ unchanged (the prior is l2 · ΣC); a prior of
    # plain l2 would let the 7× data pull θ̂ further from 0.
    t, _, _ = hand_optimum(3.0, 1.0, 0.1)
    for scale in (1.0, 7.0):
        res = fit_table(one_state_mdp(), scale * np.array([[3.0, 1.0]]), BETA, l2=0.1, tol=1e-10)
        np.testing.assert_allclose(res.theta, [t, -t], atol=1e-5)
    assert 0 < t < math.log(3) / (2 * BETA)          # shrunk toward 0 from the prior-free ½ ln 3 / β


def test_without_data_the_fit_stays_at_theta0():
    res = fit_table(one_state_mdp(), np.zeros((1, 2)), BETA, np.array([0.4, 0.1]))
    np.testing.assert_array_equal(res.theta, [0.4, 0.1])
    assert res.objective == res.log_likelihood == 0.0
