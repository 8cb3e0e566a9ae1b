"""The teaching page's camera view (``teach_web``, arena domains): the overhead camera as JPEG with the
tracked pose drawn.

It reads ``overhead_camera/image_raw`` (any encoding :func:`irldc_ros.epuck.inputs.check_image` takes) or
``overhead_camera/image_raw/compressed`` (JPEG, PNG), whichever speaks first, and ``camera_info`` (``K``
and ``D``); the frames are decoded only while a page is open, at most ``camera_fps`` a second. The arena
is calibrated from the frame as the tracker does (:func:`irldc_ros.epuck.tracking.calibrate`, the
domain's layout telling which way round it lies) and again when the frame check fails (the camera moved);
the pose drawn is the tracker's ``epuck/pose``.
"""

from __future__ import annotations

import time

from irldc_ros_base import topics
from irldc_ros_base.conversions import quaternion_yaw

IMAGE_TOPIC = topics.IMAGE.name


class CameraFeed:
    """Arena: the overhead camera as JPEG with the tracked pose drawn, at most ``camera_fps`` a second."""

    RECALIBRATE = 30           # frames to wait before trying again when the arena frame is not found
    COMPRESSED = IMAGE_TOPIC + "/compressed"       # image_transport's name for the JPEG/PNG stream

    def __init__(self, node):
        self.node = node
        self.intrinsics = None
        self.calibration = None
        self.retry_in = 0
        self.pose = None
        # A token bucket of two frames: frames that arrive unevenly (a loaded sim) still go out at
        # min(source rate, camera_fps); a plain "period since the last one" would drop every late one.
        self.credit, self.last_image = 0.0, time.monotonic()
        self.source = None         # the raw or the compressed image, whichever speaks first (as the tracker)
        topics.subscription(node, topics.IMAGE, self.on_image)
        from sensor_msgs.msg import CompressedImage
        node.create_subscription(CompressedImage, self.COMPRESSED, self.on_compressed, topics.IMAGE.qos)
        topics.subscription(node, topics.CAMERA_INFO, self.on_camera_info)
        topics.subscription(node, topics.POSE, self.on_pose)

    def on_camera_info(self, msg):
        from .epuck import inputs
        try:
            intrinsics = inputs.check_camera_info(msg, topics.CAMERA_INFO.name)
        except inputs.InputError as exc:
            self.node.diag.reject(topics.CAMERA_INFO.name, exc)
            return
        if not intrinsics.same(self.intrinsics):
            self.intrinsics, self.calibration = intrinsics, None

    def on_pose(self, msg):
        p = msg.pose
        self.pose = (p.position.x, p.position.y, quaternion_yaw(p.orientation))
        self.node.web.send("pose", {"x": p.position.x, "y": p.position.y, "yaw": self.pose[2]})

    def on_image(self, msg):
        from .epuck import inputs
        self.frame(msg, IMAGE_TOPIC, inputs.check_image)

    def on_compressed(self, msg):
        from .epuck import inputs
        self.frame(msg, self.COMPRESSED, inputs.check_compressed)

    def frame(self, msg, topic, check):
        import cv2

        from .epuck import inputs, tracking
        from .epuck.layout import arena_layout
        from .epuck.robot import MARKER_HEIGHT
        if self.source not in (None, topic):
            return
        self.source = topic
        now = time.monotonic()
        self.credit = min(2.0, self.credit + (now - self.last_image) * self.node.camera_fps)
        self.last_image = now
        if self.node.web.n_clients == 0 or self.credit < 1.0:
            return                 # before decoding: a frame nobody sees costs nothing
        try:
            rgb = check(msg, self.intrinsics, topic)
        except inputs.InputError as exc:
            self.node.diag.reject(topic, exc)
            return
        self.credit -= 1.0
        if self.calibration is not None and not self.calibration.frame_holds(rgb):
            self.calibration, self.retry_in = None, 0           # the camera moved: calibrate again
        if self.calibration is None and self.intrinsics is not None:
            if self.retry_in > 0:
                self.retry_in -= 1
            else:
                world = self.node.world
                try:
                    self.calibration = tracking.calibrate(rgb, self.intrinsics.K, (world.width, world.height),
                                                          self.intrinsics.D, arena_layout(world.spec))
                except tracking.TrackingError as exc:
                    self.node.get_logger().warning(f"camera frame not calibrated (pose not drawn): {exc}")
                    self.retry_in = self.RECALIBRATE
        if self.calibration is not None:
            rgb = tracking.draw_pose(rgb, self.calibration, self.pose, MARKER_HEIGHT)
        ok, jpeg = cv2.imencode(".jpg", cv2.cvtColor(rgb, cv2.COLOR_RGB2BGR),
                                [cv2.IMWRITE_JPEG_QUALITY, self.node.jpeg_quality])
        if ok:
            self.node.web.send_frame(jpeg.tobytes())
            self.node.diag.count("camera frames sent")
