"""Properties, checked on generated cases (hypothesis): the §4 teacher model, the simulated teacher and the
state numbering of the grid, arena and highway domains (encode and decode are inverses).

Deterministic (``derandomize``, no example database) and quick: a few hundred cases per property.
"""

import functools
import math

import numpy as np
import pytest
from hypothesis import given, settings, strategies as st

from irldc_core import ArenaWorld, GridWorld, SimulatedTeacher, teacher_model
from irldc_core.domains import arena, gridworld
from irldc_core.domains.highway import HighwayWorld
from irldc_core.feedback import utilities
from irldc_core.teachers import teacher_policy_table

CASES = settings(max_examples=100, deadline=None, derandomize=True, database=None)


# ---------------------------------------------------------------- §4: the teacher's preference model
@st.composite
def critique_sets(draw, max_states=6, max_actions=6, max_critiques=20):
    """``(n, k, critiques (M, 3))`` with ``k ≥ 2`` actions and values ±1."""
    n = draw(st.integers(1, max_states))
    k = draw(st.integers(2, max_actions))
    rows = draw(st.lists(st.tuples(st.integers(0, n - 1), st.integers(0, k - 1), st.sampled_from((-1, 1))),
                         max_size=max_critiques))
    return n, k, np.array(rows, dtype=np.int64).reshape(-1, 3)


epsilons = st.floats(0.0, 1.0, exclude_max=True)
xis = st.floats(1e-6, 10.0)


@CASES
@given(critique_sets(), epsilons, xis)
def test_the_preference_model_is_a_distribution_in_every_state(case, epsilon, xi):
    n, k, critiques = case
    pi_T = teacher_model(critiques, n, k, epsilon, xi)
    assert pi_T.shape == (n, k)
    assert np.all(pi_T > 0.0) and np.all(pi_T <= 1.0)
    np.testing.assert_allclose(pi_T.sum(axis=1), 1.0, atol=1e-12)
    untouched = np.setdiff1d(np.arange(n), critiques[:, 0])
    np.testing.assert_allclose(pi_T[untouched], 1.0 / k, rtol=1e-12)      # no critique: uniform


@CASES
@given(critique_sets(), epsilons)
def test_every_critique_credits_its_state_f_in_all(case, epsilon):
    # f (1 − ε) to the criticised action and f ε / (k − 1) to each of the k − 1 others: f in total.
    n, k, critiques = case
    U = utilities(critiques, n, k, epsilon)
    totals = np.bincount(critiques[:, 0], weights=critiques[:, 2], minlength=n)
    np.testing.assert_allclose(U.sum(axis=1), totals, atol=1e-9)


@CASES
@given(critique_sets())
def test_without_feedback_error_the_utility_is_goods_minus_bads(case):
    n, k, critiques = case
    counts = np.zeros((n, k))
    np.add.at(counts, (critiques[:, 0], critiques[:, 1]), critiques[:, 2])
    np.testing.assert_array_equal(utilities(critiques, n, k, 0.0), counts)


@CASES
@given(critique_sets())
def test_at_chance_error_critiques_say_nothing(case):
    # ε = (k − 1)/k credits every action of the state alike: π_T stays uniform.
    n, k, critiques = case
    np.testing.assert_allclose(teacher_model(critiques, n, k, (k - 1) / k), 1.0 / k, atol=1e-9)


@CASES
@given(st.integers(2, 8), st.data())
def test_a_lone_critique_ranks_its_action_by_which_side_of_chance_epsilon_is(k, data):
    a = data.draw(st.integers(0, k - 1))
    f = data.draw(st.sampled_from((-1, 1)))
    chance = (k - 1) / k
    epsilon = data.draw(st.floats(0.0, chance - 1e-6) | st.floats(chance + 1e-6, 1.0, exclude_max=True))
    row = teacher_model([[0, a, f]], 1, k, epsilon)[0]
    others = np.delete(row, a)
    trusted = epsilon < chance
    if (f > 0) == trusted:
        assert np.all(row[a] > others)          # a "good" believed (or a "bad" believed wrong): preferred
    else:
        assert np.all(row[a] < others)
    np.testing.assert_allclose(others, others[0])


