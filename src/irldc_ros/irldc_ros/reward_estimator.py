"""The reward estimator node: MLIRLDC on the buffered experience (ALGORITHM.md §5, §6).

A thin adapter around :class:`irldc_core.estimator.Estimator`, which holds the
buffer, the update schedule and the fit (the same object ``irldc-replay``
drives): this node validates each ``irldc/experience`` record
(:mod:`irldc_ros.messages`), appends it to the session log
(:mod:`irldc_core.experience_log`, fsync-ed) before it is counted, hands it to
the Estimator and publishes what an update gives. The experience stream is
ordered and carries the learner's mode changes (``source 2``), so MLIRLDC runs

- after every ``batch`` learner steps (``batch_mode: steps``) or critiques
  (``batch_mode: critiques``),
- when the learner's mode becomes ``learn`` or ``satisfied`` — at that point of
  the stream, so every demonstration before it is in the fit,
- on the ``irldc/update_reward`` service (std_srvs/Trigger; the reply's
  message is JSON with records, critiques, θ and the log-likelihood),

and publishes ``irldc/reward`` (θ), ``irldc/policy`` (the Boltzmann π_θ of the
fit, §2), ``irldc/reward_map`` and diagnostics. While a learner explores
actively (a subscriber to ``irldc/query``), it also publishes the query table
of :mod:`irldc_core.active` after every update and again after every critique
until the next (the critiques reweight the posterior's draws). The fit restarts from random
starts besides the warm one (``restarts``, ``seed``: a replay gives the same θ). The warm
start's optimum is published as soon as it is found, before the restarts run, so the robot
answers a critique at the cost of the plain fit; ``irldc/reward`` and ``irldc/policy`` come
again only when a restart finds a better optimum (the log holds each update's final θ).
``publish_warm: false`` publishes each update's final θ only: a simulated teacher judges every
estimate it receives, and would be satisfied by a warm answer that a restart then replaces.

Sessions: on start the latest session log in ``log_dir`` that this node (its fully qualified name, the
header's ``node``) wrote is reloaded (``resume``) and the Estimator rebuilt from it, unless another estimator
holds it or its header cannot be fitted with (then a new session; docs/GUIDE.md, "Each estimator its own log"); ``irldc/session`` (JSON) names
the session and its ``next_step``, the first step a record of it may carry, so
a learner started later continues the session instead of colliding with it
(docs/CONTRACT.md, "Additions to the contract"). ``irldc/reset`` starts a new session (a
new log, θ = 0). A record after a gap in the step numbering waits in memory
(``gap_wait``) while ``irldc/session`` is published again with the first
missing step; the learner sends those records again on ``irldc/experience_again``
(docs/GUIDE.md, "The estimator restarted mid-session"), so the log stays in step order.

It plans on the domain's nominal transition model, or — ``transition_model``,
the ``.npz`` that ``collect_transitions`` saved — on the model estimated from
the robot's logged ``(state, action, next_state)`` triplets (ALGORITHM.md §7;
:func:`irldc_core.domains.arena.load_transition_model`, which refuses a model
made for another domain file).
"""

from __future__ import annotations

import json
import sys
import time
from typing import Optional

import numpy as np
from rclpy.clock import Clock, ClockType
from rclpy.node import Node
from std_msgs.msg import String
from std_srvs.srv import Trigger

from irldc_core import active, soft_solve
from irldc_core import experience_log as xlog
from irldc_core.domains.arena import planning_mdp
from irldc_core.estimator import PARAMETERS, Estimator, ModeChange, StepOrderError
from irldc_core.domains import registry
from irldc_ros_base import topics
from irldc_ros_base.diagnostics import Diagnostics
from irldc_ros_base.node_main import run_node
from irldc_ros_base.params import declare

from . import messages as m
from .publisher_tie import PublisherTie
from .reward_map import reward_map
from .worlds import file_sha256, load_world


