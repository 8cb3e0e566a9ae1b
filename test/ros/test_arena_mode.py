"""The learner in arena mode (domain_mode: epuck) and the estimator on a saved §7 model, over real DDS.

The learner drives the pybullet e-puck of ``sim`` through the poses of
``tracker`` — real processes, real rendering, real OpenCV — and must stop the
robot when the poses stop and carry on when they return.
"""

import subprocess
import threading

import numpy as np
import pytest
from geometry_msgs.msg import PoseStamped, Twist
from rcl_interfaces.srv import SetParameters
from rclpy.parameter import Parameter
from rclpy.qos import qos_profile_sensor_data as SENSOR
from rosgraph_msgs.msg import Clock

from irldc_core import ArenaWorld, soft_solve
from irldc_core.domains.arena import FORWARD, save_transition_model
from irldc_ros import messages as m
from irldc_ros_base import topics
from irldc_core.domains.arena import planning_mdp

from graph_helpers import exe, start_learner

pytestmark = pytest.mark.ros


def seconds(stamp):
    return stamp.sec + stamp.nanosec * 1e-9


class RobotWatch:
    """Ground truth, tracked poses, cmd_vel (with the sim time it arrived at) and the clock, in the probe."""

    def __init__(self, probe):
        self.lock = threading.Lock()
        self.clock, self.truth, self.poses, self.twists = 0.0, [], [], []
        node = probe.node
        node.create_subscription(Clock, "clock", self.on_clock, 10)
        node.create_subscription(PoseStamped, "sim/ground_truth", self.on_truth, SENSOR)
        node.create_subscription(PoseStamped, "epuck/pose", self.on_pose, SENSOR)
        node.create_subscription(Twist, "cmd_vel", self.on_twist, 10)

    def on_clock(self, msg):
        with self.lock:
            self.clock = seconds(msg.clock)

    def on_truth(self, msg):
        with self.lock:
            self.truth.append((seconds(msg.header.stamp), msg.pose.position.x, msg.pose.position.y))

    def on_pose(self, msg):
        with self.lock:
            self.poses.append(seconds(msg.header.stamp))

    def on_twist(self, msg):
        with self.lock:
            self.twists.append((self.clock, msg.linear.x, msg.angular.z))

    def snapshot(self):
        with self.lock:
            return self.clock, list(self.truth), list(self.poses), list(self.twists)


def set_parameter(probe, target, name, value):
    client = probe.node.create_client(SetParameters, f"/{target}/set_parameters")
    assert client.wait_for_service(timeout_sec=30), f"/{target}/set_parameters did not appear"
    future = client.call_async(SetParameters.Request(parameters=[Parameter(name, value=value).to_parameter_msg()]))
    probe.wait_for(future.done, 30, f"setting {name} on {target}")
    assert future.result().results[0].successful
    probe.node.destroy_client(client)


def forward_policy(world):
    pi = np.zeros((world.n_states, world.n_actions))
    pi[:, FORWARD] = 1.0
    return pi


