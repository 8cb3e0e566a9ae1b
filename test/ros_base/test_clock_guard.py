"""A node's clock under a hostile /clock (irldc_ros_base.clock_guard): rules on an injected wall clock,
then a learner over DDS fed a clock that jumps back and goes negative."""

import pytest
from rosgraph_msgs.msg import Clock

from irldc_ros_base.clock_guard import SteadyTime, clock_problem


class Wall:
    def __init__(self):
        self.t = 0.0

    def __call__(self):
        return self.t


def test_a_jump_back_is_absorbed_and_said_and_the_timeline_never_runs_back():
    said, wall = [], Wall()
    steady = SteadyTime(said.append, wall=wall)
    assert steady(100.0) == 100.0
    wall.t = 1.0
    assert steady(101.0) == 101.0
    wall.t = 2.0
    assert steady(1.0) == 101.0                 # 100 s back: the timeline stays where it was
    wall.t = 3.0
    assert steady(2.0) == pytest.approx(102.0)  # and goes on from there at the clock's pace
    assert len(said) == 1 and "jumped back by 100 s" in said[0]
    assert steady(1.9) == pytest.approx(102.0)  # jitter below JUMP: held, not a jump
    assert len(said) == 1


def test_a_clock_that_stands_still_is_said_once_and_again_when_it_moves():
    said, wall = [], Wall()
    steady = SteadyTime(said.append, wall=wall, stall=5.0)
    steady(10.0)
    for t in (1.0, 4.0, 6.0, 9.0):
        wall.t = t
        steady(10.0)
    assert len(said) == 1 and "stood still" in said[0]
    steady(10.5)
    assert said[-1] == "the clock moves again"


def test_clock_times_rclpy_cannot_take_are_named():
    msg = Clock()
    assert clock_problem(msg) is None
    msg.clock.sec = -5
    assert clock_problem(msg) == "negative_time"


@pytest.mark.ros
def test_a_learner_on_sim_time_survives_a_clock_that_jumps_back_and_goes_negative(nodes, probe):
    import time
    from irldc_ros import messages as m
    from irldc_ros_base import topics
    clock = probe.publisher(topics.CLOCK)
    learner = nodes.start("learner", {"use_sim_time": True, "mode": "learn", "critique_window": 2.0,
                                      "step_period": 0.0, "wait_for_estimator": False,
                                      "seed": 1})
    policy = probe.publisher(topics.POLICY)
    decisions = probe.listen_topic(topics.DECISION)
    diag = probe.listen_topic(topics.DIAGNOSTICS)
    probe.wait_matched(clock)
    probe.wait_matched(policy)
    policy.publish(m.pack_policy([[0.2] * 5] * 100))

    def tick(seconds):
        msg = Clock()
        msg.clock.sec, msg.clock.nanosec = int(seconds // 1), int((seconds % 1) * 1e9) if seconds >= 0 else 0
        if seconds < 0:
            msg.clock.sec = int(seconds)
        clock.publish(msg)

    t = 1000.0
    for _ in range(30):
        t += 0.5
        tick(t)
        time.sleep(0.05)
    before = len(probe.messages(decisions))
    assert before >= 2
    tick(5.0)                                   # 1000 s back
    time.sleep(0.5)                             # rclpy's /clock reader keeps the latest message only
    tick(-3.0)                                  # negative: rclpy cannot take it
    time.sleep(0.5)
    for i in range(40):                         # the clock goes on from 5 s: decisions go on, 2 s windows
        tick(5.0 + 0.25 * (i + 1))
        time.sleep(0.05)
    probe.wait_for(lambda: len(probe.messages(decisions)) >= before + 2, 30, "decisions after the jump")
    values = probe.wait_for(lambda: (v := probe.diag(diag, "/learner")) and "rejected clock negative_time" in v and v,
                            30, "the negative clock counted")
    assert values["rejected clock negative_time"] == "1"
    assert learner.poll() is None
    assert "jumped back" in nodes.log(learner)


@pytest.mark.ros
def test_a_second_clock_publisher_on_the_domain_is_said_once(nodes, probe):
    import time
    from irldc_ros_base import topics
    first, second = probe.publisher(topics.CLOCK), probe.node.create_publisher(Clock, "/clock", 10)
    learner = nodes.start("learner", {"use_sim_time": True, "mode": "pause", "wait_for_estimator": False})
    probe.wait_matched(first)
    probe.wait_matched(second)
    for i in range(20):                          # two clocks interleaving: one runs 100 s behind the other
        msg = Clock()
        msg.clock.sec = 1000 + i if i % 2 else 900 + i
        (first if i % 2 else second).publish(msg)
        time.sleep(0.05)
    probe.wait_for(lambda: "/clock has 2 publishers" in nodes.log(learner), 30, "the second clock publisher said")
    assert nodes.log(learner).count("/clock has 2 publishers") == 1
    assert learner.poll() is None
