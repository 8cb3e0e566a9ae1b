"""The reward estimator node: MLIRLDC on the buffered experience (ALGORITHM.md §5, §6).

A thin adapter over the core: :class:`irldc_core.estimator.Estimator` (the buffer, the update schedule
and the fit, as ``irldc-replay`` drives it), :func:`irldc_core.teaching.sessions.open_session` (this
node's log resumed, or a new session) and :class:`irldc_core.teaching.intake.Intake` (the ordered
stream, a gap held and asked for again). It validates each ``irldc/experience`` record, logs it
(fsync-ed) before it is counted, and publishes what an update gives: ``irldc/reward``,
``irldc/policy``, ``irldc/reward_map``, ``irldc/estimator_status``, diagnostics and, for an active
learner, ``irldc/query``. Updates: every ``batch`` steps or critiques, on the learner's ``learn`` or
``satisfied`` in the stream, and on ``irldc/update_reward`` (docs/GUIDE.md, "The ROS 2 node graph").
"""

from __future__ import annotations

import json
import sys
import time

import numpy as np
from rclpy.clock import Clock, ClockType
from rclpy.node import Node
from std_msgs.msg import String
from std_srvs.srv import Trigger

from irldc_core import active, soft_solve
from irldc_core.domains import registry
from irldc_core.domains.arena import planning_mdp
from irldc_core.estimator import PARAMETERS, ModeChange, StepOrderError
from irldc_core.teaching.intake import Intake
from irldc_core.teaching.sessions import NODE_PARAMETERS, open_session
from irldc_ros_base import topics
from irldc_ros_base.diagnostics import Diagnostics
from irldc_ros_base.log_levels import log_at
from irldc_ros_base.node_main import run_node
from irldc_ros_base.params import declare_table

from . import messages as m
from .publisher_tie import tied_subscription
from .reward_map import reward_map
from .worlds import file_sha256, load_world

