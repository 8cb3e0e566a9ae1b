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
- ``overhead_camera/image_raw`` (:func:`check_image`): ``rgb8`` or ``bgr8``;
  1..4096 px a side; ``3·width ≤ step ≤ 6·width`` (row padding up to the
  row's own size); exactly ``step·height`` bytes; and the size of the
  ``camera_info`` in use, whose ``K`` is meant for it.
"""

from __future__ import annotations

import math
import numbers
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np

from irldc_core.limits import shown

from .robot import TOP_SPEED, TOP_TURN

POSE_MARGIN = 0.10               # m beyond the arena's edge that a pose may lie
QUATERNION_TOLERANCE = 1e-3      # | |q| - 1 |
ODOM_RANGE = 1000.0              # m from odometry's origin
MAX_IMAGE_SIDE = 4096            # px
FIELD_OF_VIEW = (1.0, 170.0)     # degrees across a side of the image
PIXEL_ASPECT = (0.5, 2.0)        # fx / fy
ENCODINGS = ("rgb8", "bgr8")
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
    return Intrinsics(K, width, height)


def check_image(msg, intrinsics: Intrinsics | None = None, topic="overhead_camera/image_raw"):
    """A sensor_msgs/Image as ``(height, width, 3)`` uint8 RGB (a view of its data), by the bounds above.

    With ``intrinsics``, the image must have their size (their ``K`` is for that size).
    """
    if msg.encoding not in ENCODINGS:
        raise InputError("bad_encoding", f"{topic}: encoding {shown(msg.encoding)}: expected {' or '.join(ENCODINGS)}")
    width, height = _side(topic, "width", msg.width), _side(topic, "height", msg.height)
    if not 3 * width <= msg.step <= 6 * width or len(msg.data) != msg.step * height:
        raise InputError("bad_size", f"{topic}: {width}x{height}, step {msg.step}, {len(msg.data)} bytes: expected "
                         f"a step of {3 * width}..{6 * width} and step x height bytes")
    if intrinsics is not None and (width, height) != (intrinsics.width, intrinsics.height):
        raise InputError("size_mismatch", f"{topic}: {width}x{height}, but camera_info is for "
                         f"{intrinsics.width}x{intrinsics.height}")
    rows = np.frombuffer(msg.data, dtype=np.uint8).reshape(height, msg.step)
    rgb = rows[:, :3 * width].reshape(height, width, 3)
    return rgb[:, :, ::-1] if msg.encoding == "bgr8" else rgb
