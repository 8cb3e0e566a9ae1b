"""The critique exchange's rules (irldc_core.teaching) on an injected clock: no DDS, no sleeping."""

import pytest

from irldc_core.teaching import (GRACE, LATEST, REACTION, CritiqueWindows, meant_step, mode_refusal,
                                 refusal_words)

W = 5.0


def windows(**kw):
    return CritiqueWindows(window=W, **kw)


def test_an_answer_within_the_window_is_taken_for_its_step():
    c = windows()
    c.open(9, now=0.0)
    v = c.answer(9, +1, now=4.9)
    assert v.accepted and v.step == 9 and v.value == 1


def test_an_answer_just_after_the_next_decision_appeared_goes_to_the_decision_it_names():
    c = windows()
    c.open(9, now=0.0)
    assert not c.waiting(9, now=W)          # the window closed: the next decision may appear
    c.open(10, now=W)
    v = c.answer(9, -1, now=W + 0.3)        # named step 9: credited to 9, never to 10
    assert v.accepted and v.step == 9
    assert c.answer(10, +1, now=W + 0.6).accepted      # 10 still takes its own


def test_an_answer_after_the_grace_is_refused_as_late_and_never_moved_on():
    c = windows()
    c.open(9, now=0.0)
    c.open(10, now=W)
    v = c.answer(9, +1, now=W + GRACE + 0.01)
    assert v.reason == "late" and v.step == 9
    assert "too late for step 9" in v.words()
    assert c.answer(10, +1, now=W + GRACE + 0.02).accepted   # 10 was not touched by the late one


def test_a_second_answer_for_one_step_is_a_duplicate():
    c = windows()
    c.open(11, now=0.0)
    assert c.answer(11, +1, now=1.0).accepted
    assert c.answer(11, +1, now=1.2).reason == "duplicate"


def test_latest_names_the_newest_open_decision():
    c = windows()
    assert c.answer(LATEST, 1, now=0.0).reason == "no_decision"
    c.open(3, now=0.0)
    c.open(4, now=W)
    assert c.answer(LATEST, 1, now=W + 0.1).step == 4


def test_a_decision_that_did_not_ask_refuses_and_leaves_at_once():
    c = windows()
    c.open(5, now=0.0, asks=False)
    assert not c.waiting(5, now=0.0)
    assert c.answer(5, 1, now=0.1).reason == "not_requested"
    c.finish(5, "r5")
    assert c.due(now=0.1) == [(5, 0, "r5")]


def test_records_leave_in_step_order_when_their_acceptance_has_ended():
    c = windows()
    c.open(1, now=0.0)
    c.finish(1, "r1")
    c.open(2, now=W)
    assert c.answer(2, +1, now=W + 0.5).accepted
    c.finish(2, "r2")
    # 2 is answered, but 1 may still take an answer until W + GRACE: nothing leaves before it
    assert c.due(now=W + 0.6) == []
    assert c.due(now=W + GRACE) == [(1, 0, "r1"), (2, 1, "r2")]


def test_an_answered_decision_leaves_as_soon_as_its_action_is_done():
    c = windows()
    c.open(1, now=0.0)
    assert c.answer(1, -1, now=0.4).accepted
    assert not c.waiting(1, now=0.4)           # advance: the window closed with the answer
    assert c.due(now=0.5) == []                # still running
    c.finish(1, "r1")
    assert c.due(now=0.6) == [(1, -1, "r1")]


def test_without_advance_the_window_runs_its_length_even_after_an_answer():
    c = windows(advance=False)
    c.open(1, now=0.0)
    assert c.answer(1, 1, now=0.5).accepted
    assert c.waiting(1, now=4.0)
    c.finish(1, "r1")
    assert c.due(now=4.0) == []
    assert c.due(now=W) == [(1, 1, "r1")]


def test_leaving_learn_mode_ends_every_window_and_grace():
    c = windows()
    c.open(1, now=0.0)
    c.finish(1, "r1")
    c.close_all(now=1.0)
    assert c.answer(1, 1, now=1.0).reason == "late"
    assert c.due(now=1.0) == [(1, 0, "r1")]


def test_an_unknown_future_step_is_not_late():
    c = windows()
    c.open(1, now=0.0)
    assert c.answer(7, 1, now=0.1).reason == "unknown_step"


def test_steps_must_increase():
    c = windows()
    c.open(4, now=0.0)
    with pytest.raises(ValueError):
        c.open(4, now=1.0)


@pytest.mark.parametrize("shown_for,expected", [(0.0, 8), (REACTION - 0.01, 8), (REACTION, 9), (3.0, 9)])
def test_an_answer_begun_within_a_reaction_time_of_a_new_decision_was_meant_for_the_one_before(shown_for, expected):
    assert meant_step(9, shown_for, previous=8) == expected


def test_meant_step_with_nothing_before_is_the_one_shown():
    assert meant_step(0, 0.1, previous=None) == 0
    assert meant_step(None, 0.0, previous=None) is None


def test_mode_refusals_say_what_to_press():
    assert mode_refusal("critique", "learn") is None
    assert mode_refusal("critique", "pause") == "wrong_mode"
    assert mode_refusal("action", "demonstrate") is None
    assert "press 2" in refusal_words("wrong_mode", mode="pause", what="critique")
    assert "press 1" in refusal_words("wrong_mode", mode="learn", what="action")
    assert refusal_words("busy") == "the robot is still moving: wait until it stops"


def test_a_person_answering_late_and_hastily_is_never_credited_on_a_decision_not_yet_read():
    """A replay of the issue's cases: answers 4.5–5.6 s after a decision, and 0.2–1.5 s after one."""
    import numpy as np
    rng = np.random.default_rng(7)
    for trial in range(200):
        c = windows()
        c.open(0, now=0.0)
        c.open(1, now=W)                       # no answer in the window: the next appears at W
        t = rng.uniform(4.5, 5.6) if trial % 2 else W + rng.uniform(0.2, 1.5)
        since_next = t - W
        shown, shown_for, previous = (1, since_next, 0) if since_next >= 0 else (0, t, None)
        meant = 0 if since_next < REACTION else 1
        v = c.answer(meant_step(shown, shown_for, previous), 1, now=t + 0.05)     # 50 ms on the wire
        assert v.step == meant
        assert v.accepted


def test_leaving_learn_mode_ends_the_graces_but_a_window_still_open_takes_its_critique():
    c = windows()
    c.open(1, now=0.0)
    c.finish(1, "r1")
    c.end_graces(now=1.0)
    assert c.answer(1, 1, now=1.1).accepted              # sent before the mode change, arriving after it
    assert c.due(now=1.1) == [(1, 1, "r1")]
    c.open(2, now=2.0)
    c.finish(2, "r2")
    c.end_graces(now=W + 2.5)                           # its window closed at W + 2: no grace after the change
    assert c.answer(2, 1, now=W + 2.6).reason == "late"
    assert c.due(now=W + 2.6) == [(2, 0, "r2")]
