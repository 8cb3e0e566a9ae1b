"""The sim and tracker executables over real DDS, and the arena body's localisation watchdog."""

import math
import subprocess

import pytest
import rclpy
from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import PoseStamped
from nav_msgs.msg import Odometry
from rclpy.parameter import Parameter
from rclpy.qos import qos_profile_sensor_data as SENSOR
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import CameraInfo, Image

from irldc_core import ArenaWorld
from irldc_core.domains.arena import FORWARD
from irldc_ros.epuck.arena_body import ArenaBody
from irldc_ros_base.conversions import quaternion_yaw
from rosgraph import Processes, executable, set_parameter, spin_until

pytestmark = pytest.mark.ros


def stamp_key(header):
    return header.stamp.sec, header.stamp.nanosec


@pytest.fixture
def graph(ros_domain):
    rclpy.init()
    procs = Processes()
    nodes = []

    def make_node(name, sim_time=False):
        node = rclpy.create_node(name, parameter_overrides=[Parameter("use_sim_time", value=sim_time)])
        nodes.append(node)
        return node

    try:
        yield procs, make_node
    finally:
        procs.stop()
        for node in nodes:
            node.destroy_node()
        rclpy.shutdown()


def test_sim_and_tracker_publish_every_topic_and_the_tracked_pose_matches_ground_truth(graph):
    procs, make_node = graph
    procs.start("epuck_sim", "sim", "real_time_factor:=1.0", "start:=[2, 3, 1]")
    procs.start("irldc_ros", "tracker", "use_sim_time:=true")
    node = make_node("probe")
    got = {"odom": [], "image": [], "info": [], "clock": [], "pose": [], "truth": {}}
    node.create_subscription(Odometry, "odom", got["odom"].append, SENSOR)
    node.create_subscription(Image, "overhead_camera/image_raw", got["image"].append, SENSOR)
    node.create_subscription(CameraInfo, "overhead_camera/camera_info", got["info"].append, SENSOR)
    node.create_subscription(Clock, "clock", got["clock"].append, 10)
    node.create_subscription(PoseStamped, "epuck/pose", got["pose"].append, SENSOR)
    node.create_subscription(PoseStamped, "sim/ground_truth",
                             lambda m: got["truth"].__setitem__(stamp_key(m.header), m), SENSOR)
    def shared_stamp():
        return {stamp_key(i.header) for i in got["info"]} & {stamp_key(i.header) for i in got["image"]}

    def poses_with_truth():
        return [p for p in got["pose"] if stamp_key(p.header) in got["truth"]]

    # Best-effort topics: a busy probe may miss messages, so wait until each kind has been seen together.
    spin_until(node, lambda: len(poses_with_truth()) >= 3 and got["odom"] and got["clock"] and shared_stamp(),
               60, "poses from the tracker with their ground truth, and a camera frame with its camera_info")
    image, info = got["image"][-1], got["info"][-1]
    assert (image.encoding, image.width, image.height, len(image.data)) == ("rgb8", 640, 480, 640 * 480 * 3)
    assert info.k[0] > 0 and info.width == 640 and info.header.frame_id == image.header.frame_id
    assert got["odom"][-1].header.frame_id == "odom"
    matched = [(p, got["truth"][stamp_key(p.header)]) for p in got["pose"] if stamp_key(p.header) in got["truth"]]
    assert matched, "no pose shares a stamp with the ground truth"
    for pose, truth in matched:
        assert pose.header.frame_id == "arena"
        d = math.hypot(pose.pose.position.x - truth.pose.position.x, pose.pose.position.y - truth.pose.position.y)
        dyaw = math.remainder(quaternion_yaw(pose.pose.orientation) - quaternion_yaw(truth.pose.orientation),
                              2 * math.pi)
        # test_tracking measures 0.5 mm RMS, 0.8 mm and 0.9° at worst on rendered frames
        assert d < 0.0015 and abs(dyaw) < math.radians(1.5), (d, math.degrees(dyaw))
    world = ArenaWorld("arena_a")
    p = matched[-1][0].pose
    assert world.pose_to_state(p.position.x, p.position.y, quaternion_yaw(p.orientation)) == world.state(2, 3, 1)


