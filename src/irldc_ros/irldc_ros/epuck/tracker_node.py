"""The ``tracker`` node: the e-puck's pose from the overhead camera (OpenCV only).

In: ``overhead_camera/image_raw`` (rgb8 or bgr8) and
``overhead_camera/camera_info``. Out: ``epuck/pose`` (PoseStamped, frame
``arena``, stamped with the image's time) and ``diagnostics``. The image
processing is :mod:`irldc_ros.epuck.tracking`; the calibration comes from the
image (the arena's black frame) and ``camera_info`` (the intrinsics), never
from the simulator, so the node works unchanged on a real camera over a real
arena with the same frame and markers.

Inputs are range-checked where they enter (:mod:`irldc_ros.epuck.inputs`): a
``camera_info`` whose ``K`` is not a plausible camera for its image size is
refused and the last good one stays in use; an image of another encoding, an
inconsistent size, or a size other than the ``camera_info``'s is refused. A
refusal is counted in diagnostics (``rejected <topic> <reason>``) with one
warning per period (:class:`irldc_ros_base.diagnostics.Refusals`).

When the robot is not found (a covered lens, the robot carried off, the frame
out of view), or the pose found lies off the arena by more than
:data:`~irldc_ros.epuck.inputs.POSE_MARGIN` (a bad calibration), nothing is
published, the miss is counted and diagnostics turn WARN with the reason.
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

from . import inputs, tracking
from .inputs import ArenaBounds
from .robot import MARKER_HEIGHT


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
        self.bounds = ArenaBounds(*self.arena_size)
        self.intrinsics = None             # the last good camera_info (a bad one is refused, this one kept)
        self.calibration = None
        self.since_calibration = 0
        self.window = []                   # found / not found over the last diagnostics period
        self.pub_pose = topics.publisher(self, topics.POSE)
        topics.subscription(self, topics.CAMERA_INFO, self.on_camera_info)
        topics.subscription(self, topics.IMAGE, self.on_image)
        self.diag = Diagnostics(self, hardware_id="overhead_camera")
        self.refuse = self.diag.reject      # counted; one warning a second per topic and reason
        self.create_timer(1.0, self.update_status)
        for key in ("frames", "poses published", "robot not found", "poses off the arena", "calibrations",
                    "calibration failures"):
            self.diag.set(key, 0)
        self.diag.status(DiagnosticStatus.WARN, "waiting for camera_info and images")
        self.processing = 0.0
        self.get_logger().info(f"tracking the e-puck in {spec.name} "
                               f"({self.arena_size[0]:.2f} x {self.arena_size[1]:.2f} m)")

    @property
    def K(self):
        """The intrinsics in use, ``(3, 3)``; None before the first good ``camera_info``."""
        return None if self.intrinsics is None else self.intrinsics.K

    def on_camera_info(self, msg):
        try:
            intrinsics = inputs.check_camera_info(msg, topics.CAMERA_INFO.name)
        except inputs.InputError as exc:
            self.refuse(topics.CAMERA_INFO.name, exc)
            return
        old = self.intrinsics
        if old is None or old[1:] != intrinsics[1:] or not np.array_equal(old.K, intrinsics.K):
            self.intrinsics, self.calibration = intrinsics, None

    def on_image(self, msg):
        try:
            rgb = inputs.check_image(msg, self.intrinsics, topics.IMAGE.name)
        except inputs.InputError as exc:
            self.refuse(topics.IMAGE.name, exc)
            return
        if self.intrinsics is None:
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
        miss = "markers not found"
        if pose is not None and not self.bounds.contains(pose.x, pose.y):
            # what the arena body would refuse: a calibration gone wrong, or the robot carried off
            self.diag.count("poses off the arena")
            pose, miss = None, f"a pose off the arena: ({pose.x:.3g}, {pose.y:.3g}) m"
        self.window.append(pose is not None)
        if pose is None:
            self.diag.count("robot not found")
            if self.calibration is not None:
                self.diag.set("last miss", miss)
        else:
            out = PoseStamped()
            out.header.stamp, out.header.frame_id = msg.header.stamp, topics.ARENA_FRAME
            out.pose.position.x, out.pose.position.y = pose.x, pose.y
            out.pose.orientation = yaw_quaternion(pose.yaw)
            self.pub_pose.publish(out)
            self.diag.count("poses published")
        self.processing += time.perf_counter() - started
        self.diag.set("processing ms (mean)", 1000.0 * self.processing / self.diag.values["frames"])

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
