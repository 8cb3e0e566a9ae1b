"""Range checks of the robot's physical inputs, in one place: velocities, poses, camera intrinsics, images.

Plain Python over message objects (no rclpy): each ``check_*`` takes what
arrived on a topic and returns the values the node uses, or raises
:class:`InputError`, whose ``reason`` is the diagnostics key and whose text
names the topic, the field and the bound. The node that receives the input
calls its check first and, on an error, refuses the message
(:class:`irldc_ros_base.diagnostics.Refusals`: counted at once, one warning per
period) and keeps running.

The bounds:

- ``cmd_vel`` (:func:`check_twist`, and :meth:`ArenaSim.command
  <epuck_sim.simulation.ArenaSim.command>` through :func:`check_velocity`):
  all six components finite; ``|linear.x| ≤ 0.13 m/s`` (the e-puck's top
  speed, :data:`~irldc_ros.epuck.robot.TOP_SPEED`) and ``|angular.z| ≤ 4.9 rad/s``
  (:data:`~irldc_ros.epuck.robot.TOP_TURN`: both wheels at top speed, opposite ways).
  Within both, a pair that asks one wheel for more than its top speed is
  scaled down with the curvature kept, as the e-puck's firmware does
  (:func:`epuck_sim.simulation.wheel_speeds`); the other four components are
  ignored (a differential drive cannot follow them).
- ``epuck/pose`` (:func:`check_arena_pose`): frame ``arena``; a stamp of
  whole seconds ≥ 0 and nanoseconds < 10⁹; position finite, ``x`` and ``y``
  within the arena plus :data:`POSE_MARGIN` (0.10 m) on every side — the
  black frame (0.03 m) and the body's radius (0.035 m), with room for the
  tracker's error — and ``|z| ≤ 0.10 m``; orientation a unit quaternion,
  ``| ‖q‖ − 1 | ≤ 10⁻³`` (:data:`QUATERNION_TOLERANCE`).
- ``odom`` (:func:`check_odometry`): the same stamp and quaternion rules; the
  position finite and within :data:`ODOM_RANGE` (1000 m) of odometry's
  origin; the twist finite. Not the arena's bounds: odometry's origin is where
  the driver started, and a real driver keeps counting when a person carries
  the robot back to a start, so over a session it wanders far off the arena;
  1000 m is two hours at top speed. Only differences of odometry are used
  (:class:`~irldc_ros.epuck.primitives.PoseFuser`).
- ``overhead_camera/camera_info`` (:func:`check_camera_info`): width and
  height 1..4096 px (:data:`MAX_IMAGE_SIDE`); ``K`` finite, of the form
  ``[[fx, s, cx], [0, fy, cy], [0, 0, 1]]`` with ``|s| ≤ fx``; ``fx`` and
  ``fy`` give a field of view between 1° and 170° across the width and the
  height (``0.044 ≤ fx/width, fy/height ≤ 57``, :data:`FIELD_OF_VIEW`) and
  square-ish pixels (``0.5 ≤ fx/fy ≤ 2``); the principal point on the image.
  A refused ``camera_info`` leaves the last good one in use.
  Its distortion: ``plumb_bob`` (5 coefficients) or ``rational_polynomial``
  (8), each finite and within ±:data:`MAX_DISTORTION`; an empty or all-zero
  ``D`` is none; another model (``equidistant``: a fisheye) is refused.
- ``overhead_camera/image_raw`` (:func:`check_image`): ``rgb8``, ``bgr8``,
  ``rgba8``, ``bgra8``, ``mono8``, ``yuv422`` (UYVY) or ``yuv422_yuy2``
  (YUYV, an even width); 1..4096 px a side; ``b·width ≤ step ≤ 2·b·width``
  for ``b`` bytes a pixel (row padding up to the row's own size); exactly
  ``step·height`` bytes; and the size of the ``camera_info`` in use, whose
  ``K`` is meant for it.
- ``overhead_camera/image_raw/compressed`` (:func:`check_compressed`): a
  ``format`` naming JPEG or PNG (image_transport's ``"rgb8; jpeg compressed
  bgr8"``, or just ``"jpeg"``); 1 byte..:data:`MAX_COMPRESSED_BYTES`; the size
  its header gives read *before* decoding (1..4096 px a side: no decompression
  bomb is decoded), then decoded by OpenCV (a file it cannot decode is refused)
  and held to the ``camera_info``'s size as a raw image is.
"""

