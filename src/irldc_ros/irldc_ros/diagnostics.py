"""Diagnostics for every node: counters and values on ``diagnostics``.

Each node owns one :class:`Diagnostics`. It publishes a
``diagnostic_msgs/DiagnosticArray`` with one status named after the node's
fully qualified name, every ``period`` seconds and at once when something is
rejected. Rejections are counted under ``rejected <topic> <reason>`` and in
``rejected total``; the level is WARN while rejections keep coming (any in
the last period), OK otherwise.
"""

from __future__ import annotations

from collections import OrderedDict

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue

from . import topics
from .messages import MessageError

REJECTED_TOTAL = "rejected total"


def rejected_key(topic, reason):
    return f"rejected {topic} {reason}"


class Diagnostics:
    def __init__(self, node, *, hardware_id="irldc", period=1.0):
        self.node = node
        self.hardware_id = hardware_id
        self.values = OrderedDict()
        self.values[REJECTED_TOTAL] = 0
        self._rejected_at_last_publish = 0
        self.message = ""
        self._pub = topics.publisher(node, topics.DIAGNOSTICS)
        self._timer = node.create_timer(period, self.publish)

    def set(self, key, value):
        self.values[key] = value

    def count(self, key, n=1):
        self.values[key] = self.values.get(key, 0) + n

    def reject(self, topic, error: MessageError):
        """Warn about a malformed message, count it, publish at once."""
        reason = getattr(error, "reason", "invalid")
        self.count(rejected_key(topic, reason))
        self.count(REJECTED_TOTAL)
        self.node.get_logger().warning(f"rejected: {error}")
        self.publish()

    def publish(self):
        total = self.values[REJECTED_TOTAL]
        fresh = total - self._rejected_at_last_publish
        self._rejected_at_last_publish = total
        status = DiagnosticStatus()
        status.name = self.node.get_fully_qualified_name()
        status.hardware_id = self.hardware_id
        status.level = DiagnosticStatus.WARN if fresh else DiagnosticStatus.OK
        status.message = (f"{fresh} malformed messages rejected" if fresh else self.message or "running")
        status.values = [KeyValue(key=str(k), value=_text(v)) for k, v in self.values.items()]
        msg = DiagnosticArray()
        msg.header.stamp = self.node.get_clock().now().to_msg()
        msg.status = [status]
        self._pub.publish(msg)


def _text(value):
    if isinstance(value, float):
        return f"{value:.6g}"
    return str(value)


def status_values(msg: DiagnosticArray, name_suffix):
    """``{key: value}`` of the status in ``msg`` whose name ends with ``name_suffix`` (or None)."""
    for status in msg.status:
        if status.name.endswith(name_suffix):
            return {kv.key: kv.value for kv in status.values}
    return None
