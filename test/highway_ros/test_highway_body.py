"""HighwayBody: the learner's body for ``domain_mode: highway`` (the body interface of irldc_ros.bodies)."""

import numpy as np
import pytest

from irldc_core import GridWorld
from irldc_core.domains.highway import HighwayWorld
from irldc_ros.bodies import HighwayBody


@pytest.fixture(scope="module")
def world():
    return HighwayWorld()


def test_an_episode_starts_on_a_collision_free_snapshot(world):
    body = HighwayBody(world, rng=0)
    starts = [body.reset() for _ in range(50)]
    assert body.state() == starts[-1]
    assert not world.is_collision[starts].any()


def test_a_decision_lands_on_a_state_the_road_model_allows(world):
    body = HighwayBody(world, rng=1)
    s = body.reset()
    assert body.poll() is None                   # nothing executed yet
    for a in [2, 0, 4, 1, 3] * 4:
        body.execute(a)
        s2 = body.poll()
        assert world.mdp.P[s * world.n_actions + a, s2] > 0
        assert body.state() == s2 and body.poll() is None
        s = s2


def test_it_samples_the_models_outcome_frequencies(world):
    s, a = world.encode(1, 0, (3, 3, 3)), 4                  # empty road: cars may arrive
    body = HighwayBody(world, rng=2)
    counts = {}
    for _ in range(2000):
        body._state = s
        body.execute(a)
        nxt = body.poll()
        counts[nxt] = counts.get(nxt, 0) + 1
    row = world.mdp.P[s * world.n_actions + a].toarray().ravel()
    for s2, c in counts.items():
        assert c / 2000 == pytest.approx(row[s2], abs=0.04)
    assert set(counts) == set(np.flatnonzero(row))


def test_the_road_never_ends_and_it_says_in_words_where_the_car_is(world):
    body = HighwayBody(world, rng=3)
    s = body.reset()
    assert not body.is_terminal(s)
    assert body.describe(world.encode(1, 1, (2, 3, 0)), 2) == \
        "middle lane, high speed; cars ahead: left 2, right alongside: speed up"
    body.stop()                                  # nothing is ever left moving


def test_it_refuses_a_world_that_is_not_a_highway_and_an_action_before_reset(world):
    with pytest.raises(TypeError, match="HighwayWorld"):
        HighwayBody(GridWorld())
    with pytest.raises(RuntimeError, match="before reset"):
        HighwayBody(world).execute(0)
    body = HighwayBody(world, rng=4)
    body.reset()
    with pytest.raises(ValueError, match="outside"):
        body.execute(5)
