"""The highway domain (paper §5.2; ALGORITHM.md §12): numbering, dynamics, features, styles."""

import numpy as np
import pytest
import yaml

from irldc_core import DomainError, load_domain
from irldc_core.domains.highway import LEFT, NO_OP, RIGHT, SLOW_DOWN, SPEED_UP, HighwayWorld, perceive
from irldc_core.domains.registry import parse_domain
from irldc_core.domains.spec import builtin_domain_path
from irldc_core.evaluation import greedy_policy

LOW, HIGH = 0, 1
NONE = 3                    # gap value "no car seen" in the shipped window of 3 cells


@pytest.fixture(scope="module")
def world():
    return HighwayWorld()


def only_outcome(world, state, action):
    """The next state when no car can arrive (every lane occupied or the arrival rate 0)."""
    outcomes = world.outcomes(state, action)
    assert len(outcomes) == 1
    return world.state_of(outcomes[0][1])


def test_shipped_highway_has_three_lanes_two_speeds_and_five_actions(world):
    assert world.lanes == ("left", "middle", "right")
    assert world.speed_names == ("low", "high") and world.speed_cells == (1, 2)
    assert world.action_names == ("left", "right", "speed_up", "slow_down", "no_op")
    assert (world.n_states, world.n_actions) == (3 * 2 * 4 ** 3, 5)
    assert world.feature_names == ("collision", "lane_left", "lane_middle", "lane_right", "speed_low", "speed_high")


def test_state_numbering_round_trips(world):
    for s in range(world.n_states):
        st = world.decode(s)
        assert world.encode(st.lane, st.speed, st.gaps) == s
    assert world.encode(0, 0, (0, 0, 0)) == 0
    assert world.encode(1, 1, (2, NONE, 1)) == ((1 * 2 + 1) * 4 + 2) * 16 + NONE * 4 + 1


def test_every_transition_row_sums_to_one(world):
    P = world.mdp.P
    assert P.shape == (world.n_states * world.n_actions, world.n_states)
    assert np.all(P.data >= 0)
    np.testing.assert_allclose(np.asarray(P.sum(axis=1)).ravel(), 1.0, atol=1e-12)


def test_a_car_one_cell_ahead_is_hit_unless_the_learner_changes_lane():
    quiet = HighwayWorld(arrival=0.0)
    s = quiet.encode(1, LOW, (NONE, 1, NONE))
    hit = only_outcome(quiet, s, NO_OP)
    assert hit.gaps[1] == 0 and quiet.is_collision[quiet.encode(*hit)]
    for action in (LEFT, RIGHT):
        dodged = only_outcome(quiet, s, action)
        assert dodged.lane != 1 and not quiet.is_collision[quiet.encode(*dodged)]


def test_the_learner_is_faster_than_the_traffic_even_at_low_speed():
    quiet = HighwayWorld(arrival=0.0)
    s = quiet.encode(0, LOW, (NONE, 2, NONE))
    assert only_outcome(quiet, s, NO_OP).gaps == (NONE, 1, NONE)          # gains 1 cell at low speed
    assert only_outcome(quiet, s, SPEED_UP).gaps == (NONE, 0, NONE)       # 2 at high: alongside
    assert only_outcome(quiet, quiet.encode(0, HIGH, (NONE, 0, NONE)), NO_OP).gaps == (NONE, NONE, NONE)


def test_high_speed_runs_into_a_car_two_cells_ahead():
    quiet = HighwayWorld(arrival=0.0)
    nxt = only_outcome(quiet, quiet.encode(2, HIGH, (NONE, NONE, 2)), NO_OP)
    assert nxt.gaps[2] == 0 and nxt.lane == 2
    slowed = only_outcome(quiet, quiet.encode(2, HIGH, (NONE, NONE, 2)), SLOW_DOWN)
    assert slowed.speed == LOW and slowed.gaps[2] == 1                     # slowing buys one decision


def test_moving_into_a_car_alongside_is_a_collision():
    quiet = HighwayWorld(arrival=0.0)
    nxt = only_outcome(quiet, quiet.encode(1, LOW, (0, NONE, NONE)), LEFT)
    assert nxt.lane == 0 and quiet.is_collision[quiet.encode(*nxt)]


def test_a_car_already_hit_passes_behind():
    quiet = HighwayWorld(arrival=0.0)
    nxt = only_outcome(quiet, quiet.encode(1, LOW, (NONE, 0, NONE)), NO_OP)
    assert nxt.gaps == (NONE, NONE, NONE)


def test_lane_and_speed_changes_stop_at_the_edges():
    quiet = HighwayWorld(arrival=0.0)
    empty = (NONE, NONE, NONE)
    assert only_outcome(quiet, quiet.encode(0, LOW, empty), LEFT).lane == 0
    assert only_outcome(quiet, quiet.encode(2, LOW, empty), RIGHT).lane == 2
    assert only_outcome(quiet, quiet.encode(1, HIGH, empty), SPEED_UP).speed == HIGH
    assert only_outcome(quiet, quiet.encode(1, LOW, empty), SLOW_DOWN).speed == LOW


