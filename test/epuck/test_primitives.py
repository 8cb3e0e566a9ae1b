"""Closed-loop motion primitives in pybullet: each action ends in the intended cell and heading."""

import math

import pytest

from irldc_core import ArenaWorld
from irldc_core.domains.arena import BACKWARD, FORWARD, ROTATE_CCW, ROTATE_CW, STAY
from epuck_sim.closed_loop import ClosedLoop
from irldc_ros.epuck.primitives import LocalisationWatchdog, MotionPrimitive, PoseFuser, compose, relative
from epuck_sim.simulation import ArenaSim

WORLD = ArenaWorld("arena_a")

CASES = [   # (row, col, heading), action
    ((0, 0, 0), FORWARD), ((2, 2, 1), FORWARD), ((4, 3, 2), FORWARD), ((3, 4, 3), FORWARD),
    ((2, 2, 0), BACKWARD), ((1, 4, 1), BACKWARD), ((3, 1, 3), BACKWARD),
    ((1, 1, 0), ROTATE_CW), ((4, 4, 3), ROTATE_CW), ((2, 3, 2), ROTATE_CCW), ((5, 0, 1), ROTATE_CCW),
    ((3, 3, 1), STAY),
    ((2, 5, 0), FORWARD), ((0, 2, 0), ROTATE_CW),           # a wall ahead: the move is blocked
]


@pytest.mark.parametrize("start,action", CASES, ids=[f"{s}-{WORLD.action_names[a]}" for s, a in CASES])
def test_primitive_ends_in_the_intended_cell_and_heading_by_ground_truth(start, action):
    s = WORLD.state(*start)
    x, y, yaw = WORLD.state_pose(s)
    # Start a little off the cell centre, as after a previous action.
    with ArenaSim(WORLD, pose=(x + 0.006, y - 0.004, yaw + math.radians(4)), wheel_slip=0.05, seed=sum(start)) as sim:
        loop = ClosedLoop(sim)
        outcome = loop.execute(action)
        truth = sim.ground_truth()
        want = WORLD.next_state[s, action]
        assert WORLD.pose_to_state(*truth) == want, WORLD.describe(WORLD.pose_to_state(*truth))
        assert outcome.state == s and outcome.next_state == want and not outcome.timed_out
        tx, ty, tyaw = WORLD.state_pose(want)
        assert math.hypot(truth.x - tx, truth.y - ty) < 0.015
        assert abs(math.remainder(truth.yaw - tyaw, 2 * math.pi)) < math.radians(5)


def test_a_sequence_of_actions_does_not_accumulate_error():
    plan = [FORWARD, ROTATE_CCW, FORWARD, ROTATE_CW, BACKWARD, FORWARD]
    s = WORLD.state(1, 1, 0)
    with ArenaSim(WORLD, pose=WORLD.state_pose(s), wheel_slip=0.1, seed=5) as sim:
        loop = ClosedLoop(sim)
        for action in plan:
            outcome = loop.execute(action)
            s = WORLD.next_state[s, action]
            assert outcome.next_state == s
        truth = sim.ground_truth()
        assert WORLD.pose_to_state(*truth) == s
        tx, ty, _ = WORLD.state_pose(s)
        assert math.hypot(truth.x - tx, truth.y - ty) < 0.015


def test_pose_fuser_carries_a_fix_forward_by_odometry():
    fuser = PoseFuser()
    fuser.add_odometry(0.0, (1.0, 2.0, math.pi / 2))        # odom frame: facing +y
    fuser.add_fix(0.0, (0.3, 0.3, 0.0))                     # arena frame: facing +x
    fuser.add_odometry(1.0, (1.0, 2.1, math.pi / 2))        # 0.1 m forward in odom
    assert fuser.pose() == pytest.approx((0.4, 0.3, 0.0))


def test_pose_fuser_interpolates_odometry_at_the_fix_stamp():
    fuser = PoseFuser()
    fuser.add_odometry(0.0, (0.0, 0.0, 0.0))
    fuser.add_odometry(1.0, (0.1, 0.0, 0.0))
    fuser.add_fix(0.5, (0.2, 0.2, 0.0))                     # the image was taken half way
    assert fuser.pose() == pytest.approx((0.25, 0.2, 0.0))


def test_compose_and_relative_are_inverse():
    a, b = (0.1, -0.2, 0.7), (0.3, 0.05, -2.0)
    assert compose(a, relative(a, b)) == pytest.approx(b)


def test_watchdog_is_lost_after_half_a_second_without_a_fix():
    dog = LocalisationWatchdog(0.5)
    assert dog.lost(0.0)
    dog.feed(10.0)
    assert not dog.lost(10.5) and dog.lost(10.51)


def test_primitive_turns_on_the_spot_before_driving_when_the_bearing_is_off():
    s = WORLD.state(2, 2, 0)
    x, y, _ = WORLD.state_pose(s)
    p = MotionPrimitive(WORLD, FORWARD, (x, y, math.radians(40)), 0.0)   # still heading 0
    command = p.update((x, y, math.radians(40)), 0.0)
    assert command.v == 0.0 and command.w < 0 and not command.done


def test_primitive_gives_up_after_its_timeout():
    s = WORLD.state(2, 2, 0)
    p = MotionPrimitive(WORLD, FORWARD, WORLD.state_pose(s), 0.0)
    assert p.update(WORLD.state_pose(s), p.params.timeout + 0.1).done and p.timed_out