@CASES
@given(critique_sets(), epsilons, st.randoms(use_true_random=False))
def test_the_order_of_the_critiques_does_not_matter(case, epsilon, rnd):
    n, k, critiques = case
    shuffled = critiques[rnd.sample(range(len(critiques)), len(critiques))] if len(critiques) else critiques
    np.testing.assert_allclose(teacher_model(shuffled, n, k, epsilon), teacher_model(critiques, n, k, epsilon),
                               atol=1e-12)


@CASES
@given(critique_sets(), epsilons, xis, xis)
def test_a_larger_xi_only_moves_the_model_towards_uniform(case, epsilon, xi_a, xi_b):
    n, k, critiques = case
    lo, hi = sorted((xi_a, xi_b))
    gap = lambda xi: np.abs(teacher_model(critiques, n, k, epsilon, xi) - 1.0 / k)   # noqa: E731
    assert np.all(gap(hi) <= gap(lo) + 1e-12)


@CASES
@given(st.floats(allow_nan=True) | st.floats(1.0, 1e9) | st.floats(-1e9, -1e-12), st.floats(max_value=0.0))
def test_epsilon_outside_0_1_and_xi_not_positive_are_refused(epsilon, xi):
    critiques = [[0, 0, 1]]
    if not 0.0 <= epsilon < 1.0:
        with pytest.raises(ValueError, match="epsilon"):
            teacher_model(critiques, 1, 3, epsilon)
    with pytest.raises(ValueError, match="xi"):
        teacher_model(critiques, 1, 3, 0.0, xi)


# ---------------------------------------------------------------- the simulated teacher (§11)
@st.composite
def optimal_tables(draw):
    """A boolean ``(n, k)`` table of optimal actions with at least one per state."""
    n, k = draw(st.integers(1, 8)), draw(st.integers(2, 6))
    table = np.array(draw(st.lists(st.lists(st.booleans(), min_size=k, max_size=k), min_size=n, max_size=n)))
    table[np.arange(n), draw(st.lists(st.integers(0, k - 1), min_size=n, max_size=n))] = True
    return table


@CASES
@given(optimal_tables(), st.integers(0, 2 ** 32 - 1))
def test_the_simulated_teacher_at_the_epsilon_limits(optimal, seed):
    n, k = optimal.shape
    exact = SimulatedTeacher(optimal, 0.0, rng=seed)
    contrary = SimulatedTeacher(optimal, 1.0, rng=seed)
    negative = SimulatedTeacher(optimal, 0.3, negative_only=True, rng=seed)
    silent = SimulatedTeacher(optimal, 0.3, p_critique=0.0, rng=seed)
    for s in range(n):
        for a in range(k):
            expected = 1 if optimal[s, a] else -1
            assert exact.critique(s, a) == expected
            assert contrary.critique(s, a) == -expected
            assert negative.critique(s, a) in (-1, None)
            assert silent.critique(s, a) is None


@CASES
@given(optimal_tables(), st.floats(0.0, 1.0), st.integers(0, 2 ** 32 - 1))
def test_habitual_demonstrators_keep_one_wrong_habit_in_a_share_1_minus_o_of_the_states(optimal, o, seed):
    table = teacher_policy_table(optimal, o, np.random.default_rng(seed))
    n = len(optimal)
    assert table.shape == (n,) and np.all((0 <= table) & (table < optimal.shape[1]))
    candidates = np.flatnonzero(~optimal.all(axis=1))      # states where a wrong action exists
    wrong = ~optimal[np.arange(n), table]
    assert wrong.sum() == (0 if o >= 1.0 else round((1.0 - o) * len(candidates)))


# ---------------------------------------------------------------- state numbering
@functools.cache
def world(kind):
    return {"grid": GridWorld, "arena": ArenaWorld, "highway": HighwayWorld}[kind]()


