"""What the acting loop says to the person about a move (irldc_core.teaching.acting), on an injected clock."""

import numpy as np

from irldc_core import GridWorld, load_domain
from irldc_core.estimator import DEMONSTRATION
from irldc_core.teaching.acting import ActingLoop
from irldc_core.teaching.settings import Settings
from irldc_ros.bodies import GridBody

WORLD = GridWorld(load_domain("grid_10x10"))


RIGHT = WORLD.spec.actions.index("right")


class SlippingBody(GridBody):
    """The grid body whose every move goes where ``to(state, meant)`` says (a move that may fail)."""

    def __init__(self, world, to):
        super().__init__(world, 0)
        self.to = to

    def execute(self, action):
        super().execute(action)
        self._next = self.to(self._state, int(WORLD.next_cell[self._state, int(action)]))


def slip_events(to):
    """The slip events of one demonstrated "right"; ``(events, start, meant, went)``."""
    body = SlippingBody(WORLD, to)
    lp = ActingLoop(WORLD, body, np.random.default_rng(0), mode="demonstrate",
                    settings=Settings(critique_window=5.0, step_period=0.0))
    start = body.state()
    lp.out.clear()
    assert lp.on_teacher_action(RIGHT, now=0.0) is None
    lp.tick(0.1)
    record = [e for kind, e in lp.out if kind == "record"][0]
    said = [fields for kind, (name, fields) in ((k, p) for k, p in lp.out if k == "event") if name == "slip"]
    return said, start, int(WORLD.next_cell[start, RIGHT]), record.next_state


def test_a_demonstrated_move_that_slipped_is_said_to_the_person_with_where_the_robot_went():
    said, start, meant, went = slip_events(lambda s, meant: next(c for c in range(WORLD.n_states) if c not in (s, meant)))
    assert went != meant
    assert len(said) == 1 and said[0]["source"] == DEMONSTRATION
    words = said[0]["words"]
    assert "your right slipped" in words and str(WORLD.row_col(went)) in words and str(WORLD.row_col(meant)) in words


def test_a_demonstrated_move_that_went_where_it_was_meant_says_nothing():
    said, _, meant, went = slip_events(lambda s, meant: meant)
    assert went == meant and said == []
