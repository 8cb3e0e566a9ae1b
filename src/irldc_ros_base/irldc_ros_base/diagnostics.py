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
at most once a second per topic and reason (:class:`Refusals`, which a body
without diagnostics of its own uses too; the next one says how many came
meanwhile), and the "at once" publish happens at most every :data:`MIN_PUBLISH_GAP`
seconds (one held back goes out when the gap has passed).
"""

from __future__ import annotations

import time
from collections import Counter, OrderedDict

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue

from . import topics

REJECTED_TOTAL = "rejected total"
UNSPECIFIED_REASON = "invalid"
WARN_EVERY = 1.0            # s (wall clock): one warning per topic and reason at most this often
MIN_PUBLISH_GAP = 0.1       # s (wall clock) between two publishes made at once by a rejection


def rejection_keys(topic, reason):
    """The counters one rejected message on ``topic`` for ``reason`` adds to: total, topic, topic and reason."""
    return REJECTED_TOTAL, f"rejected {topic}", f"rejected {topic} {reason}"


class Refusals:
    """``refusals(topic, problem, reason=None)``: count a refused input, warn about it if it is time.

    Every refusal is counted (``count(key)`` for each of ``keys(topic, reason)``, :func:`rejection_keys` by
    default); a warning is logged for the first of a topic and reason, then at most once per ``period``
    seconds of ``clock`` (steady time by default: the log is read by a person), saying how many came
    meanwhile. ``publish()``, if given, runs after each warning. Returns whether it warned.
    """

    def __init__(self, logger, count, *, keys=rejection_keys, period=WARN_EVERY, clock=time.monotonic,
                 publish=None):
        self.logger, self.count, self.keys = logger, count, keys
        self.period, self.clock, self.publish = float(period), clock, publish
        self.warned = {}              # (topic, reason) -> time of its last warning
        self.quiet = Counter()        # (topic, reason) -> refusals since that warning

    def __call__(self, topic, problem, reason=None):
        reason = reason or getattr(problem, "reason", None) or UNSPECIFIED_REASON
        for key in self.keys(topic, reason):
            self.count(key)
        which, t = (topic, reason), self.clock()
        last = self.warned.get(which)
        if last is not None and 0.0 <= t - last < self.period:
            self.quiet[which] += 1
            return False
        more = self.quiet.pop(which, 0)
        self.warned[which] = t
        self.logger.warning(f"rejected ({reason}): {problem}"
                            + (f" ({more} more like it in the last {t - last:.0f} s)" if more else ""))
        if self.publish is not None:
            self.publish()
        return True


class Diagnostics:
    def __init__(self, node, *, hardware_id="irldc", period=1.0, clock=None):
        self.node = node
        self.hardware_id = hardware_id
        self.values = OrderedDict()
        self.values[REJECTED_TOTAL] = 0
        self._rejected_at_last_publish = 0
        self._refusals = Refusals(node.get_logger(), self.count)
        self._published_at = 0.0
        self._later = None                 # the one-shot timer of a publish held back by MIN_PUBLISH_GAP
        self.level, self.message = DiagnosticStatus.OK, ""
        self._pub = topics.publisher(node, topics.DIAGNOSTICS)
        self._timer = node.create_timer(period, self.publish, clock=clock)

    def set(self, key, value):
        self.values[key] = value

    def set_all(self, values: dict):
        self.values.update(values)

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
        self._refusals(topic, problem, reason)
        now = time.monotonic()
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
