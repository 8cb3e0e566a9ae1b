"""ROS plumbing shared by the sim, tracker and arena body: topics and QoS, parameters, diagnostics.

Topic names and QoS follow ARCHITECTURE.md ("Topics"); names are relative,
so ``-r __ns:=/robot1`` moves a whole robot.
"""

from __future__ import annotations

import math
import operator
import signal
import sys
from collections import OrderedDict

from builtin_interfaces.msg import Time
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from geometry_msgs.msg import Quaternion
from rcl_interfaces.msg import FloatingPointRange, IntegerRange, ParameterDescriptor
import rclpy
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
from rclpy.qos import (DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy,
                       qos_profile_sensor_data)
from rclpy.signals import SignalHandlerOptions

SENSOR = qos_profile_sensor_data
RELIABLE_10 = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=10, reliability=ReliabilityPolicy.RELIABLE,
                         durability=DurabilityPolicy.VOLATILE)

CMD_VEL = "cmd_vel"                               # geometry_msgs/Twist, RELIABLE_10
ODOM = "odom"                                     # nav_msgs/Odometry, SENSOR
IMAGE = "overhead_camera/image_raw"               # sensor_msgs/Image rgb8, SENSOR
CAMERA_INFO = "overhead_camera/camera_info"       # sensor_msgs/CameraInfo, SENSOR
POSE = "epuck/pose"                               # geometry_msgs/PoseStamped frame arena, SENSOR
GROUND_TRUTH = "sim/ground_truth"                 # geometry_msgs/PoseStamped frame arena, SENSOR
CLOCK = "clock"                                   # rosgraph_msgs/Clock, default QoS
DIAGNOSTICS = "diagnostics"                       # diagnostic_msgs/DiagnosticArray, default QoS

ARENA_FRAME = "arena"
ODOM_FRAME = "odom"
BASE_FRAME = "base_link"
CAMERA_FRAME = "overhead_camera"


class ParameterError(ValueError):
    pass


def declare(node, name, default, description, *, lo=None, hi=None, read_only=False):
    """Declare a parameter with its description and range; return its value (range checked)."""
    desc = ParameterDescriptor(description=description, read_only=read_only)
    if lo is not None:
        if isinstance(default, int) and not isinstance(default, bool):
            desc.integer_range = [IntegerRange(from_value=int(lo), to_value=int(hi), step=1)]
        else:
            desc.floating_point_range = [FloatingPointRange(from_value=float(lo), to_value=float(hi), step=0.0)]
    value = node.declare_parameter(name, default, desc).value
    if lo is not None and not lo <= value <= hi:
        raise ParameterError(f"parameter {name}: {value!r} is outside {lo}..{hi}")
    return value


NS_PER_S = 1_000_000_000


def stamp(t_ns):
    """A ``builtin_interfaces/Time`` from integer nanoseconds (whole seconds carry into ``sec``).

    The one way a stamp is made here: from a float, rounding the fraction on its own
    can give ``nanosec = 10⁹`` (wrapped to 0 without the carry, the stamp jumps back a second).
    """
    sec, nanosec = divmod(operator.index(t_ns), NS_PER_S)      # a float is a TypeError, not a rounding
    return Time(sec=sec, nanosec=nanosec)


def yaw_quaternion(yaw):
    return Quaternion(x=0.0, y=0.0, z=math.sin(yaw / 2.0), w=math.cos(yaw / 2.0))


def quaternion_yaw(q):
    return math.atan2(2.0 * (q.w * q.z + q.x * q.y), 1.0 - 2.0 * (q.y * q.y + q.z * q.z))


class Diagnostics:
    """One ``DiagnosticStatus`` for a node, published every ``period`` seconds of the node's clock."""

    def __init__(self, node, *, hardware_id, period=1.0, clock=None):
        self.node, self.hardware_id = node, hardware_id
        self.values = OrderedDict()
        self.level, self.message = DiagnosticStatus.OK, "starting"
        self._pub = node.create_publisher(DiagnosticArray, DIAGNOSTICS, 10)
        self._timer = node.create_timer(period, self.publish, clock=clock)

    def set(self, key, value):
        self.values[key] = value

    def count(self, key, n=1):
        self.values[key] = self.values.get(key, 0) + n

    def status(self, level, message):
        self.level, self.message = level, message

    def reject(self, topic, problem):
        """A malformed message: warn, count, keep running."""
        self.count(f"rejected {topic}")
        self.node.get_logger().warning(f"rejected a message on {topic}: {problem}")

    def publish(self):
        status = DiagnosticStatus(level=self.level, name=self.node.get_fully_qualified_name(),
                                  message=self.message, hardware_id=self.hardware_id)
        status.values = [KeyValue(key=str(k), value=f"{v:.6g}" if isinstance(v, float) else str(v))
                         for k, v in self.values.items()]
        msg = DiagnosticArray(status=[status])
        msg.header.stamp = self.node.get_clock().now().to_msg()
        self._pub.publish(msg)


class _Stop(Exception):
    """Raised in the main thread by SIGTERM."""


def _raise_stop(signum, frame):
    raise _Stop(signal.Signals(signum).name)


def run(node_class, args=None, *, cleanup=None):
    """init, construct, spin, destroy, shutdown. A bad configuration is one line on stderr and exit 2;
    any other failure one line and exit 1 (:func:`irldc_core.failures.command`; traceback with ``--verbose``).

    SIGINT and SIGTERM end the spin between callbacks, with the context still valid (rclpy's own
    handler shuts the context down under a running take, which ends in a traceback).
    """
    from irldc_core.failures import command
    return command(node_class.__name__)(_run)(args, node_class, cleanup)


def _run(args, node_class, cleanup):
    rclpy.init(args=args, signal_handler_options=SignalHandlerOptions.NO)
    try:
        node = node_class()
    except (ValueError, OSError) as exc:       # DomainError and ParameterError are ValueErrors
        print(f"{node_class.__name__}: {exc}", file=sys.stderr)
        rclpy.try_shutdown()
        return 2
    previous = signal.signal(signal.SIGTERM, _raise_stop)
    signal.signal(signal.SIGINT, signal.default_int_handler)
    executor = SingleThreadedExecutor()
    executor.add_node(node)
    try:
        while rclpy.ok():
            executor.spin_once(timeout_sec=0.2)
    except (KeyboardInterrupt, _Stop, ExternalShutdownException):
        pass
    finally:
        signal.signal(signal.SIGTERM, previous)
        if cleanup is not None:
            cleanup(node)
        executor.remove_node(node)
        node.destroy_node()
        rclpy.try_shutdown()
    return 0
