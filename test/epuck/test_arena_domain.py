"""The arena domain: numbering, nominal motion, failure, poses (ARCHITECTURE.md; ALGORITHM.md §12)."""

import math

import numpy as np
import pytest
import yaml

from irldc_core import ArenaWorld, DomainError, load_domain
from irldc_core.evaluation import baselines
from irldc_core.domains.arena import BACKWARD, FORWARD, ROTATE_CCW, ROTATE_CW, STAY
from irldc_core.domains.spec import builtin_domain_path


def test_state_numbering_is_cell_times_four_plus_heading():
    w = ArenaWorld()
    assert (w.rows, w.cols, w.n_states, w.n_actions) == (6, 6, 144, 5)
    assert w.state(2, 3, 1) == (2 * 6 + 3) * 4 + 1
    assert w.cell_heading(61) == (2, 3, 1)


def test_nominal_moves_follow_the_heading_and_stop_at_walls():
    w = ArenaWorld(failure=0.0)
    s = w.state(2, 3, 1)                                    # facing +y (north)
    assert list(w.next_state[s]) == [w.state(3, 3, 1), w.state(1, 3, 1), w.state(2, 3, 0), w.state(2, 3, 2), s]
    east = w.state(2, 5, 0)                                 # facing the east wall
    assert w.next_state[east, FORWARD] == east and w.next_state[east, BACKWARD] == w.state(2, 4, 0)
    south = w.state(0, 0, 3)
    assert w.next_state[south, FORWARD] == south and w.next_state[south, BACKWARD] == w.state(1, 0, 3)
    assert w.next_state[w.state(0, 0, 0), ROTATE_CW] == w.state(0, 0, 3)
    assert w.next_state[w.state(0, 0, 3), ROTATE_CCW] == w.state(0, 0, 0)
    assert w.next_state[s, STAY] == s


def test_failure_spreads_over_the_outcomes_of_all_five_actions():
    w = ArenaWorld(failure=0.1)
    T = w.mdp.dense_transitions()
    s = w.state(2, 3, 0)
    assert T[s, FORWARD, w.state(2, 4, 0)] == pytest.approx(0.9 + 0.02)
    assert T[s, FORWARD, w.state(2, 2, 0)] == pytest.approx(0.02)
    assert T[s, FORWARD, s] == pytest.approx(0.02)
    assert np.allclose(T.sum(axis=2), 1.0)


def test_goal_cells_are_absorbing():
    w = ArenaWorld()
    g = w.goal_states[0]
    assert w.feature_of(g) == "red" and w.is_terminal(g)
    T = w.mdp.dense_transitions()
    assert np.allclose(T[g, :, g], 1.0)


def test_pose_to_state_uses_floor_of_cell_and_nearest_heading():
    w = ArenaWorld()
    assert w.pose_to_state(0.41, 0.29, math.radians(80)) == w.state(2, 3, 1)
    assert w.pose_to_state(0.01, 0.01, math.radians(-170)) == w.state(0, 0, 2)
    assert w.pose_to_state(*w.state_pose(w.state(5, 4, 3))) == w.state(5, 4, 3)
    with pytest.raises(ValueError, match="off the"):
        w.pose_to_state(0.73, 0.1, 0.0)


def test_describe_reads_as_words():
    w = ArenaWorld()
    assert w.describe(w.state(2, 3, 1), FORWARD) == f"cell (2, 3) facing north (+y) on {w.spec.cell(2, 3)}: forward"
    assert w.describe(w.state(0, 0, 3), ROTATE_CW) == \
        f"cell (0, 0) facing south (-y) on {w.spec.cell(0, 0)}: rotate clockwise"


def test_shipped_arenas_share_features_and_style_with_different_layouts():
    a, b = ArenaWorld("arena_a"), ArenaWorld("arena_b")
    assert a.feature_names == b.feature_names == ("white", "green", "blue", "gray", "red")
    assert np.array_equal(a.true_theta, b.true_theta)
    assert not np.array_equal(a.cell_feature, b.cell_feature)
    for w in (a, b):
        base = baselines(w.mdp, w.true_theta)
        assert base.teacher > base.random
        assert set(w.feature_of(s) for s in range(w.n_states)) == set(w.feature_names)


def test_start_without_heading_is_uniform_over_headings(tmp_path):
    data = yaml.safe_load(builtin_domain_path("arena_a").read_text())
    data["start"] = [[1, 1]]
    path = tmp_path / "arena.yaml"
    path.write_text(yaml.safe_dump(data))
    w = ArenaWorld(str(path))
    assert np.allclose(w.mdp.start[[w.state(1, 1, h) for h in range(4)]], 0.25)


def test_a_grid_file_is_refused_by_name():
    with pytest.raises(ValueError, match="ArenaWorld needs 'arena'"):
        ArenaWorld("grid_10x10")


def test_an_arena_without_cell_size_names_the_field(tmp_path):
    data = yaml.safe_load(builtin_domain_path("arena_a").read_text())
    del data["cell_size"]
    path = tmp_path / "bad.yaml"
    path.write_text(yaml.safe_dump(data))
    with pytest.raises(DomainError, match="cell_size"):
        load_domain(str(path))


def test_the_section_7_model_follows_the_counts_and_keeps_the_nominal_prior(tmp_path):
    from irldc_core.domains.arena import load_transition_model, save_transition_model
    w = ArenaWorld()
    s = w.state(2, 2, 0)
    slipped = w.state(2, 2, 1)
    triplets = [(s, FORWARD, w.state(2, 3, 0))] * 3 + [(s, FORWARD, slipped)]
    path = tmp_path / "model.npz"
    save_transition_model(path, w, triplets, alpha=0.1)
    T = load_transition_model(path, w)
    row = s * w.n_actions + FORWARD
    assert T[row, w.state(2, 3, 0)] == pytest.approx((3 + 0.1) / 4.1)
    assert T[row, slipped] == pytest.approx(1 / 4.1)
    untried = w.state(4, 4, 2) * w.n_actions + BACKWARD
    assert T[untried, w.next_state[w.state(4, 4, 2), BACKWARD]] == pytest.approx(1.0)
    with pytest.raises(ValueError, match="another domain file"):
        load_transition_model(path, ArenaWorld("arena_b"))
