"""The ``sim`` node: a pybullet e-puck in its arena, with the interfaces of a real e-puck driver.

In: ``cmd_vel`` (geometry_msgs/Twist). Out: ``odom`` (nav_msgs/Odometry,
stepper-count dead reckoning that drifts), ``overhead_camera/image_raw``
(rgb8) and ``overhead_camera/camera_info``, ``sim/ground_truth``
(PoseStamped, frame ``arena``: for tests and benchmarks only), ``clock`` and
``diagnostics``. The simulation itself is :class:`epuck_sim.simulation.ArenaSim`;
``camera_tilt``, ``lens_k1``, ``light``, ``colour_cast``, ``noise``, ``blur`` and
``jpeg_quality`` make the camera a webcam's (:mod:`epuck_sim.webcam`).

A ``cmd_vel`` beyond the e-puck's limits (``|linear.x| ≤ 0.13 m/s``,
``|angular.z| ≤ 4.9 rad/s``, every component finite:
:func:`irldc_ros.epuck.inputs.check_twist`) is refused, counted in diagnostics
(``rejected cmd_vel <reason>``) with one warning per period, and the previous
command holds (until ``cmd_vel_timeout`` stops the wheels).

Service ``sim/respawn`` (std_srvs/Trigger): put the robot, at rest, on a state
drawn from the domain's start distribution — what a person does between two
episodes of the real experiment. The reply's message is JSON
``{"state", "time", "pose"}``: poses stamped after ``time`` show the new place.

Time: the node owns simulated time and publishes it on ``clock``; every other
node runs with ``use_sim_time``. Each tick of a steady wall timer advances the
simulation by ``tick`` seconds; ``real_time_factor`` paces the ticks
(``0`` = as fast as the machine allows). Stamps are made from the simulation's
integer nanoseconds (:func:`irldc_ros_base.conversions.stamp`), so every stream runs forward.
"""

from __future__ import annotations

import json
import sys
import time

import numpy as np

from geometry_msgs.msg import PoseStamped
from nav_msgs.msg import Odometry
from rcl_interfaces.msg import SetParametersResult
from rclpy.clock import Clock, ClockType
from rclpy.node import Node
from rosgraph_msgs.msg import Clock as ClockMsg
from sensor_msgs.msg import CameraInfo, Image
from std_srvs.srv import Trigger

from irldc_core.domains.arena import ArenaWorld
from irldc_ros_base import topics
from irldc_ros_base.conversions import stamp, yaw_quaternion
from irldc_ros_base.diagnostics import Diagnostics
from irldc_ros_base.node_main import run_node
from irldc_ros_base.params import ParameterError, declare

from irldc_ros.epuck.inputs import InputError, check_twist
from .simulation import ArenaSim, CameraModel
from .webcam import Degradation, Webcam, condition


