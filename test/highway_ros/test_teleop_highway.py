"""teleop_key on the highway, through a real pseudo-terminal over real DDS (paper §5.2, issue 7).

The road is drawn for every decision published on ``irldc/decision`` and redrawn
in place; keys become the highway's actions, critiques and modes.
"""

import subprocess
import time

import pytest

from graph_helpers import exe, ros_args
from pty_terminal import Terminal
from irldc_core.domains.highway import HighwayWorld
from irldc_core.domains.highway_view import render_road
from irldc_core.teaching import REACTION
from irldc_ros import messages as m
from irldc_ros_base import topics
from irldc_ros.teleop_key import CLEAR

pytestmark = pytest.mark.ros


def road_block(world, state, action, step, critique=None):
    """The road lines as they must appear on screen, without colour."""
    return "\n".join(render_road(world, state, action, step=step, critique=critique))


@pytest.fixture
def teleop(probe):
    term = Terminal()
    proc = subprocess.Popen([exe("teleop_key")] + ros_args({"domain_file": "highway"}), stdin=term.slave,
                            stdout=term.slave, stderr=term.slave, close_fds=True)
    try:
        yield term, proc
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
        term.close()


def test_each_decision_is_shown_as_the_road_and_keys_become_highway_messages(probe, teleop):
    term, proc = teleop
    world = HighwayWorld()
    mode = probe.listen_topic(topics.MODE)
    action = probe.listen_topic(topics.TEACHER_ACTION)
    critique = probe.listen_topic(topics.CRITIQUE)
    decisions = probe.publisher(topics.DECISION)
    term.wait_for_text("critique the robot's last decision")          # the key table of the highway
    assert "speed up" in term.plain and "slow down" in term.plain
    probe.wait_matched(decisions)
    probe.wait_heard_from("/teleop_key")    # the teleop's publishers match the probe's subscriptions

    term.press("1")
    probe.wait_for(lambda: [x.data for x in probe.messages(mode)] == ["demonstrate"], 30, "mode demonstrate")
    term.press("jli,k")
    probe.wait_for(lambda: len(probe.messages(action)) == 5, 30, "five demonstrations")
    assert [x.data for x in probe.messages(action)] == [0, 1, 2, 3, 4]    # left, right, speed up, slow down, no-op

    term.press("2")
    probe.wait_for(lambda: probe.messages(mode)[-1].data == "learn", 30, "mode learn")
    # middle lane, high speed, a car 2 ahead on the left, one alongside on the right; the car speeds up
    first = world.encode(1, 1, (2, 3, 0))
    decisions.publish(m.pack_decision(m.Decision(7, first, 2)))
    term.wait_for_text("step 7: middle lane, high speed; cars ahead: left 2, right alongside: speed up")
    assert road_block(world, first, 2, 7) in term.plain
    assert CLEAR in term.output                     # a terminal: the view is redrawn in place
    term.press("b")
    probe.wait_for(lambda: len(probe.messages(critique)) == 1, 30, "a critique")
    assert m.unpack_critique(probe.messages(critique)[0]) == m.Critique(7, m.BAD)
    term.wait_for_text("critique: bad")
    assert road_block(world, first, 2, 7, critique=-1) in term.plain

    # the next decision replaces the view: left lane at low speed, a car 1 ahead in the middle
    second = world.encode(0, 0, (3, 1, 3))
    shown = len(term.plain)
    decisions.publish(m.pack_decision(m.Decision(8, second, 0)))
    term.wait_for_text("step 8: left lane, low speed; cars ahead: middle 1: move left")
    assert road_block(world, second, 0, 8) in term.plain[shown:]
    time.sleep(REACTION)             # read it first: sooner, the key answers step 7 (irldc_core.teaching.meant_step)
    term.press("g")
    probe.wait_for(lambda: len(probe.messages(critique)) == 2, 30, "a second critique")
    assert m.unpack_critique(probe.messages(critique)[1]) == m.Critique(8, m.GOOD)

    term.press("q")
    assert proc.wait(timeout=30) == 0, term.plain[-2000:]
    probe.wait_for(lambda: probe.messages(mode)[-1].data == "pause", 30, "mode pause on exit")


def test_a_decision_outside_the_road_is_refused_and_counted(probe, teleop):
    term, proc = teleop
    world = HighwayWorld()
    decisions = probe.publisher(topics.DECISION)
    diag = probe.listen_topic(topics.DIAGNOSTICS)
    term.wait_for_text("quit")
    probe.wait_matched(decisions)
    probe.wait_heard_from("/teleop_key")    # its diagnostics reach the probe's listener (made before)
    decisions.publish(m.pack_decision(m.Decision(3, world.n_states, 0)))     # no such state
    probe.wait_for(lambda: (probe.diag(diag, "/teleop_key") or {}).get("rejected total") == "1", 30,
                   "the rejection in the teleop's diagnostics")
    assert "step 3" not in term.read(0.3)
    decisions.publish(m.pack_decision(m.Decision(4, 5, 4)))
    term.wait_for_text("step 4: ")                                           # still running
