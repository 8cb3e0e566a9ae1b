"""What the bag reader and writer share: the session's topic table, :class:`BagError`, the Jazzy types."""

from __future__ import annotations

from functools import lru_cache
from typing import Dict, NamedTuple, Optional, Tuple

from rclpy.qos import qos_profile_sensor_data
from rosbags.typesys import Stores, get_typestore

from irldc_ros_base import topics

from . import bagcheck


class TopicSpec(NamedTuple):
    name: str          # relative, as in ARCHITECTURE.md
    msgtype: str       # rosbag2 spelling: pkg/msg/Type
    qos: object        # the contract's rclpy QoSProfile (or a depth)


def _spec(topic: topics.Topic) -> TopicSpec:
    return TopicSpec(topic.name, topics.msgtype_of(topic.type), topic.qos)


# ARCHITECTURE.md, "Topics": what a session bag holds, with the contract's types and QoS
# (taken from irldc_ros_base.topics, the one definition the nodes use).
SESSION_TOPICS: Tuple[TopicSpec, ...] = tuple(_spec(t) for t in topics.ALL if t is not topics.DIAGNOSTICS)
CAMERA_TOPICS: Tuple[TopicSpec, ...] = (
    TopicSpec("overhead_camera/image_raw", "sensor_msgs/msg/Image", qos_profile_sensor_data),
    TopicSpec("overhead_camera/camera_info", "sensor_msgs/msg/CameraInfo", qos_profile_sensor_data),
)
CONTRACT: Dict[str, TopicSpec] = {t.name: t for t in SESSION_TOPICS + CAMERA_TOPICS}


class BagError(ValueError):
    """A bag that cannot be written or read as a session (bad input: a ValueError); ``str()`` is ``"<bag>: <problem>"``."""

    def __init__(self, path, problem):
        self.path, self.problem = str(path), problem
        super().__init__(f"{self.path}: {problem}")


def relative_name(topic: str, namespace: str = "/") -> Optional[str]:
    """``/robot1/irldc/experience`` in namespace ``/robot1`` → ``irldc/experience`` (else None)."""
    ns = "/" + namespace.strip("/")
    prefix = "/" if ns == "/" else ns + "/"
    return topic[len(prefix):] if topic.startswith(prefix) else None


def contract_spec(topic):
    """The contract's spec of a recorded topic, whatever namespace it was recorded in (or None)."""
    for name, spec in CONTRACT.items():
        if topic == "/" + name or topic.endswith("/" + name):
            return spec
    return None


@lru_cache(maxsize=1)
def typestore():
    """The Jazzy interface definitions (message definitions, RIHS01 hashes, CDR)."""
    return get_typestore(Stores.ROS2_JAZZY)


def message_class(msgtype: str):
    """The rclpy message class of ``pkg/msg/Type``: only a type of the installed interface packages, looked up
    (:func:`irldc_ros.bagcheck.message_class`), never imported by a name from a bag; ValueError otherwise."""
    return bagcheck.message_class(msgtype)


def normal_type(msgtype):
    """``pkg/Type`` (the spelling of rosbag2 bags before Foxy) as ``pkg/msg/Type``."""
    parts = msgtype.split("/")
    return f"{parts[0]}/msg/{parts[1]}" if len(parts) == 2 else msgtype


def skip_reason(topic, msgtype):
    """Why a recorded topic is not played (None: it is), as Jazzy's player ignores it."""
    if "/srv/" in msgtype or topic.endswith("/_service_event"):
        return f"a service event topic ({msgtype}); services are not played"
    if "/action/" in msgtype or "/_action/" in topic:
        return f"an action topic ({msgtype}); actions are not played"
    try:
        message_class(normal_type(msgtype))
    except (ImportError, AttributeError, ValueError):
        return f"its type {msgtype} is not installed here"
    return None


def deserialize(bag_path, message, store=None):
    """The message as a rosbags dataclass; :class:`BagError` if its bytes are not its type."""
    store = store or typestore()
    try:
        return store.deserialize_cdr(message.raw, message.msgtype)
    except Exception as exc:       # rosbags raises struct/index/value errors on bad CDR
        raise BagError(bag_path, f"a {message.msgtype} message on {message.topic} at t={message.t_ns} ns "
                                 f"does not deserialize: {type(exc).__name__}: {exc}") from None