class SimNode(Node):
    prog = "sim"

    def __init__(self, **kwargs):
        super().__init__("sim", **kwargs)
        domain = declare(self, "domain_file", "arena_a", "arena domain YAML, or the name of one shipped with "
                         "irldc_core (arena_a, arena_b)", read_only=True)
        start = declare(self, "start", [-1, -1, -1], "[row, col, heading] to start in; -1s: sampled from "
                        "the domain's start distribution", read_only=True)
        seed = declare(self, "seed", 0, "random seed (start state, wheel slip)", lo=0, hi=2**31 - 1, read_only=True)
        physics_rate = declare(self, "physics_rate", 240.0, "physics steps per simulated second", lo=60.0,
                               hi=2000.0, read_only=True)
        self.tick = declare(self, "tick", 1.0 / 60.0, "simulated seconds per timer tick; odom, ground truth "
                            "and clock are published every tick", lo=0.001, hi=0.1, read_only=True)
        self.camera_period = 1.0 / declare(self, "camera_rate", 30.0, "camera frames per simulated second",
                                           lo=0.5, hi=60.0, read_only=True)
        camera = CameraModel(width=declare(self, "image_width", 640, "image width, px", lo=64, hi=1920, read_only=True),
                             height=declare(self, "image_height", 480, "image height, px", lo=48, hi=1080,
                                            read_only=True),
                             fov_deg=declare(self, "camera_fov", 46.0, "vertical field of view, degrees", lo=10.0,
                                             hi=120.0, read_only=True),
                             camera_height=declare(self, "camera_height", 1.0, "camera's distance from the "
                                                   "arena centre (above it when not tilted), m", lo=0.3, hi=5.0,
                                                   read_only=True),
                             tilt_deg=declare(self, "camera_tilt", 0.0, "the camera's optical axis this many "
                                              "degrees off the vertical (a webcam mounted askew)", lo=0.0, hi=45.0,
                                              read_only=True),
                             tilt_azimuth_deg=declare(self, "camera_tilt_azimuth", -90.0, "the direction (degrees "
                                                      "from the arena's x axis) the tilted camera is moved "
                                                      "towards", lo=-360.0, hi=360.0, read_only=True),
                             k1=declare(self, "lens_k1", 0.0, "the lens's radial distortion k1 (plumb-bob, in "
                                        "camera_info's D): < 0 barrel, > 0 pincushion", lo=-0.5, hi=0.5,
                                        read_only=True))
        degradation = _degradation(
            light=declare(self, "light", 1.0, "brightness gain of the camera image", lo=0.05, hi=5.0, read_only=True),
            cast=tuple(declare(self, "colour_cast", [1.0, 1.0, 1.0], "gains on the image's r, g, b (a colour "
                               "cast), each 0.05..5", read_only=True)),
            noise=declare(self, "noise", 0.0, "σ of the image's Gaussian noise, of 255", lo=0.0, hi=100.0,
                          read_only=True),
            blur=declare(self, "blur", 0.0, "length of a motion blur over the image, px (< 1: none)", lo=0.0,
                         hi=50.0, read_only=True),
            blur_angle=declare(self, "blur_angle", 0.0, "direction of the motion blur, degrees from the image's "
                               "u axis", lo=-360.0, hi=360.0, read_only=True),
            jpeg_quality=declare(self, "jpeg_quality", 0, "a JPEG round trip of each frame at this quality "
                                 "(1..100); 0: none", lo=0, hi=100, read_only=True))
        wheel_slip = declare(self, "wheel_slip", 0.05, "relative wheel-speed noise (σ) that odometry does not "
                             "see", lo=0.0, hi=0.5, read_only=True)
        slip_time = declare(self, "slip_time", 0.5, "correlation time of the wheel slip, s", lo=0.0, hi=10.0,
                            read_only=True)
        rtf = declare(self, "real_time_factor", 1.0, "simulated seconds per wall second; 0 = as fast as "
                      "possible", lo=0.0, hi=100.0)
        self.cmd_timeout = declare(self, "cmd_vel_timeout", 1.0, "stop the wheels when no cmd_vel came for "
                                   "this many simulated seconds (0 = never)", lo=0.0, hi=60.0)
        self.covered = declare(self, "camera_covered", False, "cover the lens: publish black frames (for "
                               "localisation-loss tests)")

        webcam = declare(self, "webcam", "", "a condition of the degradation suite (epuck_sim.webcam.SUITE, e.g. "
                         "'webcam'): its camera and image in place of the parameters above; empty: those",
                         read_only=True)
        if webcam:
            try:
                camera, degradation = condition(webcam, camera)
            except ValueError as exc:
                raise ParameterError(str(exc)) from None
        world = ArenaWorld(domain)
        pose = None if min(start) < 0 else world.state_pose(world.state(*start))
        self.sim = ArenaSim(world, pose=pose, physics_rate=physics_rate, camera=camera, wheel_slip=wheel_slip,
                            slip_time=slip_time, seed=seed)
        self.webcam = None if degradation.identity and camera.k1 == 0 else Webcam(camera, degradation, seed)
        self.world = world
        self.start_rng = np.random.default_rng(seed + 1)

        self.pub_odom = topics.publisher(self, topics.ODOM)
        self.pub_image = topics.publisher(self, topics.IMAGE)
        self.pub_info = topics.publisher(self, topics.CAMERA_INFO)
        self.pub_truth = topics.publisher(self, topics.GROUND_TRUTH)
        self.pub_clock = topics.publisher(self, topics.CLOCK)
        topics.subscription(self, topics.CMD_VEL, self.on_cmd_vel)
        self.add_on_set_parameters_callback(self.on_set_parameters)
        self.create_service(Trigger, topics.RESPAWN, self.on_respawn)

        steady = Clock(clock_type=ClockType.STEADY_TIME)
        self.diag = Diagnostics(self, hardware_id=f"epuck_sim/{world.name}", clock=steady)
        self.refuse = self.diag.reject      # counted; one warning a second per topic and reason
        self.timer = self.create_timer(self._period(rtf), self.on_tick, clock=steady)
        self.next_frame = 0.0
        self.last_cmd = None
        self.render_seconds = 0.0
        self.wall_start, self.sim_start = time.monotonic(), self.sim.time
        for key in ("frames", "cmd_vel received"):
            self.diag.set(key, 0)
        gt = self.sim.ground_truth()
        self.get_logger().info(
            f"e-puck in {world.name} ({world.rows}x{world.cols} cells of {world.cell_size:.3f} m) at "
            f"{world.describe(world.pose_to_state(*gt))}; camera {camera.width}x{camera.height} at "
            f"{1 / self.camera_period:g} Hz, real_time_factor {rtf:g}")

    def _period(self, rtf):
        return self.tick / rtf if rtf > 0 else 1e-4

    def on_set_parameters(self, parameters):
        for p in parameters:
            if p.name == "camera_covered":
                if not isinstance(p.value, bool):
                    return SetParametersResult(successful=False, reason="camera_covered: expected a bool")
                self.covered = p.value
                self.get_logger().info("camera covered" if p.value else "camera uncovered")
            elif p.name == "real_time_factor":
                if isinstance(p.value, bool) or not isinstance(p.value, (int, float)) or not 0 <= p.value <= 100:
                    return SetParametersResult(successful=False, reason="real_time_factor: expected 0..100")
                self.timer.timer_period_ns = int(self._period(float(p.value)) * 1e9)
                self.timer.reset()
            elif p.name == "cmd_vel_timeout":
                self.cmd_timeout = float(p.value)
        return SetParametersResult(successful=True)

    def on_respawn(self, request, response):
        state = self.world.sample_start(self.start_rng)
        pose = self.world.state_pose(state)
        self.sim.place(*pose)
        self.last_cmd = None
        self.diag.count("respawns")
        response.success = True
        response.message = json.dumps({"state": int(state), "time": self.sim.time, "pose": list(pose)})
        self.get_logger().info(f"respawned at {self.world.describe(state)}")
        return response

    def on_cmd_vel(self, msg):
        try:
            self.sim.command(*check_twist(msg, topics.CMD_VEL.name))
        except InputError as exc:        # the previous command holds, until cmd_vel_timeout
            self.refuse(topics.CMD_VEL.name, exc)
            return
        self.last_cmd = self.sim.time
        self.diag.count("cmd_vel received")

    def on_tick(self):
        sim = self.sim
        if self.cmd_timeout > 0 and self.last_cmd is not None and sim.time - self.last_cmd > self.cmd_timeout:
            sim.command(0.0, 0.0)
            self.last_cmd = None
        sim.step(self.tick)
        now = stamp(sim.time_ns)
        self.pub_clock.publish(ClockMsg(clock=now))
        self.publish_odometry(now)
        self.publish_truth(now)
        if sim.time + 1e-9 >= self.next_frame:
            self.next_frame += self.camera_period
            self.publish_camera(now)
        wall = time.monotonic() - self.wall_start
        self.diag.set("sim time", sim.time)
        self.diag.set("real time factor", (sim.time - self.sim_start) / wall if wall > 0 else 0.0)

    def publish_odometry(self, now):
        o = self.sim.odometry()
        msg = Odometry()
        msg.header.stamp, msg.header.frame_id, msg.child_frame_id = now, topics.ODOM_FRAME, topics.BASE_FRAME
        msg.pose.pose.position.x, msg.pose.pose.position.y = o.x, o.y
        msg.pose.pose.orientation = yaw_quaternion(o.yaw)
        msg.twist.twist.linear.x, msg.twist.twist.angular.z = o.v, o.w
        self.pub_odom.publish(msg)

    def publish_truth(self, now):
        g = self.sim.ground_truth()
        msg = PoseStamped()
        msg.header.stamp, msg.header.frame_id = now, topics.ARENA_FRAME
        msg.pose.position.x, msg.pose.position.y = g.x, g.y
        msg.pose.orientation = yaw_quaternion(g.yaw)
        self.pub_truth.publish(msg)

    def publish_camera(self, now):
        cam = self.sim.camera
        started = time.perf_counter()
        if self.covered:
            data = bytes(cam.width * cam.height * 3)
        else:
            rgb = self.sim.render()
            data = (rgb if self.webcam is None else self.webcam(rgb)).tobytes()
        self.render_seconds += time.perf_counter() - started
        img = Image(height=cam.height, width=cam.width, encoding="rgb8", is_bigendian=0, step=cam.width * 3)
        img.header.stamp, img.header.frame_id = now, topics.CAMERA_FRAME
        img.data = data
        self.pub_image.publish(img)
        K = cam.K
        info = CameraInfo(height=cam.height, width=cam.width, distortion_model="plumb_bob")
        info.header = img.header
        info.d = cam.D.tolist()
        info.k = K.ravel().tolist()
        info.r = [1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0]
        info.p = [K[0, 0], 0.0, K[0, 2], 0.0, 0.0, K[1, 1], K[1, 2], 0.0, 0.0, 0.0, 1.0, 0.0]
        self.pub_info.publish(info)
        self.diag.count("frames")
        self.diag.set("render ms (mean)", 1000.0 * self.render_seconds / self.diag.values["frames"])
        self.diag.set("camera covered", self.covered)


    def close(self):
        """Disconnect the simulation (:func:`irldc_ros_base.node_main.run_node` calls it at the end)."""
        self.sim.close()


def _degradation(**values):
    try:
        return Degradation(**values)
    except ValueError as exc:                 # colour_cast: a list the declaration cannot range-check
        raise ParameterError(str(exc)) from None


def main(args=None):
    return run_node(SimNode, args)


if __name__ == "__main__":
    sys.exit(main())
