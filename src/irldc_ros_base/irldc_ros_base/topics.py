"""The topic contract of ARCHITECTURE.md ("Topics"): relative names, message types and QoS.

Every node and tool takes its names and QoS from here, so that a late joiner
(the recorder, RViz, a restarted node) matches what is published:

- ``irldc/mode``, ``irldc/state``, ``irldc/reward``, ``irldc/policy``,
  ``irldc/reward_map``, ``irldc/session``, ``irldc/query``: reliable, transient
  local, depth 1 (a late joiner gets the latest value);
- ``irldc/critique``, ``irldc/experience``, ``irldc/experience_again``: reliable, keep all (nothing a
  teacher said or a robot did is dropped by the middleware);
- ``irldc/decision``, ``irldc/critique_request``, ``irldc/teacher_action``,
  ``cmd_vel``: reliable, depth 10;
- poses, odometry and camera topics: the sensor-data profile;
- ``clock`` and ``diagnostics``: the default (depth 10).

Names are relative, so ``--ros-args -r __ns:=/robot1`` moves a whole robot.
"""

from __future__ import annotations

from typing import NamedTuple

from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import PoseStamped, Twist
from nav_msgs.msg import Odometry
from rclpy.qos import (DurabilityPolicy, HistoryPolicy, QoSCompatibility, QoSProfile, ReliabilityPolicy,
                       qos_check_compatible, qos_profile_sensor_data)
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import CameraInfo, Image
from std_msgs.msg import Float64MultiArray, Int32, Int32MultiArray, String, UInt8
from visualization_msgs.msg import MarkerArray

LATCHED = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=1, reliability=ReliabilityPolicy.RELIABLE,
                     durability=DurabilityPolicy.TRANSIENT_LOCAL)
KEEP_ALL = QoSProfile(history=HistoryPolicy.KEEP_ALL, depth=1000, reliability=ReliabilityPolicy.RELIABLE,
                      durability=DurabilityPolicy.VOLATILE)
RELIABLE_10 = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=10, reliability=ReliabilityPolicy.RELIABLE,
                         durability=DurabilityPolicy.VOLATILE)
SENSOR = qos_profile_sensor_data
DEFAULT_10 = 10


class Topic(NamedTuple):
    name: str       # relative
    type: type
    qos: object     # a QoSProfile, or a depth


# ---- the learner, its teachers and its estimator
MODE = Topic("irldc/mode", String, LATCHED)
TEACHER_ACTION = Topic("irldc/teacher_action", UInt8, RELIABLE_10)
STATE = Topic("irldc/state", Int32, LATCHED)
DECISION = Topic("irldc/decision", Int32MultiArray, RELIABLE_10)
CRITIQUE = Topic("irldc/critique", Int32MultiArray, KEEP_ALL)
EXPERIENCE = Topic("irldc/experience", Int32MultiArray, KEEP_ALL)
REWARD = Topic("irldc/reward", Float64MultiArray, LATCHED)
POLICY = Topic("irldc/policy", Float64MultiArray, LATCHED)
# Addition to the contract (docs/CONTRACT.md): the active-critique query table (irldc_core.active), n × k like
# irldc/policy, published by the estimator while a subscriber wants it. Not in ALL (not recorded):
# it is derived from the recorded experience.
QUERY = Topic("irldc/query", Float64MultiArray, LATCHED)
# Addition to the contract (docs/CONTRACT.md): whether a decision asks for a critique (active critiques in budget
# mode), [step, requested], published by the learner before the decision. Not in ALL (not recorded):
# replay does not read it.
CRITIQUE_REQUEST = Topic("irldc/critique_request", Int32MultiArray, RELIABLE_10)
# Addition to the contract (docs/GUIDE.md, "The estimator restarted mid-session"): records the learner sends
# again because the estimator asked for them (irldc/session's next_step below what the learner sent),
# in the layout of irldc/experience, read by the estimator only. Not in ALL (not recorded): irldc/experience
# already carries every record once, in order.
EXPERIENCE_AGAIN = Topic("irldc/experience_again", Int32MultiArray, KEEP_ALL)
# Addition to the contract (docs/GUIDE.md, "A person's timing"): the learner's word to its teachers, JSON: each
# decision's critique window, the verdict on every critique and teacher action (taken, or refused with a
# reason and words for the person), a decision's record closed, an episode's end, a move that slipped.
# Not in ALL (not recorded): the experience stream holds what was taken.
LEARNER_EVENTS = Topic("irldc/learner_events", String, QoSProfile(
    history=HistoryPolicy.KEEP_LAST, depth=100, reliability=ReliabilityPolicy.RELIABLE,
    durability=DurabilityPolicy.VOLATILE))