class RewardEstimator(Node):
    prog = "reward_estimator"

    def __init__(self, **kwargs):
        super().__init__("reward_estimator", **kwargs)
        # the node's own and the Estimator's (irldc_core.estimator), with their defaults; all read-only
        self.p = p = declare_table(self, NODE_PARAMETERS + PARAMETERS, read_only=True)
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
        self.pub_status = topics.publisher(self, topics.ESTIMATOR_STATUS)     # what it holds and fitted (JSON)
        self.queries, self._warm_published = None, None    # the query tables; θ of the warm fit of the running update
        # irldc/experience is read from the publisher first taken (the learner): irldc_ros.publisher_tie
        self.tie = tied_subscription(self, topics.EXPERIENCE, self.diag, self.on_experience)
        topics.subscription(self, topics.EXPERIENCE_AGAIN, lambda msg: self.on_experience(msg, again=True))
        topics.subscription(self, topics.MODE, self.on_mode)
        # wall time, not the node's clock: the wait is for DDS, and a paused /clock must not hold records
        self.intake = Intake(lambda: self.est.next_step, lambda step: self.est.check_step(step), self.admit,
                             self.ask_again, lambda level, text: log_at(self.get_logger(), level, text),
                             p["gap_wait"], time.monotonic, topics.EXPERIENCE.name, topics.SESSION.name)
        self.create_timer(0.1, self.intake.tick, clock=Clock(clock_type=ClockType.STEADY_TIME))
        self.session_said = None        # next_step of the last irldc/session published
        self.create_timer(1.0, self.on_refresh_timer, clock=Clock(clock_type=ClockType.STEADY_TIME))
        self.create_service(Trigger, topics.UPDATE_REWARD, self.on_update_service)
        self.create_service(Trigger, topics.RESET, self.on_reset_service)
        self.estimator_params = {spec.name: p[spec.name] for spec in PARAMETERS}
        self.log = None
        self.open_session(resume=p["resume"])

    # ------------------------------------------------------------ session and log
    def open_session(self, resume, first_step=0):
        """Resume the latest log (``resume``) or start a new session at ``first_step`` (after a reset)."""
        new = {"domain": self.world.name, "domain_file": self.spec.source, "domain_sha256": self.spec.sha256,
               "parameters": dict(self.p)}
        if self.p["transition_model"]:      # irldc-replay plans on the same §7 model: it checks the file by this hash
            new["transition_model_sha256"] = file_sha256(self.p["transition_model"])
        self.session = opened = open_session(
            self.mdp, self.estimator_params, self.p["log_dir"], self.get_fully_qualified_name(), new, resume=resume,
            first_step=first_step, on_warm_fit=self.publish_warm if self.p["publish_warm"] else None)
        for level, text in opened.lines:
            log_at(self.get_logger(), level, text)
        self.est, self.log, self.header = opened.est, opened.log, opened.header
        self.intake.start(resumed=opened.resumed)
        self.publish_session()
        self.publish_counts()
        if not self.publish_update(self.session.catch_up()):     # the crash came between a record and its update
            self.publish_estimate(soft_solve(self.mdp, self.est.theta, self.p["beta"], jacobian=False).pi)

    def publish_session(self, refresh=False):
        """``irldc/session`` with the first step this session still lacks: on start, and to ask for records after a
        gap; ``refresh``: only the latched value kept current, asking for nothing (docs/GUIDE.md, "A learner
        started again mid-session")."""
        record = dict(self.header, next_step=self.est.next_step, **({"refresh": True} if refresh else {}))
        self.pub_session.publish(String(data=json.dumps(record)))
        self.session_said = self.est.next_step

    def ask_again(self):
        self.diag.count("requests for missing records")
        self.publish_session()

    def on_refresh_timer(self):
        """Once a second, the latched irldc/session follows the records taken (never while asking for some)."""
        if self.est.next_step != self.session_said and self.intake.quiet:
            self.publish_session(refresh=True)

    def publish_counts(self):
        self.diag.set_all(dict(self.est.counts, session=self.header["id"], updates=self.est.updates,
                               theta=",".join(f"{v:.6g}" for v in self.est.theta),
                               **{"next step": self.est.next_step, "records held": len(self.intake.held)}))
        self.pub_status.publish(m.pack_estimator_status(**self.session.status()))

    # ------------------------------------------------------------ callbacks
    def on_experience(self, msg, again=False):
        name = (topics.EXPERIENCE_AGAIN if again else topics.EXPERIENCE).name
        try:
            e = m.unpack_experience(msg, self.n, self.k, mode_changes=True, topic=name)
            if self.intake.offer(e, again=again) == "repeated":
                self.diag.count("records repeated")
            self.diag.set("records held", len(self.intake.held))       # a record held, or the records it let follow
        except m.MessageError as exc:
            self.diag.reject(name, exc)
        except StepOrderError as exc:
            self.diag.reject(name, m.MessageError("unknown_step", f"{name}: {exc}"))
            if not again and e.step < self.est.next_step:
                # a learner numbering below this session (started again): tell it where the session goes on
                self.publish_session(refresh=True)

    def admit(self, e):
        """Log a record or mode change, hand it to the Estimator and publish what it gives."""
        update, missed, lines = self.session.take(e, topics.EXPERIENCE.name)
        for level, text in lines:
            log_at(self.get_logger(), level, text)
        if missed:
            self.diag.count("records missed", missed)
        if isinstance(e, ModeChange):
            self.diag.set("learner mode", e.mode)
        self.publish_counts()
        if not self.publish_update(update) and getattr(e, "source", None) == m.OWN and e.critique != m.NO_CRITIQUE:
            self.publish_query(rebuild=False)

    def on_mode(self, msg):
        # The teacher's mode, for diagnostics: updates follow the learner's mode changes in the experience stream.
        try:
            mode = m.unpack_mode(msg)
        except m.MessageError as exc:
            self.diag.reject(topics.MODE.name, exc)
            return
        self.diag.set("mode", mode)

    def on_update_service(self, request, response):
        self.log.check()          # the final request: a log deleted since its last line is restored, and said
        self.publish_update(self.session.update("service request"))
        response.success = True
        response.message = json.dumps(self.session.summary(self.world.feature_names))
        return response

    def on_reset_service(self, request, response):
        self.intake.drain()                           # records sent before the reset end the old session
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
        if not np.array_equal(fit.theta, self._warm_published):       # a restart won: its θ replaces the warm one
            self.publish_estimate(fit.solution.pi)
        self._warm_published = None
        self.publish_query(rebuild=True)
        self.diag.set_all({"last update": update.reason, "solve seconds": float(fit.seconds),
                           "log-likelihood": float(fit.log_likelihood), "converged": bool(fit.converged),
                           "fit starts": f"{fit.starts} (best: {'warm' if fit.best_start == 0 else 'restart'})"})
        self.publish_counts()
        self.diag.publish()
        pairs, critiques = self.est.data_sizes()
        self.get_logger().info(f"update ({update.reason}): {pairs} pairs, {critiques} critiques, "
                               f"L = {fit.log_likelihood:.3f}, {fit.seconds:.3f} s")
        return True

    def publish_warm(self, update):
        """The warm start's optimum, before the restarts run (not logged: the log holds each update's final θ);
        :meth:`publish_update` publishes again only if a restart finds a better optimum."""
        self.publish_estimate(update.fit.solution.pi, update.fit.theta, through=self.est.next_step - 1)
        self._warm_published = np.array(update.fit.theta, dtype=float)
        self.diag.count("warm estimates published")

    def publish_query(self, rebuild):
        """``irldc/query``: the last fit's table U (its draws reweighted by the critiques since) and I_w, stamped."""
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
                self.get_logger().info(doubt.words())
        q = self.queries
        q.observe(self.est.data()[1][self.est.fitted_data[1]:])           # the critiques since the fit
        self.pub_query.publish(m.pack_query(q.table, q.info, self.session.fitted_through))
        self.diag.count("query tables published")

    def publish_estimate(self, pi, theta=None, through=None):
        """θ and π, π stamped with the last step its fit covers (``through``: a warm fit's; else the session's)."""
        theta = self.est.theta if theta is None else theta
        # θ before π: a scripted teacher judges the new θ before the learner can act on its policy (a
        # decision critiqued in between goes into the session's final refit after the teacher is satisfied)
        self.pub_reward.publish(m.pack_reward(theta, self.world.feature_names))
        self.pub_policy.publish(m.pack_policy(pi, self.session.fitted_through if through is None else through))
        if registry.kind(self.world.spec).cells:      # a map of cells (grid, arena); the highway has none
            self.pub_map.publish(reward_map(self.world, theta, frame_id=self.p["frame_id"], cell=self.cell,
                                            stamp=self.get_clock().now().to_msg()))

    def shutdown(self):
        held = self.intake.held_steps()
        if held:              # not logged: the log ends before the gap, and the learner sends them again
            self.get_logger().warning(f"{len(held)} record(s) after a gap not logged (steps {held[0]}–{held[-1]}): "
                                      "a resumed session asks the learner for them again")
        if self.log is not None:
            self.log.close()


def main(args=None):
    return run_node(RewardEstimator, args)


if __name__ == "__main__":
    sys.exit(main())