def test_the_learner_stops_the_robot_when_poses_stop_for_half_a_second_and_resumes_when_they_return(nodes, probe):
    world = ArenaWorld("arena_a")
    nodes.start("sim", {"real_time_factor": 1.0, "start": "[1, 1, 0]", "wheel_slip": 0.0}, package="epuck_sim")
    nodes.start("tracker", {"use_sim_time": True}, package="irldc_ros")
    learner = nodes.start("learner", {"domain_file": "arena_a", "domain_mode": "epuck", "use_sim_time": True,
                                      "mode": "learn", "exploration": "greedy", "critique_window": 0.05,
                                      "step_period": 0.0, "seed": 0})
    watch = RobotWatch(probe)
    state_name = probe.listen_topic(topics.STATE)
    decision_name = probe.listen_topic(topics.DECISION)
    experience_name = probe.listen_topic(topics.EXPERIENCE)
    pub_policy = probe.publisher(topics.POLICY)
    probe.wait_matched(pub_policy, timeout=60)
    start = world.state(1, 1, 0)
    # Once localised the learner says where it stands (state numbering of ARCHITECTURE.md).
    probe.wait_for(lambda: [s.data for s in probe.messages(state_name)] == [start], 60, "the learner's first state")
    # The probe's own best-effort subscriptions may match late on a loaded or fresh machine.
    probe.wait_for(lambda: watch.snapshot()[1] and watch.snapshot()[2], 60, "ground truth and poses in the probe")
    pub_policy.publish(m.pack_policy(forward_policy(world)))
    probe.wait_for(lambda: probe.messages(decision_name), 30, "the first decision")
    assert list(probe.messages(decision_name)[0].data) == [0, start, FORWARD]
    x0 = watch.snapshot()[1][-1][1]
    probe.wait_for(lambda: watch.snapshot()[1][-1][1] - x0 > 0.02, 30, "the robot to drive forward")
    probe.wait_for(lambda: watch.snapshot()[2], 30, "tracked poses reaching the probe")

    set_parameter(probe, "sim", "camera_covered", True)
    t_cover = watch.snapshot()[0]
    probe.wait_for(lambda: watch.snapshot()[0] > t_cover + 2.0, 30, "2 s of sim time with the camera covered")
    _, truth, poses, twists = watch.snapshot()
    t_last = poses[-1]
    assert t_last <= t_cover + 0.2                                  # black frames give no pose
    assert probe.messages(experience_name) == []                    # the action has not ended: the learner waits
    moving = [x for t, x, _ in truth if t_last - 0.3 <= t <= t_last]
    assert moving[-1] - moving[0] > 0.005, "the robot was not moving when the poses stopped"
    after = [(v, w) for t, v, w in twists if t > t_last + 0.5 + 0.1]
    assert after and all(v == 0.0 and w == 0.0 for v, w in after)   # zero Twist within 0.5 s, and no motion since
    still = [x for t, x, _ in truth if t >= t_last + 0.5 + 0.1]
    assert still and max(still) - min(still) < 0.002                # stopped (rocking, not driving)
    assert learner.poll() is None

    set_parameter(probe, "sim", "camera_covered", False)
    probe.wait_for(lambda: probe.messages(experience_name), 60, "the action to finish once poses return")
    e = m.unpack_experience(probe.messages(experience_name)[0], world.n_states, world.n_actions)
    assert (e.step, e.state, e.action, e.next_state, e.source) == (0, start, FORWARD, world.state(1, 2, 0), m.OWN)
    _, truth, _, _ = watch.snapshot()
    assert truth[-1][1] - x0 > 0.1                                  # it drove on into the next cell


def skewed_model(world, path):
    """A §7 model in which 'forward' never moves the robot (5 logged failures per state)."""
    triplets = [(s, FORWARD, s) for s in range(world.n_states) for _ in range(5)]
    save_transition_model(path, world, triplets)
    return path