REWARD_MAP = Topic("irldc/reward_map", MarkerArray, LATCHED)
SESSION = Topic("irldc/session", String, LATCHED)
# Addition to the contract (docs/CONTRACT.md, "Additions to the contract"): what the estimator holds and what its
# latest fit covers, JSON, latched: records, critiques, updates, the learner's mode, records missed, θ. Tools read
# it, never diagnostics. Not in ALL (not recorded): the experience stream and the session log hold it.
ESTIMATOR_STATUS = Topic("irldc/estimator_status", String, LATCHED)

# ---- the robot (the e-puck simulation, or a real e-puck driver and camera) and its tracker
CMD_VEL = Topic("cmd_vel", Twist, RELIABLE_10)
ODOM = Topic("odom", Odometry, SENSOR)
IMAGE = Topic("overhead_camera/image_raw", Image, SENSOR)              # rgb8
CAMERA_INFO = Topic("overhead_camera/camera_info", CameraInfo, SENSOR)
POSE = Topic("epuck/pose", PoseStamped, SENSOR)                        # frame ARENA_FRAME
GROUND_TRUTH = Topic("sim/ground_truth", PoseStamped, SENSOR)          # frame ARENA_FRAME; tests, benchmarks
CLOCK = Topic("clock", Clock, DEFAULT_10)

# ---- every node
DIAGNOSTICS = Topic("diagnostics", DiagnosticArray, DEFAULT_10)

# Services (std_srvs/Trigger).
UPDATE_REWARD = "irldc/update_reward"     # on the estimator
RESET = "irldc/reset"                     # on the estimator
RESPAWN = "sim/respawn"                   # on the sim: the robot, at rest, on a start state

# Frames.
ARENA_FRAME = "arena"
ODOM_FRAME = "odom"
BASE_FRAME = "base_link"
CAMERA_FRAME = "overhead_camera"

# What a session records (irldc_ros.recorder).
ALL = (MODE, TEACHER_ACTION, STATE, DECISION, CRITIQUE, EXPERIENCE, REWARD, POLICY, REWARD_MAP, SESSION,
       CMD_VEL, ODOM, POSE, DIAGNOSTICS)


def publisher(node, topic: Topic):
    return node.create_publisher(topic.type, topic.name, topic.qos)


def subscription(node, topic: Topic, callback, **kwargs):
    return node.create_subscription(topic.type, topic.name, callback, topic.qos, **kwargs)


def msgtype_of(cls) -> str:
    """``std_msgs.msg.Int32MultiArray`` → ``std_msgs/msg/Int32MultiArray`` (the graph's and rosbag2's spelling)."""
    return f"{cls.__module__.split('.')[0]}/msg/{cls.__name__}"


def read_by_publisher_of(node, publisher, topic: Topic, other: Topic) -> bool:
    """Whether ``publisher`` (on ``topic``) delivers to the node that publishes ``other``.

    The learner's records must reach the estimator — the node that publishes ``irldc/policy`` — not merely
    some reader: DDS drops a volatile message for a reader it has not matched yet, and under load a teacher
    (which reads ``irldc/experience`` too) can be matched a second before the estimator, which then misses
    the demonstrations. The graph names the readers, the publisher counts the matched ones but does not say
    which; so: that node's reader is in the graph, and every reader the graph shows that can match (same
    type, compatible QoS) is matched. A reader that leaves only makes the count larger than the graph's.
    """
    owners = {(i.node_namespace, i.node_name) for i in node.get_publishers_info_by_topic(node.resolve_topic_name(other.name))}
    if not owners:
        return False
    readers = node.get_subscriptions_info_by_topic(node.resolve_topic_name(topic.name))
    if not any((r.node_namespace, r.node_name) in owners for r in readers):
        return False
    qos = publisher.qos_profile
    want = msgtype_of(topic.type)
    can_match = sum(1 for r in readers if r.topic_type == want
                    and qos_check_compatible(qos, r.qos_profile)[0] != QoSCompatibility.ERROR)
    return publisher.get_subscription_count() >= can_match
