"""Malformed inputs raise a ValueError that names the array, state and action."""

import numpy as np
import pytest
import scipy.sparse as sp

from irldc_core import TabularMDP, log_likelihood, mlirl


def good_parts(n=3, k=2, m=2):
    T = np.zeros((n, k, n))
    T[:, :, 0] = 1.0
    return T, np.ones((n, m)), 0.9, np.full(n, 1.0 / n)


def test_valid_parts_build_an_mdp():
    mdp = TabularMDP(*good_parts())
    assert (mdp.n_states, mdp.n_actions, mdp.n_features) == (3, 2, 2)
    assert mdp.features.shape == (3, 2, 2)


def test_rows_not_summing_to_one_name_state_and_action():
    T, phi, g, mu = good_parts()
    T[2, 1, 0] = 0.7
    with pytest.raises(ValueError, match=r"transitions: P\(\.\|s=2, a=1\) sums to 0.7"):
        TabularMDP(T, phi, g, mu)


def test_negative_probability_names_state_and_action():
    T, phi, g, mu = good_parts()
    T[1, 0, 0], T[1, 0, 1] = 1.5, -0.5
    with pytest.raises(ValueError, match="transitions: negative probability at state 1, action 0"):
        TabularMDP(T, phi, g, mu)


def test_nan_transition_names_state_and_action():
    T, phi, g, mu = good_parts()
    T[0, 1, 2] = np.nan
    with pytest.raises(ValueError, match="transitions: non-finite entry at state 0, action 1"):
        TabularMDP(T, phi, g, mu)


def test_nan_in_sparse_transitions():
    T, phi, g, mu = good_parts()
    P = sp.csr_matrix(T.reshape(6, 3))
    P.data[3] = np.nan
    with pytest.raises(ValueError, match="transitions: NaN or infinite entry at state 1, action 1"):
        TabularMDP(P, phi, g, mu)


def test_wrong_transition_shape():
    _, phi, g, mu = good_parts()
    with pytest.raises(ValueError, match="transitions: expected dense shape"):
        TabularMDP(np.ones((3, 2, 4)), phi, g, mu)
    with pytest.raises(ValueError, match="transitions: sparse shape"):
        TabularMDP(sp.identity(5, format="csr"), phi, g, mu)


def test_bad_features():
    T, phi, g, mu = good_parts()
    with pytest.raises(ValueError, match="features: expected shape"):
        TabularMDP(T, np.ones(3), g, mu)
    with pytest.raises(ValueError, match="features: shape .* has 4 actions"):
        TabularMDP(T, np.ones((3, 4, 2)), g, mu)
    phi = phi.copy()
    phi[1, 0] = np.nan
    with pytest.raises(ValueError, match="features: NaN or infinite entry at state 1"):
        TabularMDP(T, phi, g, mu)


@pytest.mark.parametrize("gamma", [1.0, -0.1, float("nan")])
def test_bad_gamma(gamma):
    T, phi, _, mu = good_parts()
    with pytest.raises(ValueError, match="gamma"):
        TabularMDP(T, phi, gamma, mu)


def test_bad_start():
    T, phi, g, _ = good_parts()
    with pytest.raises(ValueError, match=r"start: sums to 0.5"):
        TabularMDP(T, phi, g, np.array([0.5, 0, 0]))
    with pytest.raises(ValueError, match="start: entry for state 1 is -0.5"):
        TabularMDP(T, phi, g, np.array([1.0, -0.5, 0.5]))
    with pytest.raises(ValueError, match=r"start: expected shape \(3,\)"):
        TabularMDP(T, phi, g, np.ones(2) / 2)


def test_bad_pairs_weights_theta_beta():
    mdp = TabularMDP(*good_parts())
    with pytest.raises(ValueError, match="pairs: row 1 has state 9"):
        log_likelihood(mdp, np.zeros(2), [[0, 0], [9, 0]], None, 1.0)
    with pytest.raises(ValueError, match="pairs: row 0 has action -1"):
        mlirl(mdp, [[0, -1]], 1.0)
    with pytest.raises(ValueError, match="weights: expected shape"):
        log_likelihood(mdp, np.zeros(2), [[0, 0]], [1.0, 2.0], 1.0)
    with pytest.raises(ValueError, match="weights: must be finite"):
        log_likelihood(mdp, np.zeros(2), [[0, 0]], [np.nan], 1.0)
    with pytest.raises(ValueError, match="theta: expected shape"):
        log_likelihood(mdp, np.zeros(3), [[0, 0]], None, 1.0)
    with pytest.raises(ValueError, match="beta"):
        log_likelihood(mdp, np.zeros(2), [[0, 0]], None, 0.0)
