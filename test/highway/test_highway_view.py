"""The terminal view of the road (irldc_core.domains.highway_view)."""

import pytest

from irldc_core.domains.highway import SPEED_UP, HighwayWorld
from irldc_core.domains.highway_view import CAR, CRASH, LEARNER, render_road, strip_ansi

NONE = 3


@pytest.fixture(scope="module")
def world():
    return HighwayWorld()


def road_rows(lines):
    """The three road rows, far (2 ahead) to near (alongside), as lists of lane cells."""
    rows = [line for line in lines if line.startswith("|") and ("ahead" in line or "alongside" in line)]
    cells = []
    for row in rows:
        body = row[1:1 + 3 * 7 - 1]
        cells.append([body[i * 7:i * 7 + 6] for i in range(3)])
    return cells


def test_cars_are_drawn_in_their_lanes_at_their_distance(world):
    lines = render_road(world, world.encode(1, 1, (2, NONE, 1)))
    far, near, alongside = road_rows(lines)
    assert far == [CAR, " " * 6, " " * 6]
    assert near == [" " * 6, " " * 6, CAR]
    assert alongside == [" " * 6, LEARNER, " " * 6]


def test_a_collision_is_drawn_and_named(world):
    lines = render_road(world, world.encode(2, 0, (NONE, NONE, 0)))
    assert road_rows(lines)[2][2] == CRASH
    assert "COLLISION" in lines[-1]


def test_the_decision_and_the_critique_are_shown(world):
    lines = render_road(world, world.encode(1, 1, (NONE,) * 3), SPEED_UP, step=7, critique=-1)
    assert lines[-1].endswith("decision 7: speed up ^^  bad")
    assert "high speed, middle lane" in lines[-1]


def test_plain_lines_have_no_escapes_and_coloured_ones_strip_to_the_same_text(world):
    s = world.encode(0, 0, (0, 2, NONE))
    plain = render_road(world, s, 0, step=3, critique=1, title="t", status="st")
    coloured = render_road(world, s, 0, step=3, critique=1, title="t", status="st", colour=True)
    assert not any("\x1b" in line for line in plain)
    assert any("\x1b[" in line for line in coloured)
    assert [strip_ansi(line) for line in coloured] == plain


def test_road_rows_keep_one_width_and_the_dashes_scroll_per_decision(world):
    s = world.encode(1, 0, (NONE,) * 3)
    a, b = render_road(world, s, step=0), render_road(world, s, step=1)
    road = [line.split("   ")[0] for line in a if line.startswith("|")]
    assert len({len(line) for line in road}) == 1
    assert a != b and [line.replace(":", " ") for line in a] == [line.replace(":", " ") for line in b]
