"""The learner's experience stream over DDS: :class:`irldc_core.teaching.stream.RecordStream`'s rules
carried on ``irldc/experience`` and ``irldc/experience_again``, held until the estimator's reader is matched
(docs/GUIDE.md, "No record leaves before the estimator reads", "The estimator restarted mid-session")."""

from __future__ import annotations

import json
import time

from irldc_core.teaching.stream import RecordStream
from irldc_ros_base import topics
from irldc_ros_base.log_levels import log_at

from . import messages as m


SESSION_GRACE = 2.0      # seconds a matched estimator may take to be seen publishing irldc/session


class ExperienceLink:
    def __init__(self, node, diag, wait_for_estimator: bool):
        self.node, self.diag, self.wait_for_estimator = node, diag, wait_for_estimator
        self.stream = RecordStream(resend=topics.EXPERIENCE_AGAIN.name)
        self.estimator_reads = not wait_for_estimator      # checked anew at each irldc/session
        self.reader_seen_at = None                         # when the estimator's reader was first matched
        self.warned = set()
        self.pub = topics.publisher(node, topics.EXPERIENCE)
        self.pub_again = topics.publisher(node, topics.EXPERIENCE_AGAIN)

    def send(self, fields):
        self.stream.send(fields)
        self.flush()

    def on_session(self, msg, next_step):
        """The estimator's session header: the step to number on from (the records it lacks go again)."""
        try:
            header = m.validate_session_record(json.loads(msg.data))
        except (ValueError, RecursionError) as exc:
            self.diag.reject(topics.SESSION.name, m.MessageError("bad_value", f"{topics.SESSION.name}: {exc}"))
            return next_step
        step = header.get("next_step")
        step = step if isinstance(step, int) and not isinstance(step, bool) else None
        sid = header.get("id")
        next_step, recheck, lines = self.stream.on_session(sid, step, header.get("refresh") is True, next_step)
        for level, text in lines:
            log_at(self.node.get_logger(), level, text)
        if recheck:
            if self.wait_for_estimator:
                self.estimator_reads = False  # a (re)started estimator: send once its reader is matched
                self.reader_seen_at = None
            self.send_again()
            self.diag.set("session", sid)
        return next_step

    def flush(self):
        """Publish the kept experience records in order; what DDS refuses waits for the next tick. While the
        estimator's reader of ``irldc/experience`` is not matched yet, the records wait too: DDS drops a
        message no reader is matched for (the learn mode change was lost that way under load)."""
        outbox = self.stream.outbox
        if outbox and (self.pub.get_subscription_count() == 0 or not self.estimator_reading()):
            whom = "the estimator (irldc/policy's publisher)" if self.wait_for_estimator else "a reader"
            self.warn_once("no_reader", f"{topics.EXPERIENCE.name}: {whom} not matched yet; keeping "
                                        f"{len(outbox)} record(s) until it is")
            self.diag.set("records kept for a reader", len(outbox))
            return
        self.stream.flush(lambda fields: self.publish(self.pub, fields, retry_said=True))
        if "no_reader" in self.warned:
            self.diag.set("records kept for a reader", len(self.stream.outbox))

    def send_again(self):
        """The records the estimator asked for again, in order, once its reader of irldc/experience_again is
        matched (DDS would drop them before)."""
        if self.stream.again and topics.read_by_publisher_of(self.node, self.pub_again, topics.EXPERIENCE_AGAIN,
                                                             topics.POLICY):
            for _ in range(self.stream.flush_again(lambda fields: self.publish(self.pub_again, fields))):
                self.diag.count("records sent again")

    def publish(self, publisher, fields, retry_said=False):
        try:
            publisher.publish(m.pack_experience_fields(fields))
            return True
        except RuntimeError as exc:              # rclpy's RCLError: "cannot publish data" under back-pressure
            self.diag.count("publish retries")
            if retry_said:
                self.warn_once("publish", f"{publisher.topic_name}: publish failed ({exc}); keeping the record "
                                          "and retrying")
            return False

    def warn_once(self, key, text):
        if key not in self.warned:
            self.warned.add(key)
            self.node.get_logger().warning(text)

    def estimator_reading(self):
        """wait_for_estimator: whether the estimator's reader of irldc/experience is matched (and its session
        heard, when one is published). Once it is, it stays so until the next irldc/session."""
        if self.estimator_reads or not topics.read_by_publisher_of(self.node, self.pub, topics.EXPERIENCE,
                                                                   topics.POLICY):
            return self.estimator_reads
        # its session heard; or none published: but DDS may find the estimator's reader before its session's
        # publisher, so "none" only after SESSION_GRACE (else a restarted learner could number from step 0)
        now = time.monotonic()
        self.reader_seen_at = self.reader_seen_at if self.reader_seen_at is not None else now
        heard = self.stream.session_id is not None or (
            self.node.count_publishers(self.node.resolve_topic_name(topics.SESSION.name)) == 0
            and now - self.reader_seen_at >= SESSION_GRACE)
        if heard:
            self.estimator_reads = True
            kept = len(self.stream.outbox)
            self.node.get_logger().info(f"the estimator reads {topics.EXPERIENCE.name}"
                                   + (f"; sending the {kept} record(s) kept" if kept else ""))
        return self.estimator_reads

