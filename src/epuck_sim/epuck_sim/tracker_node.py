"""The ``tracker`` node: the e-puck's pose from the overhead camera (OpenCV only).

In: ``overhead_camera/image_raw`` (rgb8 or bgr8) and
``overhead_camera/camera_info``. Out: ``epuck/pose`` (PoseStamped, frame
``arena``, stamped with the image's time) and ``diagnostics``. The image
processing is :mod:`epuck_sim.tracking`; the calibration comes from the
image (the arena's black frame) and ``camera_info`` (the intrinsics), never
from the simulator, so the node works unchanged on a real camera over a real
arena with the same frame and markers.

When the robot is not found (a covered lens, the robot carried off, the frame
out of view) nothing is published, the miss is counted and diagnostics turn
WARN with the reason.
"""

from __future__ import annotations

import sys
import time

import numpy as np
from diagnostic_msgs.msg import DiagnosticStatus
from geometry_msgs.msg import PoseStamped
from rclpy.node import Node

from irldc_core.domains.spec import DomainError, load_domain
from irldc_ros_base import topics
from irldc_ros_base.conversions import yaw_quaternion
from irldc_ros_base.diagnostics import Diagnostics
from irldc_ros_base.node_main import run_node
from irldc_ros_base.params import declare

from . import tracking
from .simulation import MARKER_HEIGHT


class TrackerNode(Node):
    prog = "tracker"

    def __init__(self, **kwargs):
        super().__init__("tracker", **kwargs)
        domain = declare(self, "domain_file", "arena_a", "arena domain YAML (for the arena's size in metres), "
                            "or the name of one shipped with irldc_core", read_only=True)
        self.marker_height = declare(self, "marker_height", MARKER_HEIGHT, "height of the top-plate markers "
                                        "above the floor, m", lo=0.0, hi=0.5)
        self.recalibrate_every = declare(self, "recalibrate_every", 300, "frames between re-calibrations "
                                            "from the arena frame (the camera may be bumped)", lo=1, hi=100000)
        spec = load_domain(domain)
        if spec.kind != "arena":
            raise DomainError(spec.source, "kind", f"{spec.kind!r}: the tracker needs an arena")
        self.arena_size = (spec.cols * spec.cell_size, spec.rows * spec.cell_size)
        self.K = None
        self.calibration = None
        self.since_calibration = 0
        self.window = []                   # found / not found over the last diagnostics period
        self.pub_pose = topics.publisher(self, topics.POSE)
        topics.subscription(self, topics.CAMERA_INFO, self.on_camera_info)
        topics.subscription(self, topics.IMAGE, self.on_image)
        self.diag = Diagnostics(self, hardware_id="overhead_camera")
        self.create_timer(1.0, self.update_status)
        for key in ("frames", "poses published", "robot not found", "calibrations", "calibration failures"):
            self.diag.set(key, 0)
        self.diag.status(DiagnosticStatus.WARN, "waiting for camera_info and images")
        self.processing = 0.0
        self.get_logger().info(f"tracking the e-puck in {spec.name} "
                               f"({self.arena_size[0]:.2f} x {self.arena_size[1]:.2f} m)")

    def on_camera_info(self, msg):
        K = np.array(msg.k, dtype=np.float64).reshape(3, 3)
        if not np.all(np.isfinite(K)) or K[0, 0] <= 0 or K[1, 1] <= 0 or K[2, 2] != 1.0:
            self.diag.reject(topics.CAMERA_INFO.name, f"{topics.CAMERA_INFO.name}: intrinsics K = {list(msg.k)} "
                             "are not a camera matrix", "bad_intrinsics")
            return
        if self.K is None or not np.array_equal(K, self.K):
            self.K, self.calibration = K, None

    def on_image(self, msg):
        rgb = self.decode(msg)
        if rgb is None or self.K is None:
            return
        started = time.perf_counter()
        self.diag.count("frames")
        self.since_calibration += 1
        if self.calibration is None or self.since_calibration >= self.recalibrate_every:
            try:
                self.calibration = tracking.calibrate(rgb, self.K, self.arena_size)
                self.since_calibration = 0
                self.diag.count("calibrations")
                self.diag.set("camera height (m)", self.calibration.camera_height)
            except tracking.TrackingError as exc:
                self.diag.count("calibration failures")
                self.diag.set("last miss", f"no calibration: {exc}")
        pose = None if self.calibration is None else tracking.estimate_pose(rgb, self.calibration, self.marker_height)
        self.window.append(pose is not None)
        if pose is None:
            self.diag.count("robot not found")
            if self.calibration is not None:
                self.diag.set("last miss", "markers not found")
        else:
            out = PoseStamped()
            out.header.stamp, out.header.frame_id = msg.header.stamp, topics.ARENA_FRAME
            out.pose.position.x, out.pose.position.y = pose.x, pose.y
            out.pose.orientation = yaw_quaternion(pose.yaw)
            self.pub_pose.publish(out)
            self.diag.count("poses published")
        self.processing += time.perf_counter() - started
        self.diag.set("processing ms (mean)", 1000.0 * self.processing / self.diag.values["frames"])

    def decode(self, msg):
        """The image as (h, w, 3) rgb uint8, or None (rejected and counted)."""
        if msg.encoding not in ("rgb8", "bgr8"):
            self.diag.reject(topics.IMAGE.name, f"{topics.IMAGE.name}: encoding {msg.encoding!r}: expected rgb8 "
                             "or bgr8", "bad_encoding")
            return None
        if msg.height == 0 or msg.width == 0 or msg.step < 3 * msg.width or len(msg.data) != msg.step * msg.height:
            self.diag.reject(topics.IMAGE.name, f"{topics.IMAGE.name}: {msg.width}x{msg.height}, step {msg.step}, "
                             f"{len(msg.data)} bytes: inconsistent", "bad_size")
            return None
        rows = np.frombuffer(msg.data, dtype=np.uint8).reshape(msg.height, msg.step)
        rgb = rows[:, :3 * msg.width].reshape(msg.height, msg.width, 3)
        return rgb[:, :, ::-1] if msg.encoding == "bgr8" else rgb

    def update_status(self):
        found, self.window = self.window, []
        if not found:
            self.diag.status(DiagnosticStatus.WARN, "no images" if self.K is not None else "no camera_info")
        elif not any(found):
            self.diag.status(DiagnosticStatus.WARN, f"robot not found in the last {len(found)} frames "
                             f"({self.diag.values.get('last miss', '')})")
        elif not all(found):
            self.diag.status(DiagnosticStatus.OK, f"robot found in {sum(found)} of {len(found)} frames")
        else:
            self.diag.status(DiagnosticStatus.OK, f"tracking ({len(found)} frames)")


def main(args=None):
    return run_node(TrackerNode, args)


if __name__ == "__main__":
    sys.exit(main())
