"""§4: the teacher's preference model, against hand-computed tables; §5 enhancement."""

import numpy as np
import pytest

from irldc_core import enhance, teacher_model
from irldc_core.feedback import utilities

XI = 1e-3


def test_state_without_critiques_is_uniform():
    pi_T = teacher_model(np.zeros((0, 3), dtype=int), 3, 4, 0.0)
    np.testing.assert_allclose(pi_T, 0.25)


def test_single_good_critique_eps0():
    # U(0) = [0, 1, 0]; shifted by min 0 and ξ: [ξ, 1+ξ, ξ]
    pi_T = teacher_model([[0, 1, 1]], 2, 3, 0.0, XI)
    np.testing.assert_allclose(pi_T[0], np.array([XI, 1 + XI, XI]) / (1 + 3 * XI))
    np.testing.assert_allclose(pi_T[1], 1 / 3)


def test_single_bad_critique_eps0():
    # U = [0, -1, 0] -> shifted [1+ξ, ξ, 1+ξ]
    pi_T = teacher_model([[0, 1, -1]], 1, 3, 0.0, XI)
    np.testing.assert_allclose(pi_T[0], np.array([1 + XI, XI, 1 + XI]) / (2 + 3 * XI))


def test_eps_0_2_credits_other_actions():
    # k = 5, ε = 0.2: good on a=0 gives 0.8 to a0 and 0.05 to the others.
    U = utilities([[0, 0, 1]], 1, 5, 0.2)
    np.testing.assert_allclose(U[0], [0.8, 0.05, 0.05, 0.05, 0.05])
    pi_T = teacher_model([[0, 0, 1]], 1, 5, 0.2, XI)
    shifted = np.array([0.75, 0, 0, 0, 0]) + XI
    np.testing.assert_allclose(pi_T[0], shifted / shifted.sum())


def test_eps_0_2_bad_critique():
    U = utilities([[0, 2, -1]], 1, 5, 0.2)
    np.testing.assert_allclose(U[0], [-0.05, -0.05, -0.8, -0.05, -0.05])


def test_repeated_and_contradictory_critiques_sum():
    c = [[0, 1, 1], [0, 1, 1], [0, 1, -1], [0, 2, -1]]
    U = utilities(c, 1, 3, 0.0)
    np.testing.assert_allclose(U[0], [0, 1, -1])     # #good − #bad per action
    pi_T = teacher_model(c, 1, 3, 0.0, XI)
    shifted = np.array([1, 2, 0]) + XI
    np.testing.assert_allclose(pi_T[0], shifted / shifted.sum())


def test_rows_are_distributions():
    rng = np.random.default_rng(0)
    c = np.column_stack([rng.integers(6, size=50), rng.integers(4, size=50), rng.choice([-1, 1], size=50)])
    pi_T = teacher_model(c, 6, 4, 0.1)
    np.testing.assert_allclose(pi_T.sum(1), 1)
    assert (pi_T > 0).all()


@pytest.mark.parametrize("bad, match", [
    ([[0, 0, 2]], "expected \\+1 \\(good\\) or -1"),
    ([[0, 0, 0]], "row 0 has value 0"),
    ([[5, 0, 1]], "state 5, outside"),
    ([[0, 7, 1]], "action 7, outside"),
    ([[0, 0]], "shape \\(M, 3\\)"),
    ([[0.5, 0, 1]], "integers"),
])
def test_malformed_critiques_are_rejected(bad, match):
    with pytest.raises(ValueError, match=match):
        teacher_model(bad, 2, 3, 0.0)


def test_epsilon_out_of_range_is_rejected():
    with pytest.raises(ValueError, match="epsilon"):
        teacher_model([[0, 0, 1]], 1, 3, 1.0)


# ---- §5 step 2: the enhancement tie rule

def test_enhancement_keeps_a_demonstrated_maximiser():
    pi_T = teacher_model([[0, 1, -1]], 1, 3, 0.0)       # actions 0 and 2 tie for the max
    pairs, shares = enhance([[0, 2]], pi_T)
    np.testing.assert_array_equal(pairs, [[0, 2]])
    np.testing.assert_allclose(shares, [1.0])


def test_enhancement_splits_over_tied_maximisers():
    pi_T = teacher_model([[0, 1, -1]], 1, 3, 0.0)
    pairs, shares = enhance([[0, 1]], pi_T)
    np.testing.assert_array_equal(sorted(map(tuple, pairs)), [(0, 0), (0, 2)])
    np.testing.assert_allclose(shares, [0.5, 0.5])


def test_enhancement_replaces_by_the_unique_best():
    pi_T = teacher_model([[0, 2, 1]], 1, 3, 0.0)
    pairs, shares = enhance([[0, 0], [0, 2]], pi_T)
    np.testing.assert_array_equal(pairs, [[0, 2], [0, 2]])
    np.testing.assert_allclose(shares, [1.0, 1.0])


def test_enhancement_in_an_uncritiqued_state_keeps_the_pair():
    pi_T = teacher_model(np.zeros((0, 3), dtype=int), 2, 4, 0.0)
    pairs, shares = enhance([[1, 3]], pi_T)
    np.testing.assert_array_equal(pairs, [[1, 3]])
    np.testing.assert_allclose(shares, [1.0])
