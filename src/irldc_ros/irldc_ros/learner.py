"""The learner node: executes actions and records experience (ALGORITHM.md §6).

The rules of every step — the modes, the critique windows, the order of the records — are
:class:`irldc_core.teaching.acting.ActingLoop` (its docstring says them), and the experience stream's
(held for the estimator, kept, sent again) :class:`irldc_core.teaching.stream.RecordStream`. This
node is their adapter: it unpacks ``irldc/mode``, ``irldc/teacher_action``, ``irldc/critique``,
``irldc/policy`` (stamped with the last step its fit covers), ``irldc/query`` (U and I_w),
``irldc/estimator_status`` and ``irldc/session`` into the loop, runs it on a timer
(``tick``) with the node clock as a timeline that never runs back, and publishes what the loop
says (``irldc/experience``, ``irldc/decision``, ``irldc/critique_request``, ``irldc/state``,
``irldc/learner_events``, ``cmd_vel``). The body is pluggable (:mod:`irldc_ros.bodies`).

This node is the acting half of the paper's learner; the fitting half is the ``reward_estimator``
node. The core's :class:`irldc_core.framework.IRLDCLearner` is both halves in one simulated agent.
"""

from __future__ import annotations

import sys

import numpy as np
from geometry_msgs.msg import Twist
from rclpy.node import Node

from irldc_core.teaching import settings as acting
from irldc_core.teaching.acting import ActingLoop, Settings
from irldc_core.framework import EXPLORATION
from irldc_ros_base import topics
from irldc_ros_base.log_levels import log_at
from irldc_ros_base.clock_guard import SteadyTime
from irldc_ros_base.diagnostics import Diagnostics
from irldc_ros_base.node_main import run_node
from irldc_ros_base.params import declare, declare_table, guard_choices

from . import messages as m
from .bodies import DOMAIN_MODES, make_body
from .experience_link import ExperienceLink
from .worlds import load_world