from __future__ import annotations

import math
import numbers
from dataclasses import dataclass
from typing import NamedTuple

import cv2
import numpy as np

from irldc_core.limits import shown

from .robot import TOP_SPEED, TOP_TURN

POSE_MARGIN = 0.10               # m beyond the arena's edge that a pose may lie
QUATERNION_TOLERANCE = 1e-3      # | |q| - 1 |
ODOM_RANGE = 1000.0              # m from odometry's origin
MAX_IMAGE_SIDE = 4096            # px
FIELD_OF_VIEW = (1.0, 170.0)     # degrees across a side of the image
PIXEL_ASPECT = (0.5, 2.0)        # fx / fy
ENCODINGS = {"rgb8": 3, "bgr8": 3, "rgba8": 4, "bgra8": 4, "mono8": 1, "yuv422": 2, "yuv422_yuy2": 2}  # bytes/px
DISTORTION_MODELS = {"plumb_bob": 5, "rational_polynomial": 8}
MAX_DISTORTION = 100.0           # |D[i]|
MAX_COMPRESSED_BYTES = 32 * 2**20
ARENA_FRAME = "arena"            # irldc_ros_base.topics.ARENA_FRAME (not imported: this module has no ROS)


class InputError(ValueError):
    """A physical input out of range; ``reason`` is its diagnostics key."""

    def __init__(self, reason, text):
        self.reason = reason
        super().__init__(text)


class Velocity(NamedTuple):
    v: float          # m/s forward
    w: float          # rad/s counter-clockwise


class StampedPose(NamedTuple):
    t: float          # s, the stamp
    x: float          # m
    y: float          # m
    yaw: float        # rad


class Intrinsics(NamedTuple):
    K: np.ndarray     # (3, 3)
    width: int        # px
    height: int       # px
    D: np.ndarray | None = None     # plumb-bob (5) or rational (8) distortion; None: none

    def same(self, other):
        """The same camera: size, ``K`` and ``D``."""
        def d(x):
            return np.zeros(0) if x.D is None else x.D
        return (other is not None and (self.width, self.height) == (other.width, other.height)
                and np.array_equal(self.K, other.K) and np.array_equal(d(self), d(other)))


@dataclass(frozen=True)
class ArenaBounds:
    """Where a pose in frame ``arena`` may lie: ``[-margin, width + margin] × [-margin, height + margin]``."""
    width: float
    height: float
    margin: float = POSE_MARGIN

    @classmethod
    def of(cls, world, margin=POSE_MARGIN):
        """The bounds of an :class:`~irldc_core.domains.arena.ArenaWorld`."""
        return cls(world.width, world.height, margin)

    def contains(self, x, y):
        m = self.margin
        return -m <= x <= self.width + m and -m <= y <= self.height + m

    def check(self, topic, x, y):
        if not self.contains(x, y):
            m = self.margin
            raise InputError("off_arena", f"{topic}: position ({shown(x)}, {shown(y)}) m is more than {m:g} m "
                             f"off the {self.width:g} x {self.height:g} m arena")


def finite(topic, field, value) -> float:
    """``value`` as a float; :class:`InputError` if it is not a finite real number."""
    if isinstance(value, bool) or not isinstance(value, numbers.Real):
        raise InputError("not_a_number", f"{topic}: {field} = {shown(value)} is not a number")
    try:
        x = float(value)
    except OverflowError:                   # an integer beyond any float
        x = math.inf
    if not math.isfinite(x):
        raise InputError("not_finite", f"{topic}: {field} = {shown(value)} is not finite")
    return x


def _vector(topic, field, v, names=("x", "y", "z")):
    return tuple(finite(topic, f"{field}.{n}", getattr(v, n)) for n in names)