def test_the_estimator_plans_on_a_saved_section_7_transition_model(nodes, probe, tmp_path):
    world = ArenaWorld("arena_a")
    model = skewed_model(world, tmp_path / "model.npz")
    nodes.start("reward_estimator", {"domain_file": "arena_a", "transition_model": str(model),
                                     "log_dir": str(tmp_path / "logs"), "resume": False, "batch": 1000})
    policy_name = probe.listen_topic(topics.POLICY)
    pub = probe.publisher(topics.EXPERIENCE)
    probe.wait_matched(pub, timeout=60)
    # Demonstrations: drive forward along row 0, then rotate.
    demos = [(world.state(0, c, 0), FORWARD) for c in range(5)] + [(world.state(0, 5, 0), 3)]
    for step, (s, a) in enumerate(demos):
        pub.publish(m.pack_experience(m.Experience(step, s, a, int(world.next_state[s, a]), m.NO_CRITIQUE,
                                                   m.DEMONSTRATION)))
    diag_name = probe.listen_topic(topics.DIAGNOSTICS)
    probe.wait_for(lambda: (probe.diag(diag_name, "reward_estimator") or {}).get("records") == str(len(demos)),
                   30, "the estimator to record every demonstration")
    reply = probe.call_trigger(topics.UPDATE_REWARD)
    assert reply["records"] == len(demos) and reply["updates"] == 1
    theta = np.array(reply["theta"])
    probe.wait_for(lambda: len(probe.messages(policy_name)) >= 2, 30, "the policy of the update")
    pi = m.unpack_policy(probe.messages(policy_name)[-1], world.n_states, world.n_actions)
    on_model = soft_solve(planning_mdp(world, str(model)), theta, 5.0, jacobian=False).pi
    on_nominal = soft_solve(world.mdp, theta, 5.0, jacobian=False).pi
    assert np.abs(on_model - on_nominal).max() > 0.05               # the two models do disagree
    np.testing.assert_allclose(pi, on_model, atol=1e-6)


def test_a_transition_model_made_for_another_arena_stops_the_estimator_with_one_line(ros_domain, tmp_path):
    model = skewed_model(ArenaWorld("arena_b"), tmp_path / "arena_b_model.npz")
    run = subprocess.run([exe("reward_estimator"), "--ros-args", "-p", "domain_file:=arena_a",
                          "-p", f"transition_model:={model}", "-p", f"log_dir:={tmp_path / 'logs'}"],
                         capture_output=True, text=True, timeout=60)
    assert run.returncode == 2
    assert str(model) in run.stderr and "another domain file" in run.stderr
    assert "Traceback" not in run.stderr + run.stdout


def test_a_grid_domain_in_epuck_mode_is_refused_with_one_line(ros_domain):
    run = subprocess.run([exe("learner"), "--ros-args", "-p", "domain_file:=grid_10x10", "-p", "domain_mode:=epuck"],
                         capture_output=True, text=True, timeout=60)
    assert run.returncode == 2
    assert "grid_10x10" in run.stderr and "use domain_mode grid" in run.stderr
    assert "Traceback" not in run.stderr + run.stdout


def test_the_learner_refuses_a_demonstration_while_the_robot_is_not_localised(nodes, probe):
    nodes.start("sim", {"real_time_factor": 1.0, "camera_covered": True}, package="epuck_sim")
    nodes.start("tracker", {"use_sim_time": True}, package="irldc_ros")
    diag_name, experience_name, pub = start_learner(nodes, probe, {
        "domain_file": "arena_a", "domain_mode": "epuck", "use_sim_time": True, "mode": "demonstrate"})
    pub.publish(m.pack_action(FORWARD))
    probe.wait_for(lambda: (probe.diag(diag_name, "learner") or {}).get("rejected irldc/teacher_action no_state") == "1",
                   30, "the rejection in diagnostics")
    assert probe.messages(experience_name) == []


def test_the_session_refuses_a_transition_model_of_another_arena_before_starting_anything(ros_domain, tmp_path):
    model = skewed_model(ArenaWorld("arena_b"), tmp_path / "arena_b_model.npz")
    run = subprocess.run([exe("irldc-session"), "--domain", "arena_a", "--transition-model", str(model),
                          "--out", str(tmp_path / "session"), "--no-progress"],
                         capture_output=True, text=True, timeout=60)
    assert run.returncode == 2
    assert str(model) in run.stderr and "another domain file" in run.stderr
    assert "Traceback" not in run.stderr + run.stdout
    assert not (tmp_path / "session" / "sim.log").exists()         # no node was started


def test_the_session_help_lists_the_arena_options():
    run = subprocess.run([exe("irldc-session"), "--help"], capture_output=True, text=True, timeout=60)
    assert run.returncode == 0, run.stderr
    for option in ("--domain", "--collect", "--transition-model", "--real-time-factor", "--demo-optimality"):
        assert option in run.stdout