class Learner(Node):
    def __init__(self, **kwargs):
        super().__init__("learner", **kwargs)
        self.domain_file = declare(self, "domain_file", "grid_10x10",
                                   "domain YAML file, or the name of a domain shipped with irldc_core",
                                   read_only=True)
        self.domain_mode = declare(self, "domain_mode", "grid", "body: 'grid' steps a grid domain itself; 'epuck' drives the "
                                   "e-puck in an arena domain (epuck/pose and odom in, cmd_vel out)",
                                   choices=DOMAIN_MODES, read_only=True)
        declare(self, "mode", m.PAUSE, "mode until irldc/mode says otherwise", choices=m.MODES, read_only=True)
        declare_table(self, acting.PARAMETERS)        # those that may change while it runs (irldc_core.teaching)
        fixed = declare_table(self, acting.STARTUP_PARAMETERS, read_only=True)
        self.wait_for_estimator, self.episode_length = fixed["wait_for_estimator"], fixed["episode_length"]
        seed = fixed["seed"]
        guard_choices(self, {"exploration": EXPLORATION})
        # the loop's settings follow `ros2 param set` (read once per change, not on every 10 ms tick)
        self.add_post_set_parameters_callback(lambda params: self.refresh_settings())

        self.steady = SteadyTime(self.get_logger().warning)
        self.world = load_world(self.domain_file)
        rng = np.random.default_rng(None if seed < 0 else seed)
        options = {"respawn_service": fixed["respawn_service"]} if self.domain_mode == "epuck" else {}
        self.body = make_body(self.domain_mode, self.world, self, rng, **options)
        self.n, self.k = self.world.n_states, self.world.n_actions
        self.diag = Diagnostics(self, hardware_id=self.world.name)
        self.link = ExperienceLink(self, self.diag, self.wait_for_estimator)
        self.pub_state = topics.publisher(self, topics.STATE)
        self.pub_decision = topics.publisher(self, topics.DECISION)
        self.pub_request = topics.publisher(self, topics.CRITIQUE_REQUEST)
        self.pub_cmd_vel = topics.publisher(self, topics.CMD_VEL)
        self.pub_events = topics.publisher(self, topics.LEARNER_EVENTS)
        for key in ("decisions", "critiques requested", "demonstrations", "critiques good", "critiques bad",
                    "experience published"):
            self.diag.set(key, 0)
        self.loop = ActingLoop(self.world, self.body, rng, mode=self.get_parameter("mode").value,
                               first_step=fixed["first_step"], settings=self.settings(), ready=self.link.estimator_reading)
        self.diag.set("mode", self.loop.mode)
        self.carry()
        topics.subscription(self, topics.MODE, self.on_mode)
        topics.subscription(self, topics.TEACHER_ACTION, self.on_teacher_action)
        topics.subscription(self, topics.POLICY, self.on_policy)
        topics.subscription(self, topics.CRITIQUE, self.on_critique)
        topics.subscription(self, topics.SESSION, self.on_session)
        topics.subscription(self, topics.ESTIMATOR_STATUS, self.on_status)
        self.query_sub = None            # subscribed once exploration is active (the estimator fits it for readers)
        self.subscribe_query()
        self.timer = self.create_timer(fixed["tick"], self.on_tick)
        self.get_logger().info(f"learner on {self.world.name} ({self.n} states, {self.k} actions), "
                               f"mode {self.loop.mode}, {self.get_parameter('exploration').value} exploration")

    def settings(self) -> Settings:
        return Settings(**{f: self.get_parameter(f).value for f in Settings.__dataclass_fields__
                           if f != "episode_length"}, episode_length=self.episode_length)

    def refresh_settings(self):
        if hasattr(self, "loop"):          # (a set during __init__ comes before the loop: it reads them itself)
            self.loop.settings = self.settings()
            self.subscribe_query()

    def subscribe_query(self):
        if self.query_sub is None and self.get_parameter("exploration").value == "active":
            self.query_sub = topics.subscription(self, topics.QUERY, self.on_query)

    # ------------------------------------------------------------ inputs: unpack, hand to the loop, carry
    def on_mode(self, msg):
        try:
            mode = m.unpack_mode(msg)
        except m.MessageError as exc:
            self.diag.reject(topics.MODE.name, exc)
            return
        self.loop.on_mode(mode, self.now())
        self.diag.set("mode", self.loop.mode)
        self.carry()

    def on_teacher_action(self, msg):
        try:
            action = m.unpack_action(msg, self.k)
        except m.MessageError as exc:
            self.diag.reject(topics.TEACHER_ACTION.name, exc)
            return
        reason = self.loop.on_teacher_action(action, self.now())
        self.refused(topics.TEACHER_ACTION, reason, f"action {action}")

    def refused(self, topic, reason, what):
        """The loop refused an input: warned and counted, in the words the teachers were told."""
        if reason is not None:
            words = next((p[1]["words"] for k, p in reversed(self.loop.out) if k == "event"), reason)
            self.diag.reject(topic.name, m.MessageError(reason, f"{topic.name}: {what}: {words}"))
        self.carry()

    def on_critique(self, msg):
        try:
            c = m.unpack_critique(msg)
        except m.MessageError as exc:
            self.diag.reject(topics.CRITIQUE.name, exc)
            return
        verdict = self.loop.on_critique(c.step, c.value, self.now())
        self.refused(topics.CRITIQUE, None if verdict.accepted else verdict.reason, f"step {c.step}")

    def on_policy(self, msg):
        try:
            pi, through = m.unpack_stamped_policy(msg, self.n, self.k)
        except m.MessageError as exc:
            self.diag.reject(topics.POLICY.name, exc)
            return
        self.loop.on_policy(pi, self.now(), through)
        self.carry()

    def on_query(self, msg):
        try:
            query = m.unpack_query_tables(msg, self.n, self.k)
        except m.MessageError as exc:
            self.diag.reject(topics.QUERY.name, exc)
            return
        self.loop.on_query(*query)
        self.carry()

    def on_status(self, msg):
        """What the estimator took and fitted through: the loop waits on it for the fit of its records."""
        status = m.take_estimator_status(msg, len(self.world.feature_names), self.diag, topics.ESTIMATOR_STATUS.name)
        if status is not None:
            self.loop.on_status(status["next_step"], status["fitted_through"], self.now(),
                                fitted_here=status["log_likelihood"] is not None)
            self.carry()

    def on_session(self, msg):
        """The estimator's session: continue at its ``next_step`` (docs/CONTRACT.md, "Additions to the contract")."""
        self.loop.next_step = self.link.on_session(msg, self.loop.next_step)

    def on_tick(self):
        self.link.flush()
        self.link.send_again()
        self.loop.tick(self.now())
        self.carry()

    # ------------------------------------------------------------ outputs: what the loop said, over DDS
    def carry(self):
        out, counts = self.loop.out, self.loop.counts
        while out:
            what, payload = out.popleft()
            if what == "record":
                fields = (tuple(m.pack_mode_change(payload).data) if isinstance(payload, m.ModeChange)
                          else tuple(payload))
                self.link.send(fields)
            elif what == "decision":
                self.try_publish(self.pub_decision, m.pack_decision(m.Decision(*payload)))
            elif what == "request":
                self.try_publish(self.pub_request, m.pack_critique_request(m.CritiqueRequest(*payload)))
            elif what == "state":
                for key, value in getattr(self.body, "counters", {}).items():
                    self.diag.set(key, value)
                self.try_publish(self.pub_state, m.pack_state(payload))
                self.diag.set("state", payload)
            elif what == "event":
                self.try_publish(self.pub_events, m.pack_learner_event(payload[0], **payload[1]))
            elif what == "stop":
                self.try_publish(self.pub_cmd_vel, Twist())
            elif what == "log":
                log_at(self.get_logger(), *payload)
        for key, value in counts.items():
            self.diag.set(key, value)

    def try_publish(self, publisher, msg):
        """A decision or state: DDS refusing it (back-pressure) is counted, not fatal; the next one follows."""
        try:
            publisher.publish(msg)
        except RuntimeError:                     # rclpy's RCLError
            self.diag.count(f"publish failures {publisher.topic_name}")

    def now(self):
        """The node clock as a timeline that never runs back (irldc_ros_base.clock_guard)."""
        return self.steady(self.get_clock().now().nanoseconds * 1e-9)

    def shutdown(self):
        self.loop.shutdown(self.now())
        self.carry()
        self.pub_cmd_vel.publish(Twist())


def main(args=None):
    return run_node(Learner, args)


if __name__ == "__main__":
    sys.exit(main())