# ---------------------------------------------------------------- velocities
def check_velocity(v, w, topic="cmd_vel") -> Velocity:
    """A body twist the e-puck can follow: finite, ``|v| ≤ TOP_SPEED``, ``|w| ≤ TOP_TURN``."""
    v, w = finite(topic, "linear.x", v), finite(topic, "angular.z", w)
    if abs(v) > TOP_SPEED:
        raise InputError("too_fast", f"{topic}: linear.x = {shown(v)} m/s is beyond the e-puck's top speed "
                         f"of ±{TOP_SPEED:g} m/s")
    if abs(w) > TOP_TURN:
        raise InputError("too_fast", f"{topic}: angular.z = {shown(w)} rad/s is beyond the e-puck's top turn "
                         f"rate of ±{TOP_TURN:.3g} rad/s")
    return Velocity(v, w)


def check_twist(msg, topic="cmd_vel") -> Velocity:
    """A geometry_msgs/Twist: every component finite, ``(linear.x, angular.z)`` by :func:`check_velocity`."""
    _vector(topic, "linear", msg.linear)
    _vector(topic, "angular", msg.angular)
    return check_velocity(msg.linear.x, msg.angular.z, topic)


# ---------------------------------------------------------------- poses
def check_stamp(topic, stamp) -> float:
    """A builtin_interfaces/Time as seconds; whole seconds ≥ 0, nanoseconds < 10⁹."""
    if not (0 <= stamp.sec and 0 <= stamp.nanosec < 1_000_000_000):
        raise InputError("bad_stamp", f"{topic}: stamp {stamp.sec} s {stamp.nanosec} ns: expected sec ≥ 0 and "
                         "nanosec < 10⁹")
    return stamp.sec + stamp.nanosec * 1e-9


def check_orientation(topic, q, field="orientation") -> float:
    """The heading (rad about z) of a unit quaternion: ``| ‖q‖ − 1 | ≤ QUATERNION_TOLERANCE``."""
    x, y, z, w = _vector(topic, field, q, ("x", "y", "z", "w"))
    norm = math.sqrt(x * x + y * y + z * z + w * w)
    if abs(norm - 1.0) > QUATERNION_TOLERANCE:
        raise InputError("not_unit_quaternion", f"{topic}: {field} has norm {norm:.6g}: a unit quaternion "
                         f"(within {QUATERNION_TOLERANCE:g}) expected")
    # irldc_ros_base.conversions.quaternion_yaw (not imported: this module has no ROS)
    return math.atan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))


def check_arena_pose(msg, bounds: ArenaBounds, topic="epuck/pose") -> StampedPose:
    """A geometry_msgs/PoseStamped in frame ``arena``, on the arena within ``bounds``, as ``(t, x, y, yaw)``."""
    if msg.header.frame_id != ARENA_FRAME:
        raise InputError("wrong_frame", f"{topic}: frame {shown(msg.header.frame_id)}: {ARENA_FRAME!r} expected")
    t = check_stamp(topic, msg.header.stamp)
    x, y, z = _vector(topic, "position", msg.pose.position)
    yaw = check_orientation(topic, msg.pose.orientation)
    bounds.check(topic, x, y)
    if abs(z) > bounds.margin:
        raise InputError("off_arena", f"{topic}: position.z = {shown(z)} m is more than {bounds.margin:g} m off "
                         "the floor")
    return StampedPose(t, x, y, yaw)


def check_odometry(msg, topic="odom") -> StampedPose:
    """A nav_msgs/Odometry as ``(t, x, y, yaw)`` in frame ``odom``: within ODOM_RANGE, unit quaternion, finite twist."""
    t = check_stamp(topic, msg.header.stamp)
    x, y, z = _vector(topic, "pose.position", msg.pose.pose.position)
    yaw = check_orientation(topic, msg.pose.pose.orientation, "pose.orientation")
    _vector(topic, "twist.linear", msg.twist.twist.linear)
    _vector(topic, "twist.angular", msg.twist.twist.angular)
    if max(abs(x), abs(y), abs(z)) > ODOM_RANGE:
        raise InputError("out_of_range", f"{topic}: position ({shown(x)}, {shown(y)}, {shown(z)}) m is more than "
                         f"{ODOM_RANGE:g} m from odometry's origin")
    return StampedPose(t, x, y, yaw)


