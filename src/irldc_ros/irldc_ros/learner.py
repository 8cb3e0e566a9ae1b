"""The learner node: executes actions and records experience (ALGORITHM.md §6).

Modes (``irldc/mode``):

- ``demonstrate``: every ``irldc/teacher_action`` is executed by the body and
  published on ``irldc/experience`` as a demonstration (``source 0``, critique 0);
- ``learn``: choose an action from the latest ``irldc/policy`` by the
  ``exploration`` policy (probabilistic, greedy, random;
  :func:`irldc_core.framework.choose_action`) — or, ``active``, by the latest
  ``irldc/query`` table of the estimator (:mod:`irldc_core.active`: where a
  critique teaches the most; while it has none, by the policy) — publish ``irldc/decision``
  ``[step, state, action]``, execute it, wait up to ``critique_window``
  seconds (node clock, so ``use_sim_time`` works) for an ``irldc/critique``
  ``[step, ±1]`` (``step -1`` = the latest decision), then publish
  ``irldc/experience`` with the critique received (or 0, ``source 1``).
  Active, with ``ask_threshold`` > 0 (budget mode): a critique is requested only
  where its expected information reaches the threshold
  (:func:`irldc_core.active.worth_asking`), said on ``irldc/critique_request``
  before the decision; elsewhere the step is recorded at once with no critique;
- ``pause``, ``satisfied``: stand still.

Every mode change is also told, in order, on ``irldc/experience`` (``source 2``,
``[step, -1, mode, -1, 0, 2]``; README "Additions to the contract"), once the
running action's record is out: the estimator sees "the demonstrations are
all in" where it happens in the stream, with no timer. Steps continue the
estimator's session (``next_step`` of ``irldc/session``), so a learner started
again never sends steps an old session already holds. A record that DDS
refuses to take (a full history under back-pressure) is kept and sent again,
in order, on the next tick; nothing is dropped. The records of the session are kept:
an estimator that lacks some (restarted mid-session, or started after they went out)
says so on ``irldc/session`` (``next_step``), and they go again, in order, on
``irldc/experience_again`` (README, "The estimator restarted mid-session").

After each step it publishes ``irldc/state`` (the state the next action starts
from); an episode restarts at a goal or after ``episode_length`` steps. The
body is pluggable (:mod:`irldc_ros.bodies`): ``domain_mode: grid`` steps the
grid world in-process; ``domain_mode: epuck`` drives the e-puck in an arena
domain — the five actions as closed-loop primitives on ``epuck/pose``
(odometry between camera fixes), the state numbered as in ARCHITECTURE.md.
While the body reports no state (localisation lost for more than 0.5 s: the
body has already sent a zero Twist) the learner neither decides nor accepts
demonstrations; it resumes, and publishes ``irldc/state``, when poses return.

This node is the acting half of the paper's learner; the fitting half is the ``reward_estimator``
node. The core's :class:`irldc_core.framework.IRLDCLearner` is both halves in one simulated agent
(:mod:`irldc_core.framework` says which is which).
"""

from __future__ import annotations

import json
import sys
from collections import deque
from typing import Optional

import numpy as np
from geometry_msgs.msg import Twist
from rclpy.node import Node

from irldc_core import active, teaching
from irldc_core.estimator import MAX_STEP_GAP
from irldc_core.framework import EXPLORATION, choose_action
from irldc_ros_base import topics
from irldc_ros_base.clock_guard import SteadyTime
from irldc_ros_base.diagnostics import Diagnostics
from irldc_ros_base.node_main import run_node
from irldc_ros_base.params import MAX_SECONDS, declare, guard_choices

from . import messages as m
from .bodies import DOMAIN_MODES, make_body
from .worlds import load_world

# Records of the session kept (as tuples of their six fields) to be sent again when the estimator asks:
# an estimator down for longer than this many records gets the rest counted as missed.
KEPT_RECORDS = MAX_STEP_GAP     # the estimator refuses a gap larger than this (irldc_core.estimator)


