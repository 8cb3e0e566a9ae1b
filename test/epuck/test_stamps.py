"""Simulated time runs forward: stamps are made from integer nanoseconds, never from a rounded float.

The bug this guards against: ``nanosec = round(frac·1e9) % 1e9`` without a carry into ``sec``
turned 91.9999999 s into 91.000 s, so ``clock``, ``odom``, the camera, ``sim/ground_truth``
and ``epuck/pose`` (the image's stamp) jumped back a second at about half the whole seconds.
"""

import pytest
import rclpy
from geometry_msgs.msg import PoseStamped
from nav_msgs.msg import Odometry
from rclpy.qos import qos_profile_sensor_data as SENSOR
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import Image

from irldc_ros_base.conversions import NS_PER_S, stamp
from rosgraph import Processes, spin_until

SPAN_NS = 10 * NS_PER_S        # the issue's ≥ 10 s of every stream


def ns(t):
    return t.sec * NS_PER_S + t.nanosec


def test_a_stamp_carries_whole_seconds_and_refuses_a_float():
    assert (stamp(91_999_999_999).sec, stamp(91_999_999_999).nanosec) == (91, 999_999_999)
    assert (stamp(92 * NS_PER_S).sec, stamp(92 * NS_PER_S).nanosec) == (92, 0)
    with pytest.raises(TypeError):
        stamp(91.9999999995)


def test_simulated_time_is_whole_physics_steps_in_integer_nanoseconds(arena_sim):
    times = []
    for _ in range(130):                        # 2.17 s in ticks of 1/60 s: two whole seconds crossed
        arena_sim.step(1.0 / 60.0)
        times.append(arena_sim.time_ns)
    assert all(isinstance(t, int) for t in times)
    assert all(b > a for a, b in zip(times, times[1:]))
    assert times[-1] == arena_sim.steps * NS_PER_S // 240      # exact at 240 Hz physics: no float drift
    assert len({t // NS_PER_S for t in times}) == 3


def backwards(stamps):
    return [(a, b) for a, b in zip(stamps, stamps[1:]) if b < a]


@pytest.mark.ros
def test_every_stream_runs_forward_for_10_s_of_sim_time_at_real_time_factors_0_and_1(ros_domain):
    procs = Processes()
    rclpy.init()
    node = rclpy.create_node("stamp_probe")
    streams = {}
    try:
        for rtf in (0, 1):                      # both at once, each robot in its own namespace
            ns_ = f"/rtf{rtf}"
            procs.start("epuck_sim", "sim", f"real_time_factor:={rtf}.0", "camera_rate:=5.0",
                        "start:=[2, 3, 1]", remap=[f"__ns:={ns_}"])
            procs.start("irldc_ros", "tracker", remap=[f"__ns:={ns_}"])
            for topic, cls, qos, key in (("clock", Clock, 10, lambda m: m.clock),
                                         ("odom", Odometry, SENSOR, lambda m: m.header.stamp),
                                         ("overhead_camera/image_raw", Image, SENSOR, lambda m: m.header.stamp),
                                         ("sim/ground_truth", PoseStamped, SENSOR, lambda m: m.header.stamp),
                                         ("epuck/pose", PoseStamped, SENSOR, lambda m: m.header.stamp)):
                got = streams[f"rtf {rtf}: {topic}"] = []
                node.create_subscription(cls, f"{ns_}/{topic}", lambda m, got=got, key=key: got.append(ns(key(m))),
                                         qos)

        def long_enough():
            return all(len(s) > 1 and s[-1] - s[0] >= SPAN_NS for s in streams.values())

        try:
            spin_until(node, long_enough, 120, "10 s of sim time on every stream")
        except AssertionError as exc:
            raise AssertionError(f"{exc}; got " + ", ".join(
                f"{k}: {(s[-1] - s[0]) / NS_PER_S if s else 0:.1f} s" for k, s in streams.items())) from None
    finally:
        procs.stop()
        node.destroy_node()
        rclpy.shutdown()
    for name, stamps in streams.items():
        assert not backwards(stamps), f"{name} ran back: " + ", ".join(
            f"{a / NS_PER_S:.9f} → {b / NS_PER_S:.9f}" for a, b in backwards(stamps)[:5])
        assert len({t // NS_PER_S for t in stamps}) >= 10, name   # ten whole seconds crossed