# ---------------------------------------------------------------- the camera
def _side(topic, field, value):
    if not 1 <= value <= MAX_IMAGE_SIDE:
        raise InputError("bad_size", f"{topic}: {field} = {shown(value)} px: expected 1..{MAX_IMAGE_SIDE}")
    return int(value)


def focal_range(side):
    """``(lo, hi)`` focal lengths (px) that give a field of view in FIELD_OF_VIEW across ``side`` px."""
    narrow, wide = (math.radians(a) / 2.0 for a in FIELD_OF_VIEW)
    return side / (2.0 * math.tan(wide)), side / (2.0 * math.tan(narrow))


def check_camera_info(msg, topic="overhead_camera/camera_info") -> Intrinsics:
    """A sensor_msgs/CameraInfo's size and ``K``: a pinhole camera a tracker can use (bounds above)."""
    width, height = _side(topic, "width", msg.width), _side(topic, "height", msg.height)
    values = [finite(topic, f"k[{i}]", v) for i, v in enumerate(msg.k)]
    if len(values) != 9:
        raise InputError("not_a_camera_matrix", f"{topic}: k has {len(values)} entries, 9 expected")
    K = np.array(values).reshape(3, 3)
    (fx, s, cx), (zero_a, fy, cy), bottom = K
    if zero_a != 0.0 or list(bottom) != [0.0, 0.0, 1.0] or not abs(s) <= abs(fx):
        raise InputError("not_a_camera_matrix", f"{topic}: K = {[shown(v, 12) for v in values]} is not of the form "
                         "[fx, s, cx, 0, fy, cy, 0, 0, 1] with |s| ≤ fx")
    for name, f, side in (("fx", fx, width), ("fy", fy, height)):
        lo, hi = focal_range(side)
        if not lo <= f <= hi:
            raise InputError("focal_out_of_range", f"{topic}: {name} = {shown(f)} px for {side} px: expected "
                             f"{lo:.4g}..{hi:.4g} (a field of view of {FIELD_OF_VIEW[0]:g}°..{FIELD_OF_VIEW[1]:g}°)")
    if not PIXEL_ASPECT[0] <= fx / fy <= PIXEL_ASPECT[1]:
        raise InputError("focal_out_of_range", f"{topic}: fx / fy = {fx / fy:.4g}: expected "
                         f"{PIXEL_ASPECT[0]:g}..{PIXEL_ASPECT[1]:g}")
    if not (0.0 <= cx <= width and 0.0 <= cy <= height):
        raise InputError("principal_point_off_image", f"{topic}: principal point ({shown(cx)}, {shown(cy)}) px is "
                         f"off the {width}x{height} image")
    return Intrinsics(K, width, height, _distortion(msg, topic))


def _distortion(msg, topic):
    values = [finite(topic, f"d[{i}]", v) for i, v in enumerate(msg.d)]
    if not any(values):
        return None
    model = msg.distortion_model
    if model not in DISTORTION_MODELS:
        raise InputError("unsupported_distortion", f"{topic}: distortion_model {shown(model)}: expected "
                         f"{' or '.join(DISTORTION_MODELS)} (a fisheye lens: calibrate it as plumb_bob)")
    if len(values) != DISTORTION_MODELS[model]:
        raise InputError("unsupported_distortion", f"{topic}: {model} with {len(values)} coefficients, "
                         f"{DISTORTION_MODELS[model]} expected")
    if max(abs(v) for v in values) > MAX_DISTORTION:
        raise InputError("unsupported_distortion", f"{topic}: a distortion coefficient beyond ±{MAX_DISTORTION:g}")
    return np.array(values)