def test_a_covered_camera_stops_the_robot_within_half_a_second_and_the_action_resumes(graph):
    procs, make_node = graph
    procs.start("epuck_sim", "sim", "real_time_factor:=1.0", "start:=[1, 1, 0]", "wheel_slip:=0.0")
    procs.start("irldc_ros", "tracker", "use_sim_time:=true")
    node = make_node("learner_probe", sim_time=True)
    world = ArenaWorld("arena_a")
    body = ArenaBody(node, world)
    truth = []
    node.create_subscription(PoseStamped, "sim/ground_truth", lambda m: truth.append(
        (m.header.stamp.sec + m.header.stamp.nanosec * 1e-9, m.pose.position.x, m.pose.position.y)), SENSOR)
    spin_until(node, lambda: body.state() is not None and truth, 60, "the body to be localised")
    assert body.state() == world.state(1, 1, 0)
    x0 = truth[-1][1]
    body.execute(FORWARD)
    spin_until(node, lambda: truth[-1][1] - x0 > 0.02, 30, "the robot to start moving")
    set_parameter(node, "sim", "camera_covered", True)
    t_cover = truth[-1][0]
    spin_until(node, lambda: truth[-1][0] > t_cover + 1.5, 30, "1.5 s of sim time")
    t_last = body.watchdog.last
    assert t_last <= t_cover + 0.2                      # no pose from black frames
    assert body.state() is None and body.poll() is None  # the learner waits
    moving = [s for s in truth if t_last - 0.3 <= s[0] <= t_last]
    assert moving[-1][1] - moving[0][1] > 0.005, "the robot was not moving when the camera was covered"
    stopped = [s for s in truth if s[0] >= t_last + 0.5 + 0.05]
    assert stopped and max(s[1] for s in stopped) - min(s[1] for s in stopped) < 0.002   # rocking, not driving
    set_parameter(node, "sim", "camera_covered", False)
    result = []
    spin_until(node, lambda: result.append(body.poll()) or result[-1] is not None, 60, "the action to finish")
    assert result[-1] == world.state(1, 2, 0)


def test_the_tracker_says_in_diagnostics_when_the_robot_is_not_found(graph):
    procs, make_node = graph
    procs.start("epuck_sim", "sim", "real_time_factor:=0.0", "camera_covered:=true")
    procs.start("irldc_ros", "tracker", "use_sim_time:=true")
    node = make_node("probe")
    poses, status = [], {}

    def on_diagnostics(msg):
        for s in msg.status:
            if s.name.endswith("tracker"):
                status.update({kv.key: kv.value for kv in s.values}, level=s.level, message=s.message)

    node.create_subscription(PoseStamped, "epuck/pose", poses.append, SENSOR)
    node.create_subscription(DiagnosticArray, "diagnostics", on_diagnostics, 10)
    spin_until(node, lambda: int(status.get("robot not found", 0)) >= 5 and "not found" in status.get("message", ""),
               60, "the tracker to report misses")
    assert status["level"] == b"\x01" and not poses and status["poses published"] == "0"


def test_a_bad_domain_file_is_one_clear_line_and_exit_2(ros_domain, tmp_path):
    bad = tmp_path / "arena.yaml"
    bad.write_text("name: x\nkind: arena\nrows: 2\n")
    run = subprocess.run([executable("epuck_sim", "sim"), "--ros-args", "-p", f"domain_file:={bad}"],
                         capture_output=True, text=True, timeout=60)
    assert run.returncode == 2
    assert str(bad) in run.stderr and "Traceback" not in run.stderr + run.stdout


@pytest.mark.timeout(240)      # the collector is given 180 s
def test_collect_transitions_logs_triplets_and_saves_the_section_7_model(graph, tmp_path):
    from irldc_core.domains.arena import load_transition_model
    from epuck_sim.collect_node import read_log
    procs, _ = graph
    procs.start("epuck_sim", "sim", "real_time_factor:=2.0", "start:=[2, 2, 0]")
    procs.start("irldc_ros", "tracker", "use_sim_time:=true")
    log, model = tmp_path / "triplets.csv", tmp_path / "model.npz"
    collector = procs.start("epuck_sim", "collect_transitions", "use_sim_time:=true", "actions:=6",
                            f"log:={log}", f"model:={model}")
    out, _ = collector.communicate(timeout=180)
    assert collector.returncode == 0, out
    world = ArenaWorld("arena_a")
    triplets = read_log(log, world)
    assert len(triplets) == 6
    assert all(world.next_state[s, a] == s2 for s, a, s2 in triplets), triplets
    T = load_transition_model(model, world)
    assert T.shape == (world.n_states * world.n_actions, world.n_states)
    assert abs(T.sum(axis=1) - 1).max() < 1e-9
    s, a, s2 = triplets[0]
    assert T[s * world.n_actions + a, s2] > 0.9            # one observation outweighs the α = 0.1 prior