RESUME_ASKS = 10.0      # s a resumed session keeps asking for the records after its log's end (0.5 s apart)


class RewardEstimator(Node):
    prog = "reward_estimator"

    def __init__(self, **kwargs):
        super().__init__("reward_estimator", **kwargs)
        p = {}
        p["domain_file"] = declare(self, "domain_file", "grid_10x10",
                                   "domain YAML file, or the name of a domain shipped with irldc_core",
                                   read_only=True)
        for spec in PARAMETERS:           # the Estimator's own, with its defaults (irldc_core.estimator)
            p[spec.name] = declare(self, spec.name, spec.default, spec.description, lo=spec.lo, hi=spec.hi,
                                   choices=spec.choices or None, read_only=True)
        p["log_dir"] = declare(self, "log_dir", "~/.ros/irldc/sessions",
                               "directory of the session logs (one JSON-lines file per session)", read_only=True)
        p["resume"] = declare(self, "resume", True, "on start, continue this node's latest session log in log_dir",
                              read_only=True)
        p["transition_model"] = declare(self, "transition_model", "",
                                        "§7 transition model (.npz from collect_transitions) to plan on; "
                                        "empty: the domain's nominal model", read_only=True)
        p["frame_id"] = declare(self, "frame_id", "arena", "frame of irldc/reward_map", read_only=True)
        p["publish_warm"] = declare(self, "publish_warm", True,
                                    "publish the warm start's optimum as soon as it is found, before the restarts "
                                    "run (a person sees the robot answer at the plain fit's cost), and again if a "
                                    "restart wins; false: each update's final θ only (a simulated teacher, which "
                                    "judges every estimate it receives)", read_only=True)
        p["gap_wait"] = declare(self, "gap_wait", 2.0,
                                "seconds a record that follows a gap in the step numbering waits for the missing "
                                "ones: the estimator asks for them again (irldc/session next_step) and the "
                                "learner sends them on irldc/experience_again; then it is taken and the rest "
                                "counted as records missed. 0: take it at once", lo=0.0, hi=600.0, read_only=True)
        self.p = p
        self.world = load_world(p["domain_file"])
        self.spec = self.world.spec
        self.mdp = planning_mdp(self.world, p["transition_model"])
        self.get_logger().info(f"planning on {self.world.name} with the "
                               + (f"transition model {p['transition_model']} (§7)" if p["transition_model"]
                                  else "nominal transition model"))
        self.n, self.k = self.world.n_states, self.world.n_actions
        self.cell = self.spec.cell_size or 1.0

        self.diag = Diagnostics(self, hardware_id=self.world.name)
        self.pub_reward = topics.publisher(self, topics.REWARD)
        self.pub_policy = topics.publisher(self, topics.POLICY)
        self.pub_map = topics.publisher(self, topics.REWARD_MAP)
        self.pub_session = topics.publisher(self, topics.SESSION)
        self.pub_query = topics.publisher(self, topics.QUERY)
        self.queries = None
        self._warm_published = None     # θ of the warm fit published during the running update
        self.held = {}                  # step -> record that came after a gap, until the missing ones come
        self.gap_since = None           # monotonic time (s) of the open gap's last progress, None: no gap
        self.gap_asked = None           # monotonic time (s) the missing records were last asked for
        self.asking = False             # irldc/experience_again is read: this session has asked for records
        self.again_upto = -1            # the last step taken from irldc/experience_again
        self.pub_status = topics.publisher(self, topics.ESTIMATOR_STATUS)     # what it holds and fitted (JSON)
        self.tie = PublisherTie()       # irldc/experience is read from the publisher first taken (the learner)
        topics.subscription(self, topics.EXPERIENCE, self.on_live_experience)
        topics.subscription(self, topics.EXPERIENCE_AGAIN, lambda msg: self.on_experience(msg, again=True))
        topics.subscription(self, topics.MODE, self.on_mode)
        # wall time, not the node's clock: the wait is for DDS, and a paused /clock must not hold records
        self.create_timer(0.1, self.on_gap_timer, clock=Clock(clock_type=ClockType.STEADY_TIME))
        self.session_said = None        # next_step of the last irldc/session published
        self.create_timer(1.0, self.on_refresh_timer, clock=Clock(clock_type=ClockType.STEADY_TIME))
        self.create_service(Trigger, topics.UPDATE_REWARD, self.on_update_service)
        self.create_service(Trigger, topics.RESET, self.on_reset_service)

        self.estimator_params = {spec.name: p[spec.name] for spec in PARAMETERS}
        self.log = None
        self.open_session(resume=p["resume"])

    # ------------------------------------------------------------ session and log
    def open_session(self, resume, first_step=0):
        """Resume the latest log (``resume``) or start a new session whose steps begin at ``first_step``
        (after a reset: where the old one ended, so a learner's numbering goes on without a gap)."""
        self.est = Estimator(self.mdp, self.estimator_params,
                             on_warm_fit=self.publish_warm if self.p["publish_warm"] else None,
                             first_step=first_step)
        node = self.get_fully_qualified_name()        # this estimator's own sessions (robots share a log_dir)
        path = xlog.latest_session(self.p["log_dir"], node=node) if resume else None
        loaded = None
        if path is not None:
            loaded = xlog.load(path, n_states=self.n, n_actions=self.k, n_features=self.mdp.n_features)
            for w in loaded.warnings:
                self.get_logger().warning(w)
            refusal = self.resume_refusal(loaded.header)
            if refusal is None:
                try:
                    self.log = xlog.ExperienceLog(path)
                except xlog.LogInUse:
                    refusal = "in use by another estimator (each estimator needs its own name or log_dir)"
            if refusal is not None:
                self.get_logger().warning(f"{path}: {refusal}: starting a new session")
                loaded = None
        if loaded is not None:
            self.header = loaded.header
            recorded = m.recorded_parameters(loaded.header)
            own = {spec.name: recorded.get(spec.name, self.estimator_params[spec.name]) for spec in PARAMETERS}
            differ = {k: v for k, v in own.items() if v != self.estimator_params[k]}
            if differ:        # the session continues as it was fitted, so that its replay gives its live θ
                self.get_logger().warning(
                    f"{path}: resuming a session recorded with "
                    + ", ".join(f"{k} {v!r} (this node: {self.estimator_params[k]!r})" for k, v in differ.items())
                    + "; the session keeps its own values (irldc/reset starts a new one with this node's)")
            first = loaded.header.get("first_step", 0)
            if not (type(first) is int and 0 <= first <= m.INT32_MAX):
                self.get_logger().warning(f"{path}: first_step {first!r} is not a step number: ignored")
                self.header = {k: v for k, v in self.header.items() if k != "first_step"}   # nor published
                first = 0
            self.est = Estimator(self.mdp, own, on_warm_fit=self.est.on_warm_fit, first_step=first)
            for problem in self.est.restore(_stream(loaded.events), [(u.records, u.theta) for u in loaded.updates]):
                self.get_logger().warning(f"{path}: {problem}: skipped")
            self.get_logger().info(f"resumed {path}: {len(self.est.experience)} records, {self.est.updates} updates, "
                                   f"next step {self.est.next_step}")
        else:
            self.header = {"id": None, "node": node, "domain": self.world.name, "domain_file": self.spec.source,
                           "domain_sha256": self.spec.sha256, "parameters": dict(self.p),
                           "started": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime())}
            if first_step:
                self.header["first_step"] = int(first_step)
            if self.p["transition_model"]:
                # irldc-replay plans on the same §7 model: it checks the file by this hash
                self.header["transition_model_sha256"] = file_sha256(self.p["transition_model"])
            self.log = xlog.ExperienceLog.create(self.p["log_dir"], self.header)
            self.get_logger().info(f"new session log {self.log.path}")
        if not self.log.locked:
            self.get_logger().warning(f"{self.log.path}: its file system takes no locks: another estimator on "
                                      "this log_dir would not be kept out of it")
        self.header = dict(self.header, id=self.log.path.stem, log=str(self.log.path))
        self.header.pop("kind", None)
        # a resumed session asks for what its log lacks by saying where it ends; a new one asks only at a gap
        # (so records sent again to the session before a reset stay out of the new one)
        self.asking, self.again_upto = loaded is not None, -1
        # a resumed session asks again every 0.5 s for RESUME_ASKS s, until a record at its next step comes:
        # the learner may not have matched this estimator's readers when it read the first ask
        self.resume_asks_until = time.monotonic() + RESUME_ASKS if loaded is not None else None
        self.publish_session()
        self.gap_asked = time.monotonic()
        # irldc/estimator_status: a resumed session's fit covers what its log held; a new one nothing yet
        self.learner_mode, self.missed, self.log_likelihood = None, 0, None
        self.fitted_through = self.est.next_step - 1 if self.est.updates else -1
        self.publish_counts()
        if not self.publish_update(self.est.catch_up()):     # the crash came between a record and its update
            self.publish_estimate(soft_solve(self.mdp, self.est.theta, self.p["beta"], jacobian=False).pi)

    def publish_session(self, refresh=False):
        """``irldc/session`` with the first step this session still lacks: on start, and again to ask a
        learner for records after a gap (docs/GUIDE.md, "The estimator restarted mid-session"); ``refresh``: only
        to keep the latched value current, so a learner started later continues after the last record
        (docs/GUIDE.md, "A learner started again mid-session"): it asks for nothing."""
        record = dict(self.header, next_step=self.est.next_step)
        if refresh:
            record["refresh"] = True
        self.pub_session.publish(String(data=json.dumps(record)))
        self.session_said = self.est.next_step

    def on_refresh_timer(self):
        """Once a second, the latched irldc/session follows the records taken (never while asking for some)."""
        if self.est.next_step != self.session_said and self.gap_since is None and self.resume_asks_until is None:
            self.publish_session(refresh=True)

    def publish_counts(self):
        self.diag.set("session", self.header["id"])
        for key, value in self.est.counts.items():
            self.diag.set(key, value)
        self.diag.set("updates", self.est.updates)
        self.diag.set("next step", self.est.next_step)
        self.diag.set("theta", ",".join(f"{v:.6g}" for v in self.est.theta))
        c = self.est.counts
        self.pub_status.publish(m.pack_estimator_status(
            session=self.header["id"], mode=self.learner_mode, fitted_through=self.fitted_through,
            theta=self.est.theta, log_likelihood=self.log_likelihood,
            counts={"records": c["records"], "demonstrations": c["demonstrations"], "critiques": c["critiques"],
                    "updates": self.est.updates, "next_step": self.est.next_step, "records_missed": self.missed}))

    # ------------------------------------------------------------ callbacks
    def on_live_experience(self, msg, info):
        """``irldc/experience``: refused from any publisher but the stream's (:mod:`.publisher_tie`)."""
        retied = self.tie.retied
        if not self.tie.take(info.get("publication_sequence_number"), self.experience_publishers):
            self.diag.reject(topics.EXPERIENCE.name, m.MessageError(
                "other_publisher", f"{topics.EXPERIENCE.name}: a message from a publisher other than the one "
                f"this session's records come from ({self.tie.name or 'the first one'}, still on the graph); "
                "the learner's own record at that step is kept"))
            return
        if self.tie.retied != retied:
            self.get_logger().warning(f"{topics.EXPERIENCE.name}: records now come from a new publisher "
                                      f"({self.tie.name or 'unnamed'}): the learner started again")
        self.on_experience(msg)

    def experience_publishers(self):
        infos = self.get_publishers_info_by_topic(self.resolve_topic_name(topics.EXPERIENCE.name))
        return [(tuple(i.endpoint_gid), f"{i.node_namespace.rstrip('/')}/{i.node_name}") for i in infos]

    def on_experience(self, msg, again=False):
        name = (topics.EXPERIENCE_AGAIN if again else topics.EXPERIENCE).name
        try:
            e = m.unpack_experience(msg, self.n, self.k, mode_changes=True, topic=name)
            if again and (not self.asking or e.step < self.est.next_step or e.step in self.held):
                self.diag.count("records repeated")       # asked for twice, came live after all, or not asked for
                return
            if not again and e.step <= self.again_upto and e.step < self.est.next_step:
                self.diag.count("records repeated")       # sent again and taken, then the live copy came
                return
            if e.step in self.held:
                raise StepOrderError(f"step {e.step} again (it is held, waiting for the steps before it)")
            self.est.check_step(e.step)
        except m.MessageError as exc:
            self.diag.reject(name, exc)
            return
        except StepOrderError as exc:
            self.diag.reject(name, m.MessageError("unknown_step", f"{name}: {exc}"))
            if not again and e.step < self.est.next_step:
                # a learner numbering below this session (started again): tell it where the session goes on
                self.publish_session(refresh=True)
            return
        if e.step > self.est.next_step and (self.held or self.p["gap_wait"] > 0):
            self.hold(e)
            return
        self.admit(e)
        self.resume_asks_until = None
        if again:
            self.again_upto = e.step
        self.release()

    def hold(self, e):
        """A record after a gap: kept in memory (not yet logged) while the missing ones are asked for."""
        self.held[e.step] = e
        self.diag.set("records held", len(self.held))
        if self.gap_since is None:
            self.gap_since = time.monotonic()
            missing = min(self.held) - self.est.next_step
            self.get_logger().warning(
                f"{topics.EXPERIENCE.name}: step {min(self.held)} follows step {self.est.next_step - 1}: holding it "
                f"up to {self.p['gap_wait']:g} s and asking for the {missing} missing record(s) again "
                f"({topics.SESSION.name} next_step {self.est.next_step})")
            self.ask_again()

    def ask_again(self):
        self.gap_asked = time.monotonic()
        self.asking = True
        self.diag.count("requests for missing records")
        self.publish_session()

    def release(self):
        """Take the held records that now follow on (after a record was taken: progress, so an open gap's
        wait starts again)."""
        while self.held and min(self.held) == self.est.next_step:
            self.admit(self.held.pop(min(self.held)))
        if self.gap_since is not None:
            self.gap_since = self.gap_asked = time.monotonic()     # the fits above may have taken a while
        if self.gap_since is not None and not self.held:
            self.get_logger().info(f"{topics.EXPERIENCE.name}: the missing records came; the session's log has "
                                   f"every step to {self.est.next_step - 1}")
            self.gap_since = None
        self.diag.set("records held", len(self.held))

    def on_gap_timer(self):
        """Give a gap up after ``gap_wait`` s without progress; ask again after 0.5 s without it."""
        now = time.monotonic()
        if self.gap_since is None:
            if self.resume_asks_until is not None and now - self.gap_asked >= 0.5:
                if now < self.resume_asks_until:
                    self.ask_again()
                else:
                    self.resume_asks_until = None
            return
        if now - self.gap_since >= self.p["gap_wait"]:
            self.admit(self.held.pop(min(self.held)))     # the gap is given up: counted as records missed
            self.gap_since = None
            self.release()
            if self.held:                                 # another gap behind it: its own wait
                self.gap_since = time.monotonic()
                self.ask_again()
        elif now - self.gap_asked >= 0.5:                 # the learner's reader may not have been matched yet
            self.ask_again()

    def admit(self, e):
        """Log a record or mode change, hand it to the Estimator and publish what it gives."""
        if e.step > self.est.next_step:
            # the learner numbers every record, one after another: a jump is records this estimator never
            # received (sent before it read irldc/experience, or while it was down); they are not in its log
            missed = e.step - self.est.next_step
            self.missed += missed
            self.diag.count("records missed", missed)
            self.get_logger().warning(f"{topics.EXPERIENCE.name}: step {e.step} follows step {self.est.next_step - 1}: "
                                      f"{missed} record(s) never received (this session's θ is fitted without them)")
        if isinstance(e, ModeChange):
            self.log.append_mode(e.step, e.mode)          # durable before it acts
            self.diag.set("learner mode", e.mode)
            self.learner_mode = e.mode
            update = self.est.mode(e)
        else:
            self.log.append_experience(e)                 # durable before it is counted
            update = self.est.add(e)
        self.fitted(update)                               # the status after this record says what it fitted
        self.publish_counts()
        if not self.publish_update(update) and getattr(e, "source", None) == m.OWN and e.critique != m.NO_CRITIQUE:
            self.publish_query(rebuild=False)

    def fitted(self, update):
        """irldc/estimator_status's fit: the last step an update covers (every record taken), and its L."""
        if update is not None:
            self.fitted_through, self.log_likelihood = self.est.next_step - 1, float(update.fit.log_likelihood)

    def on_mode(self, msg):
        # The teacher's mode, for diagnostics: updates follow the learner's mode changes, which come
        # in order with the experience (a change on this topic has no order with that stream).
        try:
            mode = m.unpack_mode(msg)
        except m.MessageError as exc:
            self.diag.reject(topics.MODE.name, exc)
            return
        self.diag.set("mode", mode)

    def on_update_service(self, request, response):
        self.log.check()          # the final request: a log deleted since its last line is restored, and said
        self.publish_update(self.est.update("service request"))
        response.success = True
        response.message = json.dumps(self.summary())
        return response

    def on_reset_service(self, request, response):
        while self.held:                              # records sent before the reset end the old session
            self.admit(self.held.pop(min(self.held)))
        self.gap_since = None             # records asked for and still coming are the old session's: dropped
        old, first = self.log.path, self.est.next_step
        self.log.close()
        self.open_session(resume=False, first_step=first)
        response.success = True
        response.message = json.dumps({"closed": str(old), "session": self.header["id"], "log": str(self.log.path)})
        self.get_logger().info(f"reset: {old} closed, new session {self.log.path}")
        return response

    # ------------------------------------------------------------ estimation
    def publish_update(self, update):
        """Log and publish an :class:`irldc_core.estimator.Update` (``None``: nothing was fitted)."""
        if update is None:
            return False
        fit = update.fit
        self.log.append_update(xlog.Update(update.records, self.est.theta.tolist(), fit.log_likelihood, fit.seconds))
        if not np.array_equal(fit.theta, self._warm_published):       # a restart won: its θ replaces the warm one
            self.publish_estimate(fit.solution.pi)
        self._warm_published = None
        self.publish_query(rebuild=True)
        self.diag.set("last update", update.reason)
        self.diag.set("solve seconds", float(fit.seconds))
        self.diag.set("log-likelihood", float(fit.log_likelihood))
        self.fitted(update)
        self.diag.set("converged", bool(fit.converged))
        self.diag.set("fit starts", f"{fit.starts} (best: {'warm' if fit.best_start == 0 else 'restart'})")
        self.publish_counts()
        self.diag.publish()
        pairs, critiques = self.est.data_sizes()
        self.get_logger().info(f"update ({update.reason}): {pairs} pairs, {critiques} critiques, "
                               f"L = {fit.log_likelihood:.3f}, {fit.seconds:.3f} s")
        return True

    def publish_warm(self, update):
        """The warm start's optimum, published before the restarts run (the robot reacts to a
        critique at the cost of the plain fit); :meth:`publish_update` publishes again only if a
        restart finds a better optimum. Not logged: the log holds each update's final θ. An active
        learner waits for the query table that follows the update (at most its ``policy_timeout``)."""
        self.publish_estimate(update.fit.solution.pi, update.fit.theta)
        self._warm_published = np.array(update.fit.theta, dtype=float)
        self.diag.count("warm estimates published")

    def publish_query(self, rebuild):
        """``irldc/query``: the active-critique table of the last fit (rebuilt at each update), its
        draws reweighted by the critiques since; only while someone subscribes to it."""
        if self.pub_query.get_subscription_count() == 0 or self.est.last_fit is None:
            self.queries = None
            return
        if rebuild or self.queries is None:
            t0 = time.perf_counter()
            self.queries = active.for_estimator(self.est)
            self.diag.set("query table seconds", round(time.perf_counter() - t0, 4))
            doubt = self.queries.doubt             # step 6 of irldc_core.active (only with epsilon > 0)
            self.diag.set("doubted states", 0 if doubt is None else len(doubt.states))
            if doubt is not None:
                self.get_logger().info("doubting the critiques at state(s) " + ", ".join(
                    f"{s} (they decide {r} other states)" for s, r in zip(doubt.states.tolist(), doubt.reach.tolist()))
                    + ": a critique there again is now worth more to an active learner")
        since_fit = self.est.data()[1][self.est.fitted_data[1]:]
        self.pub_query.publish(m.pack_query(self.queries.observe(since_fit)))
        self.diag.count("query tables published")

    def publish_estimate(self, pi, theta=None):
        theta = self.est.theta if theta is None else theta
        # θ before π: a scripted teacher judges the new θ before the learner can act on its policy (a
        # decision critiqued in between goes into the session's final refit after the teacher is satisfied)
        self.pub_reward.publish(m.pack_reward(theta, self.world.feature_names))
        self.pub_policy.publish(m.pack_policy(pi))
        if registry.kind(self.world.spec).cells:      # a map of cells (grid, arena); the highway has none
            self.pub_map.publish(reward_map(self.world, theta, frame_id=self.p["frame_id"], cell=self.cell,
                                            stamp=self.get_clock().now().to_msg()))

    def resume_refusal(self, header) -> Optional[str]:
        """Why the session of a log with ``header`` cannot be resumed here (None if it can)."""
        if header.get("domain_sha256") != self.spec.sha256:
            return f"recorded for another domain file ({header.get('domain_file')})"
        try:
            # its parameters are fitted on: they must be in range (a bad first_step alone is ignored, below)
            m.validate_session_record({k: v for k, v in header.items() if k != "first_step"})
        except m.MessageError as exc:
            return f"header not usable: {str(exc).split(': ', 1)[-1]}"
        return None

    def summary(self):
        pairs, critiques = self.est.data_sizes()
        out = {"session": self.header["id"], "records": len(self.est.experience), "pairs": pairs,
               "critiques": critiques, "updates": self.est.updates, "theta": self.est.theta.tolist(),
               "features": list(self.world.feature_names), "next_step": self.est.next_step}
        fit = self.est.last_fit
        if fit is not None:
            out.update(log_likelihood=float(fit.log_likelihood), seconds=float(fit.seconds))
        return out

    def shutdown(self):
        if self.held:         # not logged: the log ends before the gap, and the learner sends them again
            self.get_logger().warning(f"{len(self.held)} record(s) after a gap not logged (steps {min(self.held)}–"
                                      f"{max(self.held)}): a resumed session asks the learner for them again")
        if self.log is not None:
            self.log.close()


def _stream(events):
    """A log's events (:attr:`irldc_core.experience_log.Loaded.events`) as the Estimator's records."""
    for ev in events:
        yield ModeChange(ev[1], ev[2]) if ev[0] == "mode" else ev[1]


def main(args=None):
    return run_node(RewardEstimator, args)


if __name__ == "__main__":
    sys.exit(main())