def check_image(msg, intrinsics: Intrinsics | None = None, topic="overhead_camera/image_raw"):
    """A sensor_msgs/Image as ``(height, width, 3)`` uint8 RGB, by the bounds above (rgb8: a view of its data).

    With ``intrinsics``, the image must have their size (their ``K`` is for that size).
    """
    if msg.encoding not in ENCODINGS:
        raise InputError("bad_encoding", f"{topic}: encoding {shown(msg.encoding)}: expected one of "
                         f"{', '.join(ENCODINGS)}")
    b = ENCODINGS[msg.encoding]
    width, height = _side(topic, "width", msg.width), _side(topic, "height", msg.height)
    if not b * width <= msg.step <= 2 * b * width or len(msg.data) != msg.step * height:
        raise InputError("bad_size", f"{topic}: {width}x{height}, step {msg.step}, {len(msg.data)} bytes: expected "
                         f"a step of {b * width}..{2 * b * width} and step x height bytes")
    if b == 2 and width % 2:
        raise InputError("bad_size", f"{topic}: {msg.encoding} of an odd width {width}: pixels come in pairs")
    _same_size(topic, width, height, intrinsics)
    rows = np.frombuffer(msg.data, dtype=np.uint8).reshape(height, msg.step)
    pixels = rows[:, :b * width].reshape(height, width, b)
    if msg.encoding == "rgb8":
        return pixels
    code = {"bgr8": cv2.COLOR_BGR2RGB, "rgba8": cv2.COLOR_RGBA2RGB, "bgra8": cv2.COLOR_BGRA2RGB,
            "mono8": cv2.COLOR_GRAY2RGB, "yuv422": cv2.COLOR_YUV2RGB_UYVY,
            "yuv422_yuy2": cv2.COLOR_YUV2RGB_YUY2}[msg.encoding]
    return cv2.cvtColor(np.ascontiguousarray(pixels), code)


def _same_size(topic, width, height, intrinsics):
    if intrinsics is not None and (width, height) != (intrinsics.width, intrinsics.height):
        raise InputError("size_mismatch", f"{topic}: {width}x{height}, but camera_info is for "
                         f"{intrinsics.width}x{intrinsics.height}")


def compressed_size(data):
    """``(kind, width, height)`` from a PNG's or JPEG's header, without decoding it; None if neither."""
    if data[:8] == b"\x89PNG\r\n\x1a\n" and len(data) >= 24 and data[12:16] == b"IHDR":
        return "png", int.from_bytes(data[16:20], "big"), int.from_bytes(data[20:24], "big")
    if data[:2] != b"\xff\xd8":
        return None
    i = 2
    while i + 9 < len(data):                      # JPEG markers up to the first start of frame
        if data[i] != 0xFF:
            return None
        marker = data[i + 1]
        if marker in (0xD8, 0x01) or 0xD0 <= marker <= 0xD7 or marker == 0xFF:
            i += 1 if marker == 0xFF else 2
            continue
        if 0xC0 <= marker <= 0xCF and marker not in (0xC4, 0xC8, 0xCC):
            return "jpeg", int.from_bytes(data[i + 7:i + 9], "big"), int.from_bytes(data[i + 5:i + 7], "big")
        i += 2 + int.from_bytes(data[i + 2:i + 4], "big")
    return None


def check_compressed(msg, intrinsics: Intrinsics | None = None, topic="overhead_camera/image_raw/compressed"):
    """A sensor_msgs/CompressedImage (JPEG or PNG) as ``(height, width, 3)`` uint8 RGB, by the bounds above."""
    fmt = str(msg.format).lower()
    if not any(k in fmt for k in ("jpeg", "jpg", "png")):
        raise InputError("bad_format", f"{topic}: format {shown(msg.format)}: expected JPEG or PNG")
    data = bytes(msg.data)
    if not 1 <= len(data) <= MAX_COMPRESSED_BYTES:
        raise InputError("bad_size", f"{topic}: {len(data)} bytes: expected 1..{MAX_COMPRESSED_BYTES}")
    header = compressed_size(data)
    if header is None:
        raise InputError("undecodable", f"{topic}: the data is neither a PNG nor a JPEG file")
    _, width, height = header
    _side(topic, "width", width), _side(topic, "height", height)
    _same_size(topic, width, height, intrinsics)
    bgr = cv2.imdecode(np.frombuffer(data, np.uint8), cv2.IMREAD_COLOR)
    if bgr is None or bgr.shape[:2] != (height, width):
        raise InputError("undecodable", f"{topic}: OpenCV cannot decode this {header[0]} ({width}x{height})")
    return cv2.cvtColor(bgr, cv2.COLOR_BGR2RGB)