@st.composite
def grid_cells(draw):
    cols = draw(st.integers(1, 1000))
    return draw(st.integers(0, 1000)), draw(st.integers(0, cols - 1)), cols


@CASES
@given(grid_cells())
def test_grid_encode_and_decode_are_inverses(cell):
    row, col, cols = cell
    s = gridworld.encode_state(row, col, cols)
    assert gridworld.decode_state(s, cols) == (row, col)
    rows, cs = gridworld.decode_state(np.array([s, s]), cols)       # integer arrays too
    assert rows.tolist() == [row, row] and cs.tolist() == [col, col]


@CASES
@given(st.data())
def test_the_grid_world_numbers_its_cells_one_to_one(data):
    g = world("grid")
    s = data.draw(st.integers(0, g.n_states - 1))
    row, col = g.row_col(s)
    assert 0 <= row < g.rows and 0 <= col < g.cols and g.state(row, col) == s


@CASES
@given(grid_cells(), st.integers(0, arena.N_HEADINGS - 1))
def test_arena_encode_and_decode_are_inverses(cell, heading):
    row, col, cols = cell
    s = arena.encode_state(row, col, heading, cols)
    assert arena.decode_state(s, cols) == (row, col, heading)


@CASES
@given(st.data())
def test_an_arena_state_its_pose_and_the_poses_near_it_agree(data):
    w = world("arena")
    s = data.draw(st.integers(0, w.n_states - 1))
    assert w.state(*w.cell_heading(s)) == s
    x, y, yaw = w.state_pose(s)
    assert w.pose_to_state(x, y, yaw) == s
    half = 0.499 * w.cell_size             # anywhere in the cell, facing within 45° of the heading
    dx, dy = data.draw(st.floats(-half, half)), data.draw(st.floats(-half, half))
    dyaw = data.draw(st.floats(-0.99 * math.pi / 4, 0.99 * math.pi / 4))
    assert w.pose_to_state(x + dx, y + dy, yaw + dyaw) == s


@CASES
@given(st.integers(-3, 12), st.integers(-3, 12), st.integers(-2, 6))
def test_the_arena_refuses_a_cell_or_heading_it_does_not_have(row, col, heading):
    w = world("arena")
    if 0 <= row < w.rows and 0 <= col < w.cols and 0 <= heading < arena.N_HEADINGS:
        assert w.cell_heading(w.state(row, col, heading)) == (row, col, heading)
    else:
        with pytest.raises(ValueError, match="outside"):
            w.state(row, col, heading)


@CASES
@given(st.data())
def test_highway_encode_and_decode_are_inverses(data):
    w = world("highway")
    lane = data.draw(st.integers(0, 2))
    speed = data.draw(st.integers(0, w.n_speeds - 1))
    gaps = tuple(data.draw(st.lists(st.integers(0, w.window), min_size=3, max_size=3)))
    s = w.encode(lane, speed, gaps)
    assert 0 <= s < w.n_states
    assert tuple(w.decode(s)) == (lane, speed, gaps) and w.state_of(s) == w.decode(s)
    t = data.draw(st.integers(0, w.n_states - 1))
    assert w.encode(*w.decode(t)) == t


@CASES
@given(st.integers(-2, 4), st.integers(-2, 4), st.lists(st.integers(-2, 6), min_size=2, max_size=4),
       st.integers(-10 ** 6, 10 ** 6))
def test_the_highway_refuses_states_it_does_not_have(lane, speed, gaps, state):
    w = world("highway")
    if not (0 <= lane < 3 and 0 <= speed < w.n_speeds and len(gaps) == 3 and all(0 <= g <= w.window for g in gaps)):
        with pytest.raises(ValueError, match="no highway state"):
            w.encode(lane, speed, gaps)
    if not 0 <= state < w.n_states:
        with pytest.raises(ValueError, match="outside"):
            w.decode(state)
