"""Message fields from numbers and back: stamps from integer nanoseconds, planar orientations."""

from __future__ import annotations

import math
import operator

from builtin_interfaces.msg import Time
from geometry_msgs.msg import Quaternion

NS_PER_S = 1_000_000_000


def stamp(t_ns):
    """A ``builtin_interfaces/Time`` from integer nanoseconds (whole seconds carry into ``sec``).

    The one way a stamp is made here: from a float, rounding the fraction on its own
    can give ``nanosec = 10⁹`` (wrapped to 0 without the carry, the stamp jumps back a second).
    """
    sec, nanosec = divmod(operator.index(t_ns), NS_PER_S)      # a float is a TypeError, not a rounding
    return Time(sec=sec, nanosec=nanosec)


def yaw_quaternion(yaw):
    """The orientation of a heading ``yaw`` (radians about z) in the plane."""
    return Quaternion(x=0.0, y=0.0, z=math.sin(yaw / 2.0), w=math.cos(yaw / 2.0))


def quaternion_yaw(q):
    """The heading (radians about z) of an orientation."""
    return math.atan2(2.0 * (q.w * q.z + q.x * q.y), 1.0 - 2.0 * (q.y * q.y + q.z * q.z))
