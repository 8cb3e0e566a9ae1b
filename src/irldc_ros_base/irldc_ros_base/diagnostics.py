"""Diagnostics for every node: counters, values and a status on ``diagnostics``.

Each node owns one :class:`Diagnostics`. It publishes a
``diagnostic_msgs/DiagnosticArray`` with one status named after the node's
fully qualified name, every ``period`` seconds (of the node's clock, or of
``clock``) and at once when something is rejected.

A rejected message is counted three ways (:func:`rejection_keys`), the one
scheme of every node: ``rejected total``, ``rejected <topic>`` and
``rejected <topic> <reason>`` (the reason is the error's ``reason``, e.g.
``irldc_ros.messages.MessageError``, or the one given). The level is the
node's own (:meth:`Diagnostics.status`, OK by default), raised to WARN while
rejections keep coming (any in the last period).

A flood of bad input costs little: each one is counted, but a warning is logged
at most once a second per topic and reason (the next one says how many were not
logged), and the "at once" publish happens at most every :data:`MIN_PUBLISH_GAP`
seconds (one held back goes out when the gap has passed).
"""

from __future__ import annotations

import time
from collections import OrderedDict

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue

from . import topics

REJECTED_TOTAL = "rejected total"
UNSPECIFIED_REASON = "invalid"
WARN_EVERY = 1.0            # s (wall clock): one warning per topic and reason at most this often
MIN_PUBLISH_GAP = 0.1       # s (wall clock) between two publishes made at once by a rejection


def rejection_keys(topic, reason):
    """The counters one rejected message on ``topic`` for ``reason`` adds to: total, topic, topic and reason."""
    return REJECTED_TOTAL, f"rejected {topic}", f"rejected {topic} {reason}"


class Diagnostics:
    def __init__(self, node, *, hardware_id="irldc", period=1.0, clock=None):
        self.node = node
        self.hardware_id = hardware_id
        self.values = OrderedDict()
        self.values[REJECTED_TOTAL] = 0
        self._rejected_at_last_publish = 0
        self._warned = {}                  # (topic, reason) -> [last warning time, rejections not logged since]
        self._published_at = 0.0
        self._later = None                 # the one-shot timer of a publish held back by MIN_PUBLISH_GAP
        self.level, self.message = DiagnosticStatus.OK, ""
        self._pub = topics.publisher(node, topics.DIAGNOSTICS)
        self._timer = node.create_timer(period, self.publish, clock=clock)

    def set(self, key, value):
        self.values[key] = value

    def count(self, key, n=1):
        self.values[key] = self.values.get(key, 0) + n

    def status(self, level, message):
        """The node's own level and message (a tracker that lost the robot says so)."""
        self.level, self.message = level, message

    def reject(self, topic, problem, reason=None):
        """A malformed message: warn, count it (:func:`rejection_keys`), publish at once; the node keeps running.

        ``problem`` is the error or its text, naming the topic (``"cmd_vel: a NaN speed"``);
        ``reason`` defaults to ``problem.reason``.
        """
        reason = reason or getattr(problem, "reason", None) or UNSPECIFIED_REASON
        for key in rejection_keys(topic, reason):
            self.count(key)
        now = time.monotonic()
        warned = self._warned.setdefault((topic, reason), [-WARN_EVERY, 0])
        if now - warned[0] >= WARN_EVERY:
            more = f" ({warned[1]} more like it not logged)" if warned[1] else ""
            self.node.get_logger().warning(f"rejected ({reason}): {problem}{more}")
            warned[:] = [now, 0]
        else:
            warned[1] += 1
        if now - self._published_at >= MIN_PUBLISH_GAP:
            self.publish()
        elif self._later is None:          # soon, with whatever else comes meanwhile
            self._later = self.node.create_timer(MIN_PUBLISH_GAP, self._publish_later)

    def _publish_later(self):
        self.node.destroy_timer(self._later)
        self._later = None
        self.publish()

    def publish(self):
        self._published_at = time.monotonic()
        total = self.values[REJECTED_TOTAL]
        fresh = total - self._rejected_at_last_publish
        self._rejected_at_last_publish = total
        status = DiagnosticStatus()
        status.name = self.node.get_fully_qualified_name()
        status.hardware_id = self.hardware_id
        status.level = max(self.level, DiagnosticStatus.WARN) if fresh else self.level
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
