"""rosbag2 files of teaching sessions: one import for the topic table, the writer and the reader.

- :mod:`irldc_ros.bag_common`: the session's topics (the contract's types and QoS), :class:`BagError`,
  the Jazzy types (:func:`typestore`, :func:`message_class`, :func:`deserialize`);
- :mod:`irldc_ros.bag_write`: :class:`SessionBagWriter`, a flushing writer (MCAP through Foxglove's
  ``mcap``, sqlite3 in Jazzy's tables) whose files are those Jazzy's ``ros2 bag record`` writes;
- :mod:`irldc_ros.bag_read`: :func:`open_bag`, a strict, bounded reader of the project's bags and of
  those rosbag2 wrote (metadata versions 4–9, split bags, a bare ``.mcap``);
- :mod:`irldc_ros.bag_qos`: QoS as rosbag2 stores, requests and offers it (Jazzy's rules).
"""

from .bag_common import (CAMERA_TOPICS, CONTRACT, SESSION_TOPICS, BagError, TopicSpec, contract_spec,  # noqa: F401
                         deserialize, message_class, normal_type, relative_name, skip_reason, typestore)
from .bag_qos import bag_qos, rclpy_qos  # noqa: F401
from .bag_read import BagContents, BagMessage, open_bag  # noqa: F401
from .bag_write import METADATA_VERSION, ROS_DISTRO, STORAGES, SessionBagWriter  # noqa: F401
