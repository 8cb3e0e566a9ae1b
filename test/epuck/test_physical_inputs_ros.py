"""Issue 29 over real DDS: the sim survives a hostile cmd_vel, the tracker a hostile camera_info."""

import math
import time

import pytest
from geometry_msgs.msg import Twist
from sensor_msgs.msg import CameraInfo, Image

from irldc_ros_base import topics

pytestmark = pytest.mark.ros


def seconds(header):
    return header.stamp.sec + header.stamp.nanosec * 1e-9


def test_the_sim_refuses_a_cmd_vel_of_1e308_and_a_nan_and_keeps_publishing_finite_odometry(nodes, probe):
    sim = nodes.start("sim", {"real_time_factor": 1.0, "start": "[2, 2, 0]", "wheel_slip": 0.0}, package="epuck_sim")
    odom, diag = probe.listen_topic(topics.ODOM), probe.listen_topic(topics.DIAGNOSTICS)
    cmd = probe.publisher(topics.CMD_VEL)
    probe.wait_matched(cmd)
    probe.wait_for(lambda: probe.messages(odom), 60, "odometry")
    for v, w in [(0.05, 0.0), (1e308, 0.0), (math.nan, 0.0), (0.0, -1e308)]:
        msg = Twist()
        msg.linear.x, msg.angular.z = v, w
        cmd.publish(msg)

    def refused():
        values = probe.diag(diag, "sim") or {}
        return values.get("rejected cmd_vel too_fast") == "2" and values.get("rejected cmd_vel not_finite") == "1"

    probe.wait_for(refused, 30, "the three refusals in the sim's diagnostics")
    t_refused = seconds(probe.messages(odom)[-1].header)
    probe.wait_for(lambda: seconds(probe.messages(odom)[-1].header) > t_refused + 0.5, 30, "0.5 s more odometry")
    assert sim.poll() is None, nodes.log(sim)
    for msg in probe.messages(odom):
        p, q, tw = msg.pose.pose.position, msg.pose.pose.orientation, msg.twist.twist
        assert all(math.isfinite(v) for v in (p.x, p.y, q.z, q.w, tw.linear.x, tw.angular.z)), msg
    assert max(m.pose.pose.position.x for m in probe.messages(odom)) > 0.01     # the good command held
    assert (probe.diag(diag, "sim") or {}).get("cmd_vel received") == "1"


def test_the_tracker_refuses_a_camera_info_scaled_by_1e300_and_keeps_the_last_good_one(nodes, probe, arena_sim):
    arena_sim.place(0.30, 0.42, 0.5)
    arena_sim.step(0.02)
    truth, rgb, K = arena_sim.ground_truth(), arena_sim.render(), arena_sim.camera.K
    tracker = nodes.start("tracker", {}, package="irldc_ros")
    pose, diag = probe.listen_topic(topics.POSE), probe.listen_topic(topics.DIAGNOSTICS)
    pub_info, pub_image = probe.publisher(topics.CAMERA_INFO), probe.publisher(topics.IMAGE)
    probe.wait_matched(pub_info)
    probe.wait_matched(pub_image)

    def info(scale):
        msg = CameraInfo(width=640, height=480)
        k = K.copy()
        k[:2] *= scale                   # fx, fy, cx, cy; K[2, 2] stays 1
        msg.k = k.ravel().tolist()
        return msg

    def frames(infos, until, what):
        deadline = time.monotonic() + 60
        while not until():
            assert time.monotonic() < deadline, f"timed out waiting for {what}"
            for msg in infos:
                pub_info.publish(msg)
            image = Image(height=480, width=640, encoding="rgb8", step=640 * 3, data=rgb.tobytes())
            image.header.stamp, image.header.frame_id = probe.node.get_clock().now().to_msg(), topics.CAMERA_FRAME
            pub_image.publish(image)
            time.sleep(0.1)

    frames([info(1.0)], lambda: len(probe.messages(pose)) >= 3, "poses with the good camera_info")
    tracked = len(probe.messages(pose))

    def refused():
        values = probe.diag(diag, "tracker") or {}
        return int(values.get("rejected overhead_camera/camera_info focal_out_of_range", 0)) >= 4

    frames([info(1e300), info(1e-300)], lambda: refused() and len(probe.messages(pose)) >= tracked + 3,
           "refusals and more poses")
    assert tracker.poll() is None, nodes.log(tracker)
    for msg in probe.messages(pose):
        p = msg.pose.position
        assert math.hypot(p.x - truth.x, p.y - truth.y) < 0.002, (p.x, p.y)
    assert probe.diag(diag, "tracker")["calibrations"] == "1"          # the good K was never replaced
