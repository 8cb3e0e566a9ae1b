"""The ``tracker`` node: the e-puck's pose from the overhead camera (OpenCV only).

In: the camera's ``image_topic`` (``overhead_camera/image_raw``, sensor_msgs/Image in
rgb8, bgr8, rgba8, bgra8, mono8, yuv422 or yuv422_yuy2) or its ``/compressed``
(sensor_msgs/CompressedImage, JPEG or PNG: what ``usb_cam`` and image_transport
publish over a network) — ``transport: auto`` (the default) listens to both and
uses the first that speaks, ``raw`` or ``compressed`` only that one — and
``camera_info_topic`` (``overhead_camera/camera_info``: ``K`` and the plumb-bob
``D``). Out: ``epuck/pose`` (PoseStamped, frame ``arena``, stamped with the
image's time) and ``diagnostics``. The image processing is
:mod:`irldc_ros.epuck.tracking`; the calibration comes from the image (the
arena's black frame) and ``camera_info``, never from the simulator, so the node
works unchanged on a real webcam over a real arena with the same frame and
markers.

Calibration is kept as long as the frame stays where it put it: every frame checks
pixels either side of the frame's inner edge
(:meth:`~irldc_ros.epuck.tracking.Calibration.frame_holds`), and a frame that fails
(the camera bumped) is re-calibrated at once — its pose is not published from the
old calibration. Every ``recalibrate_every`` frames it re-calibrates anyway, and
says in one line when the corners moved by more than ``recalibrate_drift`` px. When
it cannot calibrate it says why in one line (again only when the reason changes),
keeps the last good calibration if the frame still holds it, and retries every
``retry_every`` frames.

Inputs are range-checked where they enter (:mod:`irldc_ros.epuck.inputs`): a
``camera_info`` whose ``K`` or ``D`` is not a plausible camera is refused and the
last good one stays in use; an image of another encoding or an inconsistent size,
a compressed image that is not a JPEG or PNG of a sane size, or a size other than
the ``camera_info``'s is refused. A refusal is counted in diagnostics
(``rejected <topic> <reason>``) with one warning per period.

When the robot is not found (a covered lens, a hand over it, the robot carried
off, markers of the wrong size or spacing), or the pose found lies off the arena
by more than :data:`~irldc_ros.epuck.inputs.POSE_MARGIN`, nothing is published,
the miss is counted and diagnostics turn WARN with the reason.
"""

from __future__ import annotations

import sys
import time

import numpy as np
from diagnostic_msgs.msg import DiagnosticStatus
from geometry_msgs.msg import PoseStamped
from rclpy.node import Node
from sensor_msgs.msg import CameraInfo, CompressedImage, Image

from irldc_core.domains import registry
from irldc_core.domains.spec import DomainError
from irldc_ros_base import topics
from irldc_ros_base.conversions import yaw_quaternion
from irldc_ros_base.diagnostics import Diagnostics
from irldc_ros_base.node_main import run_node
from irldc_ros_base.params import ParameterError, declare

from . import inputs, tracking
from .inputs import ArenaBounds
from .layout import arena_layout
from .robot import MARKER_HEIGHT

