"""The highway taught through the ROS graph: learner (``domain_mode: highway``) and teleop_key in a
real pseudo-terminal, over real DDS. The person sees the road for the learner's own decision and
their keys reach the learner as demonstrations and critiques (issue 7)."""

import subprocess
import time

import numpy as np
import pytest

from graph_helpers import exe, ros_args
from pty_terminal import Terminal
from irldc_core.domains.highway import HighwayWorld
from irldc_core.domains.highway_view import render_road
from irldc_ros import messages as m
from irldc_ros_base import topics

pytestmark = pytest.mark.ros

LEARNER = {"domain_file": "highway", "domain_mode": "highway", "seed": 3, "critique_window": 30.0,
           "step_period": 0.2, "advance_on_critique": True}


def test_the_person_sees_the_road_of_the_learners_decision_and_teaches_it(probe, nodes):
    world = HighwayWorld()
    decisions = probe.listen_topic(topics.DECISION)
    experience = probe.listen_topic(topics.EXPERIENCE)
    states = probe.listen_topic(topics.STATE)
    diag = probe.listen_topic(topics.DIAGNOSTICS)
    policy = probe.publisher(topics.POLICY)
    nodes.start("learner", LEARNER)
    term = Terminal()
    teleop = subprocess.Popen([exe("teleop_key")] + ros_args({"domain_file": "highway", "colour": False}),
                              stdin=term.slave, stdout=term.slave, stderr=term.slave, close_fds=True)
    try:
        term.wait_for_text("quit")
        probe.wait_for(lambda: probe.messages(states), 60, "the learner's first state")
        probe.wait_for(lambda: probe.node.count_publishers(topics.MODE.name) >= 1, 30, "teleop publishers")
        probe.wait_for(lambda: probe.node.count_subscribers(topics.TEACHER_ACTION.name) >= 1, 30,
                       "the learner's subscription")

        # a demonstration: "i" is speed up, executed by the highway body from the learner's state
        start = probe.messages(states)[-1].data
        term.press("1")
        probe.wait_for(lambda: (probe.diag(diag, "/learner") or {}).get("mode") == "demonstrate", 30,
                       "the learner in demonstrate mode (the teleop's mode reached it)")
        def records():                  # the experience records (the stream also carries mode changes)
            got = (m.unpack_experience(x, world.n_states, world.n_actions, mode_changes=True)
                   for x in probe.messages(experience))
            return [e for e in got if isinstance(e, m.Experience)]

        for _ in range(5):              # as a person would: press again if the car did not move
            term.press("i")
            deadline = time.monotonic() + 5.0
            while not records() and time.monotonic() < deadline:
                time.sleep(0.05)
            if records():
                break
        probe.wait_for(records, 30, "the demonstration's experience")
        demo = records()[0]
        assert (demo.state, demo.action, demo.source) == (start, 2, 0)
        assert world.mdp.P[demo.state * world.n_actions + 2, demo.next_state] > 0    # a step of the road's model

        # learning: the learner decides from a (uniform) policy; the road of its decision is on screen
        policy.publish(m.pack_policy(np.full((world.n_states, world.n_actions), 1.0 / world.n_actions)))
        term.press("2")
        probe.wait_for(lambda: probe.messages(decisions), 60, "a decision of the learner")
        d = m.unpack_decision(probe.messages(decisions)[0], world.n_states, world.n_actions)
        term.wait_for_text(f"step {d.step}: {world.describe(d.state, d.action)}")
        assert "\n".join(render_road(world, d.state, d.action, step=d.step)) in term.plain
        term.press("b")
        probe.wait_for(lambda: any(e.step == d.step for e in records()), 60, "the critiqued decision's experience")
        e = next(x for x in records() if x.step == d.step)
        assert (e.state, e.action, e.critique, e.source) == (d.state, d.action, m.BAD, 1)
        term.press("q")
        assert teleop.wait(timeout=30) == 0
    finally:
        if teleop.poll() is None:
            teleop.kill()
            teleop.wait()
        term.close()