def test_cars_arrive_at_the_far_cell_but_never_in_all_three_lanes_at_once(world):
    p = world.arrival
    outcomes = dict((world.state_of(s2).gaps, q) for q, s2 in world.outcomes(world.encode(1, LOW, (NONE,) * 3), NO_OP))
    assert (2, 2, 2) not in outcomes and len(outcomes) == 7
    assert outcomes[(NONE, NONE, NONE)] == pytest.approx((1 - p) ** 3 / (1 - p ** 3))
    assert outcomes[(2, NONE, 2)] == pytest.approx(p * p * (1 - p) / (1 - p ** 3))


def occupancy(world, policy):
    """Discounted state occupancy ``(1 − γ) μ0 (I − γ P_π)^-1`` of a deterministic policy (n,)."""
    n = world.n_states
    P_pi = world.mdp.dense_transitions()[np.arange(n), policy]
    return (1 - world.gamma) * np.linalg.solve((np.eye(n) - world.gamma * P_pi).T, world.mdp.start)


def test_style1_avoids_collisions_and_prefers_the_middle_lane_at_high_speed(world):
    phi = world.mdp.features[:, 0, :]
    style1 = occupancy(world, greedy_policy(world.mdp, world.theta("style1"))) @ phi
    least = occupancy(world, greedy_policy(world.mdp, np.eye(6)[0] * -1.0)) @ phi   # only avoid collisions
    assert style1[0] <= least[0] + 0.002          # collisions as rare as they can be
    assert style1[2] > max(style1[1], style1[3]) and style1[1] > style1[3]   # middle, then left, then right
    assert style1[5] > style1[4]                  # mostly at high speed


def test_style2_seeks_collisions_in_the_middle_lane_at_high_speed(world):
    phi = world.mdp.features[:, 0, :]
    n, k = world.n_states, world.n_actions
    T = world.mdp.dense_transitions()
    P_random = T.mean(axis=1)
    random = (1 - world.gamma) * np.linalg.solve((np.eye(n) - world.gamma * P_random).T, world.mdp.start) @ phi
    style2 = occupancy(world, greedy_policy(world.mdp, world.theta("style2"))) @ phi
    assert style2[0] > 2 * random[0]
    assert style2[2] > max(style2[1], style2[3]) and style2[5] > style2[4]


def test_styles_in_the_domain_file_are_the_true_rewards():
    assert HighwayWorld().style == "style1"
    w2 = HighwayWorld(style="style2")
    assert w2.true_theta[0] > 0 and HighwayWorld().true_theta[0] < 0
    with pytest.raises(ValueError, match="style"):
        HighwayWorld(style="style9")


def test_describe_says_lane_speed_cars_and_decision(world):
    s = world.encode(1, HIGH, (2, NONE, 0))
    assert world.describe(s, SPEED_UP) == "middle lane, high speed; cars ahead: left 2, right alongside: speed up"
    assert "(collision)" in world.describe(world.encode(2, LOW, (NONE, NONE, 0)))


def test_start_states_never_begin_in_a_collision(world):
    assert world.mdp.start[world.is_collision].sum() == 0
    assert not any(world.is_terminal(s) for s in range(world.n_states))


def write_highway(tmp_path, **changes):
    data = yaml.safe_load(builtin_domain_path("highway").read_text())
    data.update(changes)
    path = tmp_path / "hw.yaml"
    path.write_text(yaml.safe_dump(data, sort_keys=False))
    return path


@pytest.mark.parametrize("field, value, problem", [
    ("speeds", {"low": 0, "high": 2}, "faster than every other car"),
    ("speeds", {"high": 2, "low": 1}, "lowest to the highest"),
    ("window", 2, "exceed the highest speed"),
    ("arrival", 1.5, "probability"),
    ("lanes", ["left", "right"], "3 lane names"),
    ("styles", {"style1": {"grass": 1.0}}, "'grass' is not a feature"),
    ("style", "style7", "not one of the styles"),
    ("actions", ["up", "down", "left", "right", "stay"], "numbering contract"),
])
def test_bad_highway_files_name_the_file_and_the_field(tmp_path, field, value, problem):
    path = write_highway(tmp_path, **{field: value})
    with pytest.raises(DomainError, match=problem) as info:
        HighwayWorld(str(path))
    assert str(path) in str(info.value) and field in str(info.value)


def test_a_grid_file_is_not_a_highway():
    with pytest.raises(ValueError, match="needs 'highway'"):
        HighwayWorld("grid_10x10")
    assert parse_domain(yaml.safe_load(builtin_domain_path("highway").read_text())).kind == "highway"
    assert load_domain("highway").name == "highway"


def test_perception_error_replaces_that_share_of_actions_by_other_ones():
    rng = np.random.default_rng(0)
    pairs = np.column_stack([np.arange(20000) % 384, np.arange(20000) % 5])
    np.testing.assert_array_equal(perceive(pairs, 0.0, 5, rng), pairs)
    assert np.all(perceive(pairs, 1.0, 5, rng)[:, 1] != pairs[:, 1])
    seen = perceive(pairs, 0.3, 5, rng)
    assert np.all(seen[:, 0] == pairs[:, 0])
    assert np.mean(seen[:, 1] != pairs[:, 1]) == pytest.approx(0.3, abs=0.015)
    wrong = seen[seen[:, 1] != pairs[:, 1]]
    assert set(np.unique((wrong[:, 1] - pairs[seen[:, 1] != pairs[:, 1], 1]) % 5)) == {1, 2, 3, 4}
