"""The learner's critique window runs on the node clock: with use_sim_time it waits in /clock time."""

import time

import pytest
from rclpy.qos import QoSProfile
from rosgraph_msgs.msg import Clock

from irldc_ros import messages as m
from irldc_ros_base import topics
from irldc_ros_base.conversions import stamp

pytestmark = pytest.mark.ros


def test_the_critique_window_is_measured_in_sim_time(nodes, probe):
    nodes.start("learner", {"use_sim_time": True, "mode": "learn", "critique_window": 2.0, "step_period": 0.0,
                            "seed": 2})
    clock = probe.node.create_publisher(Clock, "/clock", QoSProfile(depth=10))
    policy = probe.publisher(topics.POLICY)
    decisions = probe.listen_topic(topics.DECISION)
    experience = probe.listen_topic(topics.EXPERIENCE)
    probe.wait_matched(clock)
    probe.wait_matched(policy)
    policy.publish(m.pack_policy([[0.2] * 5] * 100))

    sim = [100.0]

    def tick(dt=0.05):
        sim[0] += dt
        msg = Clock()
        msg.clock = stamp(round(sim[0] * 1e9))
        clock.publish(msg)

    def decided():
        tick()
        return probe.messages(decisions)
    probe.wait_for(decided, 60, "a decision while /clock runs")
    t_decision = sim[0]

    time.sleep(3.0)                      # 3 s of wall time, but /clock stands still: the window stays open
    assert probe.messages(experience) == []
    while sim[0] < t_decision + 1.5:     # 1.5 s of sim time: still open
        tick()
        time.sleep(0.01)
    time.sleep(0.5)
    assert probe.messages(experience) == []

    def closed():
        tick()
        return probe.messages(experience)
    record = m.unpack_experience(probe.wait_for(closed, 60, "the window to close in sim time")[0], 100, 5)
    assert sim[0] >= t_decision + 2.0 - 0.05 - 1e-6      # the decision came at most one tick before we saw it
    assert record.critique == m.NO_CRITIQUE and record.source == m.OWN