TRANSPORTS = ("auto", "raw", "compressed")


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
        self.drift_px = declare(self, "recalibrate_drift", 1.0, "corners moved by more than this (px) at a "
                                "re-calibration: say the camera moved", lo=0.0, hi=1000.0)
        self.retry_every = declare(self, "retry_every", 15, "frames between attempts while the image cannot be "
                                   "calibrated", lo=1, hi=100000)
        image_topic = declare(self, "image_topic", topics.IMAGE.name, "the camera's raw image topic; its "
                              "compressed one is this + /compressed", read_only=True)
        info_topic = declare(self, "camera_info_topic", topics.CAMERA_INFO.name, "the camera's camera_info topic",
                             read_only=True)
        transport = declare(self, "transport", "auto", "auto (the raw or the compressed topic, whichever speaks "
                            "first), raw or compressed", read_only=True)
        if transport not in TRANSPORTS:
            raise ParameterError(f"transport: {transport!r}: expected one of {', '.join(TRANSPORTS)}")
        spec = registry.load_domain(domain)
        if not registry.kind(spec).camera:          # the kinds an overhead camera watches (the arena)
            raise DomainError(spec.source, "kind", f"{spec.kind!r}: the tracker needs an arena")
        self.arena_size = (spec.cols * spec.cell_size, spec.rows * spec.cell_size)
        self.bounds = ArenaBounds(*self.arena_size)
        self.layout = arena_layout(spec)     # which way round the arena lies, read from its cells
        self.intrinsics = None             # the last good camera_info (a bad one is refused, this one kept)
        self.calibration = None
        self.since_calibration = 0
        self.retry_in = 0
        self.failure = None                # the reason the last calibration failed (said once)
        self.source = None                 # the image topic in use (auto: the first to speak)
        self.window = []                   # found / not found over the last diagnostics period
        self.pub_pose = topics.publisher(self, topics.POSE)
        qos = topics.IMAGE.qos
        self.info_topic = info_topic
        self.create_subscription(CameraInfo, info_topic, self.on_camera_info, topics.CAMERA_INFO.qos)
        self.topics = {}
        if transport in ("auto", "raw"):
            self.topics["raw"] = image_topic
            self.create_subscription(Image, image_topic, self.on_image, qos)
        if transport in ("auto", "compressed"):
            self.topics["compressed"] = image_topic + "/compressed"
            self.create_subscription(CompressedImage, self.topics["compressed"], self.on_compressed, qos)
        self.diag = Diagnostics(self, hardware_id="overhead_camera")
        self.refuse = self.diag.reject      # counted; one warning a second per topic and reason
        self.create_timer(1.0, self.update_status)
        for key in ("frames", "poses published", "robot not found", "poses off the arena", "calibrations",
                    "calibration failures", "camera moves"):
            self.diag.set(key, 0)
        self.diag.status(DiagnosticStatus.WARN, "waiting for camera_info and images")
        self.processing = 0.0
        self.get_logger().info(f"tracking the e-puck in {spec.name} ({self.arena_size[0]:.2f} x "
                               f"{self.arena_size[1]:.2f} m) on {' or '.join(self.topics.values())}")

    @property
    def K(self):
        """The intrinsics in use, ``(3, 3)``; None before the first good ``camera_info``."""
        return None if self.intrinsics is None else self.intrinsics.K

    def on_camera_info(self, msg):
        try:
            intrinsics = inputs.check_camera_info(msg, self.info_topic)
        except inputs.InputError as exc:
            self.refuse(self.info_topic, exc)
            return
        if not intrinsics.same(self.intrinsics):
            self.intrinsics, self.calibration, self.retry_in = intrinsics, None, 0

    def _take(self, kind):
        """Whether a frame from ``kind`` is the one to use (auto: the first kind heard)."""
        if self.source is None:
            self.source = kind
            self.get_logger().info(f"images from {self.topics[kind]}")
        if self.source != kind:
            self.diag.count(f"frames ignored on {self.topics[kind]}")
            return False
        return True

    def on_image(self, msg):
        if not self._take("raw"):
            return
        try:
            rgb = inputs.check_image(msg, self.intrinsics, self.topics["raw"])
        except inputs.InputError as exc:
            self.refuse(self.topics["raw"], exc)
            return
        if msg.encoding == "mono8" and "mono8" not in self.diag.values:
            self.diag.set("mono8", "no colour: the markers cannot be told from the floor")
            self.get_logger().warning(f"{self.topics['raw']} is mono8: the arena calibrates but the robot's "
                                      "coloured markers cannot be found; set the camera to a colour encoding")
        self.track(rgb, msg.header.stamp)

    def on_compressed(self, msg):
        if not self._take("compressed"):
            return
        try:
            rgb = inputs.check_compressed(msg, self.intrinsics, self.topics["compressed"])
        except inputs.InputError as exc:
            self.refuse(self.topics["compressed"], exc)
            return
        self.track(rgb, msg.header.stamp)

    def calibrate(self, rgb, why):
        """Try a calibration of ``rgb``; True when one is in use that fits this frame."""
        try:
            new = tracking.calibrate(rgb, self.K, self.arena_size, self.intrinsics.D, self.layout)
        except tracking.TrackingError as exc:
            self.diag.count("calibration failures")
            self.diag.set("last miss", f"no calibration: {exc}")
            if str(exc) != self.failure:
                self.failure = str(exc)
                self.get_logger().warning(f"cannot calibrate from the camera ({why}): {exc}; "
                                          f"retrying every {self.retry_every} frames")
            self.retry_in = self.retry_every
            if self.calibration is not None and not self.calibration.frame_holds(rgb):
                self.calibration = None           # the old one no longer fits: no pose rather than a wrong one
            return self.calibration is not None
        old, self.calibration = self.calibration, new
        self.since_calibration, self.failure = 0, None
        self.diag.count("calibrations")
        self.diag.set("camera height (m)", new.camera_height)
        moved = None if old is None else float(np.abs(new.corners - old.corners).max())
        if old is None:
            self.get_logger().info(f"calibrated: camera {new.camera_height:.3f} m above the arena")
        elif moved > self.drift_px:
            self.diag.count("camera moves")
            self.get_logger().info(f"the camera moved ({why}): the arena's corners shifted by {moved:.1f} px; "
                                   f"re-calibrated (camera {new.camera_height:.3f} m above the arena)")
        return True

    def track(self, rgb, stamp):
        if self.intrinsics is None:
            return
        started = time.perf_counter()
        self.diag.count("frames")
        self.since_calibration += 1
        cal = self.calibration
        if cal is None:
            ok = False
            if self.retry_in > 0:
                self.retry_in -= 1
            else:
                ok = self.calibrate(rgb, "first frames" if self.diag.values["calibrations"] == 0 else "retry")
        elif not cal.frame_holds(rgb):
            ok = self.calibrate(rgb, "the arena's frame is not where it was")
        elif self.since_calibration >= self.recalibrate_every:
            ok = self.calibrate(rgb, f"every {self.recalibrate_every} frames")
        else:
            ok = True
        pose = tracking.estimate_pose(rgb, self.calibration, self.marker_height) if ok else None
        miss = "markers not found (or not of the markers' size and spacing)"
        if pose is not None and not self.bounds.contains(pose.x, pose.y):
            # what the arena body would refuse: a calibration gone wrong, or the robot carried off
            self.diag.count("poses off the arena")
            pose, miss = None, f"a pose off the arena: ({pose.x:.3g}, {pose.y:.3g}) m"
        self.window.append(pose is not None)
        if pose is None:
            self.diag.count("robot not found")
            if ok:
                self.diag.set("last miss", miss)
        else:
            out = PoseStamped()
            out.header.stamp, out.header.frame_id = stamp, topics.ARENA_FRAME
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