class Pending:
    """The decision or demonstration being executed (its critique is in the learner's CritiqueWindows)."""

    def __init__(self, step, state, action, source, started):
        self.step, self.state, self.action, self.source = step, state, action, source
        self.started = started
        self.next_state: Optional[int] = None


class BatchSync:
    """``sync_batch``: the own steps of the running batch, and the wait for the policy that follows it.

    The estimator (batch_mode ``steps``) fits after every ``batch`` learner steps counted from its last
    update, which it runs at the mode change to learn; its fit publishes irldc/policy (once, or twice
    when a restart finds a better optimum). A batch with no critique changes none of its data, so it is
    not fitted and nothing is waited for. The wait ends at the first policy received after the batch's
    last record was sent; a restart's late second policy may end the next batch's wait early, and the
    batch after that waits again for a policy newer than its own end, so the learner is at most one
    batch ahead of the estimator and back in step one batch later.
    """

    def __init__(self):
        self.steps, self.critiqued = 0, False
        self.policies, self.since = 0, None        # policies received when the wait began; its start time

    def step(self, critiqued, size, policies, now):
        """Count one own step; True when it ends a batch that waits for the estimator's policy."""
        if size <= 0:
            return False
        self.steps += 1
        self.critiqued = self.critiqued or critiqued
        if self.steps < size:
            return False
        wait = self.critiqued
        self.steps, self.critiqued = 0, False
        if wait:
            self.policies, self.since = policies, now
        return wait

    def waiting(self, policies):
        if self.since is not None and policies > self.policies:
            self.since = None
        return self.since is not None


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
        declare(self, "exploration", "probabilistic", "how actions are chosen from the policy (ALGORITHM.md §6)",
                choices=EXPLORATION)
        declare(self, "ask_threshold", active.ASK_THRESHOLD,
                "bits; exploration active only (budget mode): ask for a critique only where its expected "
                "information reaches this (irldc_core.active.worth_asking), elsewhere act on at once, uncritiqued; "
                "0 asks at every decision", lo=0.0, hi=16.0)
        declare(self, "critique_window", 2.0, "seconds to wait for a critique after each decision",
                lo=0.0, hi=MAX_SECONDS)
        declare(self, "advance_on_critique", True, "end the critique window as soon as the critique arrives")
        declare(self, "critique_grace", teaching.GRACE,
                "seconds after a decision's window closed that a critique naming its step is still taken (a "
                "person's answer begun just before the next decision appeared; irldc_core.teaching); the "
                "decision's record waits that long", lo=0.0, hi=MAX_SECONDS)
        declare(self, "step_period", 0.5, "minimum seconds between the starts of two decisions", lo=0.0,
                hi=MAX_SECONDS)
        declare(self, "policy_timeout", 5.0,
                "seconds to wait for a fresh policy on entering learn mode (or after a batch, sync_batch) "
                "before acting on the last one", lo=0.0, hi=600.0)
        declare(self, "sync_batch", 0,
                "after every this many of its own steps in learn mode (one of them critiqued), wait for the "
                "estimator's next irldc/policy, at most policy_timeout, before deciding again: ALGORITHM.md §6's "
                "loop, each batch acted on the fit of the batches before it. Set it to the estimator's batch "
                "(batch_mode: steps) when a simulated teacher answers faster than the estimator fits; "
                "0 never waits (a robot taught by a person acts on the latest policy)", lo=0, hi=100000)
        self.wait_for_estimator = declare(
            self, "wait_for_estimator", True,
            "hold irldc/experience records, and refuse demonstrations, until the estimator (the node publishing "
            "irldc/policy) reads irldc/experience: a record sent before it is matched is lost to it (DDS drops it), "
            "even when a teacher or recorder already reads. false: send once any reader is matched (no estimator "
            "in the graph, e.g. recording for an offline re-estimate)", read_only=True)
        self.episode_length = declare(self, "episode_length", 50, "steps before an episode restarts",
                                      lo=1, hi=100000, read_only=True)
        seed = declare(self, "seed", -1, "random seed; -1 for a fresh one", lo=-1, hi=2**31 - 1, read_only=True)
        self.first_step = declare(self, "first_step", 0, "step id of the first record at least (steps strictly "
                                  "increase; the estimator's session may ask for a later one: irldc/session next_step)",
                                  lo=0, hi=2**31 - 1, read_only=True)
        tick = declare(self, "tick", 0.01, "seconds between polls of the body and the critique window",
                       lo=0.001, hi=1.0, read_only=True)
        respawn = declare(self, "respawn_service", "",
                          "epuck: std_srvs/Trigger that puts the robot on a start state at each episode start "
                          "(the simulator's sim/respawn); empty: episodes start where the robot stands",
                          read_only=True)
        guard_choices(self, {"exploration": EXPLORATION})

        self.steady = SteadyTime(self.get_logger().warning)
        self.world = load_world(self.domain_file)
        self.rng = np.random.default_rng(None if seed < 0 else seed)
        options = {"respawn_service": respawn} if self.domain_mode == "epuck" else {}
        self.body = make_body(self.domain_mode, self.world, self, self.rng, **options)
        self.n, self.k = self.world.n_states, self.world.n_actions

        self.mode = self.get_parameter("mode").value
        self.pi = None
        self.awaiting_policy_since = None
        self.policies = 0                # irldc/policy messages received
        self.batch = BatchSync()         # sync_batch: the batch being acted on
        self.pending: Optional[Pending] = None
        self.windows = self.critique_windows()   # the decisions that may still take a critique (irldc_core.teaching)
        self.next_step = self.first_step
        self.last_start = None
        self.t = 0
        self.warned_no_policy = False
        self.waiting_said = None         # when the teachers were last told the learner waits for a policy
        self.said_used_up = False        # the step numbering ran out (said once)
        self.query = None                # the latest irldc/query table (active exploration)
        self.query_info = None           # its information table I_w, recovered when budget mode needs it
        self.query_sub = None            # subscribed once exploration is active
        self.query_due_since = None      # a new fit's policy came; its query table follows
        self.warned_query = False
        self.published_state = None
        self.mode_change = None          # a mode change still to be told on irldc/experience
        self.diag_warned_publish = False
        self.outbox = []                 # experience records DDS refused, in order
        self.warned_no_reader = False
        self.estimator_reads = not self.wait_for_estimator      # checked anew at each irldc/session
        self.sent = deque(maxlen=KEPT_RECORDS)   # the six fields of each record published in this session
        self.again = deque()             # records asked for again, still to send on irldc/experience_again
        self.session_id = None           # irldc/session's id, once read
        self.asked = None                # (first, last) steps of the records last sent again

        self.diag = Diagnostics(self, hardware_id=self.world.name)
        self.pub_state = topics.publisher(self, topics.STATE)
        self.pub_decision = topics.publisher(self, topics.DECISION)
        self.pub_request = topics.publisher(self, topics.CRITIQUE_REQUEST)
        self.pub_experience = topics.publisher(self, topics.EXPERIENCE)
        self.pub_again = topics.publisher(self, topics.EXPERIENCE_AGAIN)
        self.pub_cmd_vel = topics.publisher(self, topics.CMD_VEL)
        self.pub_events = topics.publisher(self, topics.LEARNER_EVENTS)
        topics.subscription(self, topics.MODE, self.on_mode)
        topics.subscription(self, topics.TEACHER_ACTION, self.on_teacher_action)
        topics.subscription(self, topics.POLICY, self.on_policy)
        topics.subscription(self, topics.CRITIQUE, self.on_critique)
        topics.subscription(self, topics.SESSION, self.on_session)
        if self.get_parameter("exploration").value == "active":     # the estimator publishes it for subscribers
            self.query_sub = topics.subscription(self, topics.QUERY, self.on_query)
        self.timer = self.create_timer(tick, self.on_tick)

        for key in ("decisions", "critiques requested", "demonstrations", "critiques good", "critiques bad",
                    "experience published"):
            self.diag.set(key, 0)
        self.diag.set("mode", self.mode)
        self.state = self.body.reset()
        self.publish_state()
        self.get_logger().info(f"learner on {self.world.name} ({self.n} states, {self.k} actions), "
                               f"mode {self.mode}, {self.get_parameter('exploration').value} exploration")

    # ------------------------------------------------------------ subscriptions
    def on_mode(self, msg):
        try:
            mode = m.unpack_mode(msg)
        except m.MessageError as exc:
            self.diag.reject(topics.MODE.name, exc)
            return
        if mode == self.mode:
            return
        self.get_logger().info(f"mode {self.mode} -> {mode}")
        self.mode = mode
        self.mode_change = mode
        self.diag.set("mode", mode)
        if mode == m.LEARN:
            self.awaiting_policy_since = self.now()
            self.batch = BatchSync()     # the estimator's batches count from its update at this change
        if mode != m.LEARN:
            # no grace now; a window still open takes the critique in flight (it goes before the mode change)
            self.windows.end_graces(self.now())
        if mode in (m.PAUSE, m.SATISFIED):
            self.body.stop()
            self.try_publish(self.pub_cmd_vel, Twist())
            if self.pending is not None and self.pending.next_state is None:
                self.interrupted(self.pending)
        self.on_tick()                   # tell the change now if nothing is running

    def on_teacher_action(self, msg):
        try:
            action = m.unpack_action(msg, self.k)
        except m.MessageError as exc:
            self.diag.reject(topics.TEACHER_ACTION.name, exc)
            return
        if teaching.mode_refusal("action", self.mode):
            self.refuse_action(action, m.MessageError("wrong_mode", f"{topics.TEACHER_ACTION.name}: action {action} "
                                                      f"ignored in mode {self.mode} (demonstrate mode only)"))
            return
        if self.steps_used_up():
            self.refuse_action(action, m.MessageError("no_steps", f"{topics.TEACHER_ACTION.name}: action {action} "
                                                      f"ignored, step {self.next_step} is past int32"))
            return
        if self.pending is not None:
            self.refuse_action(action, m.MessageError("busy", f"{topics.TEACHER_ACTION.name}: action {action} "
                                                      "ignored, the previous action is still executing"))
            return
        if self.body.state() is None:
            self.refuse_action(action, m.MessageError("no_state", f"{topics.TEACHER_ACTION.name}: action {action} "
                                                      "ignored, the robot is not localised"))
            return
        if not self.estimator_reading():
            # the record of this step could not reach the estimator: the teacher sends it again (its resend)
            self.refuse_action(action, m.MessageError("no_estimator", f"{topics.TEACHER_ACTION.name}: action "
                                                      f"{action} ignored, the estimator does not read "
                                                      f"{topics.EXPERIENCE.name} yet"))
            return
        self.event("verdict", input="action", action=action, reason="accepted",
                   words=f"demonstrating: {self.world.spec.actions[action].replace('_', ' ')}")
        self.start(action, m.DEMONSTRATION)

    def refuse_action(self, action, exc):
        self.diag.reject(topics.TEACHER_ACTION.name, exc)
        self.event("verdict", input="action", action=action, reason=exc.reason,
                   words=teaching.refusal_words(exc.reason, mode=self.mode, what="action"))

    def on_session(self, msg):
        """The estimator's session: continue at its ``next_step`` (README, "Additions to the contract")."""
        try:
            header = m.validate_session_record(json.loads(msg.data))
        except (ValueError, RecursionError) as exc:
            self.diag.reject(topics.SESSION.name, m.MessageError("bad_value", f"{topics.SESSION.name}: {exc}"))
            return
        step = header.get("next_step")
        step = step if isinstance(step, int) and not isinstance(step, bool) else None
        sid = header.get("id")
        known = sid == self.session_id   # the first one read is not known: it asks only when it sees a gap
        if header.get("refresh") is True and known:
            # the latched session kept current: continue after it, ask nothing (README, "A learner restarted")
            if step is not None and self.next_step < step <= m.INT32_MAX and not (self.sent and step <= self.sent[-1][0]):
                self.get_logger().warning(f"the estimator's session {sid} is at step {step}: continuing there "
                                          f"(steps {self.next_step}..{step - 1} are taken by an earlier learner)")
                self.next_step = step
            return
        if not known and self.session_id is not None:
            self.sent.clear()            # another session: the old one's records are in the old one's log
            self.again.clear()
        self.session_id = sid
        if self.wait_for_estimator:
            self.estimator_reads = False  # a (re)started estimator: send once its reader is matched, checked anew
        if known and step is not None and self.sent and step <= self.sent[-1][0]:
            # the estimator lacks what it was sent from ``step`` on (it was down, or restarted from its log):
            # those records go again, in order (README, "The estimator restarted mid-session")
            again = [m.pack_experience_fields(r) for r in self.sent if r[0] >= step]
            if self.asked is None or not self.asked[0] <= step <= self.asked[1]:     # one line per gap
                self.get_logger().warning(f"the estimator of session {sid} lacks the records from step {step}: "
                                          f"sending {len(again)} again on {topics.EXPERIENCE_AGAIN.name}"
                                          + ("" if len(self.sent) < KEPT_RECORDS or self.sent[0][0] <= step else
                                             f" (steps before {self.sent[0][0]} are no longer kept)"))
                self.asked = (step, self.sent[-1][0])
            self.again = deque(again)
            self.send_again()
        if step is not None and self.next_step < step <= m.INT32_MAX:
            self.get_logger().info(f"continuing session {sid} at step {step}")
            self.next_step = step
        self.diag.set("session", sid)

    def on_policy(self, msg):
        try:
            self.pi = m.unpack_policy(msg, self.n, self.k)
        except m.MessageError as exc:
            self.diag.reject(topics.POLICY.name, exc)
            return
        self.awaiting_policy_since = None
        self.policies += 1
        self.diag.count("policies received")
        if self.query_sub is not None:
            self.query_due_since = self.now()

    def on_query(self, msg):
        try:
            self.query = m.unpack_query(msg, self.n, self.k)
        except m.MessageError as exc:
            self.diag.reject(topics.QUERY.name, exc)
            return
        self.query_info = None
        self.query_due_since = None
        self.diag.count("query tables received")

    def on_critique(self, msg):
        try:
            c = m.unpack_critique(msg)
        except m.MessageError as exc:
            self.diag.reject(topics.CRITIQUE.name, exc)
            return
        self.tune_windows()
        verdict = self.windows.answer(c.step, c.value, self.now())
        if not verdict.accepted and verdict.reason in ("late", "unknown_step", "no_decision") and \
                teaching.mode_refusal("critique", self.mode):
            verdict = teaching.Verdict(c.step, c.value, "wrong_mode")       # out of learn mode, says that
        words = (verdict.words() if verdict.reason != "wrong_mode"
                 else teaching.refusal_words("wrong_mode", mode=self.mode, what="critique"))
        self.event("verdict", input="critique", step=verdict.step, value=c.value, reason=verdict.reason, words=words)
        if not verdict.accepted:
            self.diag.reject(topics.CRITIQUE.name, m.MessageError(
                verdict.reason, f"{topics.CRITIQUE.name}: step {c.step}: {words}"))
            return
        self.diag.count("critiques good" if c.value == m.GOOD else "critiques bad")
        self.on_tick()

    def critique_windows(self):
        return teaching.CritiqueWindows(window=self.get_parameter("critique_window").value,
                                        grace=self.get_parameter("critique_grace").value,
                                        advance=self.get_parameter("advance_on_critique").value)

    def tune_windows(self):
        """The window parameters as set now (they may change at run time; the open decisions keep theirs)."""
        w = self.windows
        w.window = self.get_parameter("critique_window").value
        w.grace = self.get_parameter("critique_grace").value
        w.advance = self.get_parameter("advance_on_critique").value

    def event(self, kind, **fields):
        """A word for the teachers on irldc/learner_events (README, "Additions to the contract")."""
        self.try_publish(self.pub_events, m.pack_learner_event(kind, **fields))

    # ------------------------------------------------------------ the step machine
    def on_tick(self):
        self.flush()
        self.send_again()
        self.release()
        p = self.pending
        if p is not None:
            if p.next_state is None:
                p.next_state = self.body.poll()
                if p.next_state is None:
                    return
            # the window stays open until it ends, or — advance_on_critique — until the critique came
            if p.source == m.OWN and self.windows.waiting(p.step, self.now()):
                return
            self.finish(p)
            return
        self.tell_mode_change()
        s = self.body.state()
        if s is not None and s != self.published_state:
            self.publish_state()       # localised at last, or again after a loss
        if self.mode == m.LEARN:
            self.maybe_decide()

    def release(self):
        """Send the records of the decisions whose critique can no longer change, in step order."""
        for step, critique, e in self.windows.due(self.now()):
            self.send(m.pack_experience(e._replace(critique=critique)))
            self.diag.count("experience published")
            self.event("closed", step=step, critique=critique)
            if self.batch.step(critique != m.NO_CRITIQUE, self.get_parameter("sync_batch").value,
                               self.policies, self.now()):
                self.diag.count("batch waits")

    def steps_used_up(self):
        """Whether the session's step numbers (int32, ARCHITECTURE.md) are used up: then nothing more is
        numbered or sent (never an overflow), and the teachers are told once."""
        if self.next_step <= m.INT32_MAX:
            return False
        if not self.said_used_up:
            self.said_used_up = True
            self.get_logger().error(f"step {self.next_step} is past int32: nothing more is recorded in this session "
                                    f"(start a new one: {topics.RESET} on the estimator)")
            self.event("waiting", words=teaching.refusal_words("no_steps"))
        return True

    def maybe_decide(self):
        now = self.now()
        if self.steps_used_up():
            return
        if self.last_start is not None and now - self.last_start < self.get_parameter("step_period").value:
            return
        if self.pi is None:
            if not self.warned_no_policy:
                self.get_logger().warning(f"learn mode but no {topics.POLICY.name} yet: waiting for the estimator")
                self.warned_no_policy = True
            if self.waiting_said is None or now - self.waiting_said >= 5.0:       # the teachers are told too
                self.waiting_said = now
                self.event("waiting", words="waiting for the reward estimator's policy before deciding "
                                            "(is reward_estimator running?)")
            return
        if self.awaiting_policy_since is not None:
            # Entering learn mode, the estimator refits on the demonstrations: act on that policy.
            if now - self.awaiting_policy_since < self.get_parameter("policy_timeout").value:
                return
            self.get_logger().warning("no fresh policy since entering learn mode: acting on the last one")
            self.awaiting_policy_since = None
        if self.batch.waiting(self.policies):
            if now - self.batch.since < self.get_parameter("policy_timeout").value:
                return
            self.get_logger().warning(f"no {topics.POLICY.name} within policy_timeout after a batch of "
                                      f"{self.get_parameter('sync_batch').value} steps: acting on the last one")
            self.diag.count("batch waits timed out")
            self.batch.since = None
        s = self.body.state()
        if s is None:
            return
        row = self.pi[s]
        exploration = self.get_parameter("exploration").value
        # Greedy needs only the argmax of Q, which is the argmax of the Boltzmann π_θ (§2).
        q_row = row
        if exploration == "active":
            exploration, q_row = self.query_choice(s, now)
            if exploration is None:
                return
        a = choose_action(self.rng, exploration, row, q_row)
        self.start(a, m.OWN, requested=self.asks(s, a, exploration))

    def asks(self, s, a, exploration):
        """Whether the decision ``(s, a)`` asks for a critique: always, unless acting by the query table
        in budget mode (``ask_threshold`` > 0), where the rule of :func:`irldc_core.active.worth_asking`
        decides on the information recovered from that table."""
        threshold = self.get_parameter("ask_threshold").value
        if threshold <= 0 or exploration != "active":
            return True
        if self.query_info is None:
            self.query_info = active.information_from_table(self.world.mdp, self.query)
        return bool(active.worth_asking(self.query_info[s, a], threshold))

    def query_choice(self, s, now):
        """``(exploration, row)`` for active exploration: the query table's row of ``s``; ``None`` while
        the table of the latest fit is on its way (at most ``policy_timeout``); the policy while there
        is no table (an estimator without irldc/query, or before its first fit)."""
        if self.query_sub is None:           # exploration became active at run time
            self.query_sub = topics.subscription(self, topics.QUERY, self.on_query)
        if self.query_due_since is not None:
            if now - self.query_due_since < self.get_parameter("policy_timeout").value:
                return None, None
            self.query_due_since = None
        if self.query is None:
            if not self.warned_query:
                self.get_logger().warning(f"active exploration but no {topics.QUERY.name} from the estimator: "
                                          "acting by the policy (probabilistic) until one comes")
                self.warned_query = True
            return "probabilistic", self.pi[s]
        return "active", self.query[s]

    def tell_mode_change(self):
        """The pending mode change as a record of the experience stream, after every record before it."""
        self.release()
        if self.mode_change is None or self.windows.pending() or self.steps_used_up():
            return
        change = m.ModeChange(self.next_step, self.mode_change)
        self.next_step += 1
        self.mode_change = None
        self.send(m.pack_mode_change(change))
        self.diag.count("mode changes published")

    def send(self, msg):
        self.outbox.append(msg)
        self.flush()

    def flush(self):
        """Publish the kept experience records in order; what DDS refuses waits for the next tick. While
        no reader of ``irldc/experience`` is matched yet (the estimator or the recorder still being
        discovered), the records wait too: DDS drops a message no reader is matched for, and the learn
        mode change, the first record a session's estimator acts on, was lost that way under load."""
        if self.outbox and (self.pub_experience.get_subscription_count() == 0 or not self.estimator_reading()):
            if not self.warned_no_reader:
                whom = "the estimator (irldc/policy's publisher)" if self.wait_for_estimator else "a reader"
                self.get_logger().warning(f"{topics.EXPERIENCE.name}: {whom} not matched yet; keeping "
                                          f"{len(self.outbox)} record(s) until it is")
                self.warned_no_reader = True
            self.diag.set("records kept for a reader", len(self.outbox))
            return
        while self.outbox:
            try:
                self.pub_experience.publish(self.outbox[0])
            except RuntimeError as exc:          # rclpy's RCLError: "cannot publish data" under back-pressure
                self.diag.count("publish retries")
                if self.diag_warned_publish is False:
                    self.get_logger().warning(f"{topics.EXPERIENCE.name}: publish failed ({exc}); "
                                              "keeping the record and retrying")
                    self.diag_warned_publish = True
                return
            msg = self.outbox.pop(0)
            self.sent.append(tuple(msg.data))
        if self.warned_no_reader:
            self.diag.set("records kept for a reader", 0)     # a reader matched: nothing is held now

    def send_again(self):
        """The records the estimator asked for again, in order, once its reader of irldc/experience_again is
        matched (DDS would drop them before)."""
        if not self.again or not topics.read_by_publisher_of(self, self.pub_again, topics.EXPERIENCE_AGAIN,
                                                             topics.POLICY):
            return
        while self.again:
            try:
                self.pub_again.publish(self.again[0])
            except RuntimeError:                 # back-pressure: the rest on the next tick
                self.diag.count("publish retries")
                return
            self.again.popleft()
            self.diag.count("records sent again")

    def estimator_reading(self):
        """wait_for_estimator: whether the estimator's reader of irldc/experience is matched. Once it is,
        it stays so until the next irldc/session (a restarted estimator, or one asking for records it
        lacks: :meth:`on_session`), after which it is checked again before anything more is sent."""
        # and its session heard (when one is published): a learner started mid-session numbers on from there
        heard = self.session_id is not None or self.count_publishers(self.resolve_topic_name(topics.SESSION.name)) == 0
        if not self.estimator_reads and heard and topics.read_by_publisher_of(
                self, self.pub_experience, topics.EXPERIENCE, topics.POLICY):
            self.estimator_reads = True
            self.get_logger().info(f"the estimator reads {topics.EXPERIENCE.name}"
                                   + (f"; sending the {len(self.outbox)} record(s) kept" if self.outbox else ""))
        return self.estimator_reads

    def try_publish(self, publisher, msg):
        """A decision or state: DDS refusing it (back-pressure) is counted, not fatal; the next one follows."""
        try:
            publisher.publish(msg)
        except RuntimeError:                     # rclpy's RCLError
            self.diag.count(f"publish failures {publisher.topic_name}")

    def start(self, action, source, requested=True):
        self.tell_mode_change()
        s = self.body.state()
        step = self.next_step
        self.next_step += 1
        self.pending = Pending(step, s, int(action), source, self.now())
        self.last_start = self.pending.started
        if source == m.OWN:
            if self.budget_mode():           # said before the decision it is about
                self.try_publish(self.pub_request, m.pack_critique_request(m.CritiqueRequest(step, requested)))
            self.tune_windows()
            self.windows.open(step, self.pending.started, asks=requested)
            self.try_publish(self.pub_decision, m.pack_decision(m.Decision(step, s, int(action))))
            if requested:
                self.event("window", step=step, window=self.windows.window, grace=self.windows.grace)
            self.diag.count("decisions")
            if requested:
                self.diag.count("critiques requested")
        else:
            self.diag.count("demonstrations")
        self.body.execute(action)
        self.on_tick()

    def budget_mode(self):
        """Active critiques asked only where they matter (README, "Active critiques")."""
        return self.get_parameter("exploration").value == "active" and self.get_parameter("ask_threshold").value > 0

    def interrupted(self, p):
        """The running action stopped by pause/satisfied: it ends where the robot stands (its start state
        while it is not localised); a decision still gets its critique window, so its record — and the
        critique in flight — goes out before the mode change."""
        here = self.body.state()
        p.next_state = p.state if here is None else here
        self.diag.count("actions interrupted")

    def finish(self, p):
        """The action is done: a demonstration's record goes out; a decision's waits in its window."""
        self.pending = None
        e = m.Experience(p.step, p.state, p.action, p.next_state, m.NO_CRITIQUE, p.source)
        if p.source == m.OWN:
            self.windows.finish(p.step, e)
            self.release()
        else:
            self.send(m.pack_experience(e))
            self.diag.count("experience published")
        self.say_slip(p)
        self.t += 1
        terminal = self.body.is_terminal(p.next_state)
        if terminal or self.t >= self.episode_length:
            self.event("episode", step=p.step, why="goal" if terminal else "length", steps=self.t)
            self.body.reset()
            self.published_state = None      # say the start state, even if it is where the last episode ended
            self.t = 0
            self.diag.count("episodes")
        self.publish_state()

    def say_slip(self, p):
        """A grid move that ended elsewhere than its action leads (the domain's ``failure``), in words."""
        intended = getattr(self.world, "next_cell", None)
        if intended is None or p.next_state is None or p.source != m.OWN:
            return
        meant = int(intended[p.state, p.action])
        if meant != p.next_state:
            action = self.world.spec.actions[p.action].replace("_", " ")
            self.event("slip", step=p.step, action=p.action, state=p.state, next_state=int(p.next_state),
                       words=f"step {p.step}: {action} slipped: the robot went to cell "
                             f"{self.world.row_col(p.next_state)}, not {self.world.row_col(meant)} "
                             f"(moves fail {self.world.failure:.0%} of the time)")

    def publish_state(self):
        s = self.body.state()
        for key, value in getattr(self.body, "counters", {}).items():
            self.diag.set(key, value)
        if s is not None:
            self.try_publish(self.pub_state, m.pack_state(s))
            self.published_state = s
            self.diag.set("state", s)

    def now(self):
        """The node clock as a timeline that never runs back (irldc_ros_base.clock_guard): a /clock that jumps
        back neither holds the windows open nor closes them all; the jump is said."""
        return self.steady(self.get_clock().now().nanoseconds * 1e-9)

    def shutdown(self):
        self.body.stop()
        self.pub_cmd_vel.publish(Twist())
        self.windows.close_all(self.now())     # decisions done but in their grace: their records go now
        self.release()


def main(args=None):
    return run_node(Learner, args)


if __name__ == "__main__":
    sys.exit(main())
