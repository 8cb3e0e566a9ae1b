"""The reward estimator node: MLIRLDC on the buffered experience (ALGORITHM.md §5, §6).

Every valid ``irldc/experience`` record is appended to the session log
(:mod:`irldc_ros.experience_log`, fsync-ed) before it is counted; on start
the latest session log in ``log_dir`` is reloaded (``resume``). Demonstrations
(``source 0``) are ``D_T``; the learner's critiqued steps are ``D_L`` and
``F``. MLIRLDC (:func:`irldc_core.mlirldc`, warm-started from the last θ) runs

- after every ``batch`` learner steps (``batch_mode: steps``) or critiques
  (``batch_mode: critiques``),
- when the mode becomes ``learn`` or ``satisfied`` and there is new experience,
- on the ``irldc/update_reward`` service (std_srvs/Trigger; the reply's
  message is JSON with records, critiques, θ and the log-likelihood),

and publishes ``irldc/reward`` (θ), ``irldc/policy`` (the Boltzmann π_θ of the
fit, §2), ``irldc/reward_map`` and diagnostics. ``irldc/reset`` starts a new
session (a new log, θ = 0). ``irldc/session`` carries the session as JSON.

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

import numpy as np
from rclpy.node import Node
from std_msgs.msg import String
from std_srvs.srv import Trigger

from irldc_core import mlirldc, soft_solve

from . import experience_log as xlog
from . import messages as m
from . import topics
from .bodies import file_sha256, load_world, planning_mdp
from .diagnostics import Diagnostics
from .params import declare
from .reward_map import reward_map
from .runner import run_node

BATCH_MODES = ("steps", "critiques")


class RewardEstimator(Node):
    prog = "reward_estimator"

    def __init__(self, **kwargs):
        super().__init__("reward_estimator", **kwargs)
        p = {}
        p["domain_file"] = declare(self, "domain_file", "grid_10x10",
                                   "domain YAML file, or the name of a domain shipped with irldc_core",
                                   read_only=True)
        p["beta"] = declare(self, "beta", 5.0, "Boltzmann inverse temperature β (ALGORITHM.md §2)",
                            lo=1e-3, hi=1e3, read_only=True)
        p["epsilon"] = declare(self, "epsilon", 0.0, "assumed feedback error ε of the teacher (§4)",
                               lo=0.0, hi=0.99, read_only=True)
        p["xi"] = declare(self, "xi", 1e-3, "ξ of the teacher model (§4)", lo=1e-9, hi=1.0, read_only=True)
        p["batch_mode"] = declare(self, "batch_mode", "steps", "update after a batch of learner steps or critiques",
                                  choices=BATCH_MODES, read_only=True)
        p["batch"] = declare(self, "batch", 10, "steps or critiques per MLIRLDC update (§6)", lo=1, hi=100000,
                             read_only=True)
        p["log_dir"] = declare(self, "log_dir", "~/.ros/irldc/sessions",
                               "directory of the session logs (one JSON-lines file per session)", read_only=True)
        p["resume"] = declare(self, "resume", True, "on start, continue the latest session log in log_dir",
                              read_only=True)
        p["transition_model"] = declare(self, "transition_model", "",
                                        "§7 transition model (.npz from collect_transitions) to plan on; "
                                        "empty: the domain's nominal model", read_only=True)
        p["frame_id"] = declare(self, "frame_id", "arena", "frame of irldc/reward_map", read_only=True)
        p["max_iter"] = declare(self, "max_iter", 200, "optimiser iterations per update", lo=1, hi=100000,
                                read_only=True)
        p["settle"] = declare(self, "settle", 0.2,
                              "seconds without new experience before a mode-triggered update runs (so that the "
                              "experience still in flight when the mode changed is included)", lo=0.0, hi=60.0,
                              read_only=True)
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
        topics.subscription(self, topics.EXPERIENCE, self.on_experience)
        topics.subscription(self, topics.MODE, self.on_mode)
        self.create_service(Trigger, topics.UPDATE_REWARD, self.on_update_service)
        self.create_service(Trigger, topics.RESET, self.on_reset_service)

        self.log = None
        self.mode_update = None          # reason of a mode-triggered update waiting for the settle time
        self.last_arrival = time.monotonic()
        self.create_timer(0.05, self.on_settle_timer)
        self.open_session(resume=p["resume"])

    # ------------------------------------------------------------ session and log
    def open_session(self, resume):
        self.experience = []
        self.theta = np.zeros(self.mdp.n_features)
        self.updated_at = 0          # records at the last update
        self.updates = 0
        self.last_fit = None
        path = xlog.latest_session(self.p["log_dir"]) if resume else None
        loaded = None
        if path is not None:
            loaded = xlog.load(path)
            for w in loaded.warnings:
                self.get_logger().warning(w)
            if loaded.header.get("domain_sha256") != self.spec.sha256:
                self.get_logger().warning(f"{path}: recorded for another domain file "
                                          f"({loaded.header.get('domain_file')}): starting a new session")
                loaded = None
        if loaded is not None:
            self.log = xlog.ExperienceLog(path)
            self.header = loaded.header
            self.experience = loaded.experience
            if loaded.updates:
                last = loaded.updates[-1]
                self.theta = np.array(last.theta)
                self.updated_at = last.records
                self.updates = len(loaded.updates)
            self.get_logger().info(f"resumed {path}: {len(self.experience)} records, {self.updates} updates")
        else:
            self.header = {"id": None, "domain": self.world.name, "domain_file": self.spec.source,
                           "domain_sha256": self.spec.sha256, "parameters": dict(self.p),
                           "started": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime())}
            if self.p["transition_model"]:
                # irldc-replay plans on the same §7 model: it checks the file by this hash
                self.header["transition_model_sha256"] = file_sha256(self.p["transition_model"])
            self.log = xlog.ExperienceLog.create(self.p["log_dir"], self.header)
            self.get_logger().info(f"new session log {self.log.path}")
        self.header = dict(self.header, id=self.log.path.stem, log=str(self.log.path))
        self.last_step = max((e.step for e in self.experience), default=-1)
        self.pub_session.publish(String(data=json.dumps(self.header)))
        self.refresh_counts()
        if self.due():                # the crash came between a record and its update
            self.update("catch-up after restart")
        else:
            self.publish_estimate(soft_solve(self.mdp, self.theta, self.p["beta"], jacobian=False).pi)

    def refresh_counts(self):
        """Recount everything (after a reload); :meth:`count` keeps the counts up to date after that."""
        self.counts = dict.fromkeys(("records", "demonstrations", "learner steps", "critiques", "critiques good",
                                     "critiques bad"), 0)
        for e in self.experience:
            self.count(e)
        self.publish_counts()

    def count(self, e):
        c = self.counts
        c["records"] += 1
        c["demonstrations" if e.source == m.DEMONSTRATION else "learner steps"] += 1
        if e.source == m.OWN and e.critique != m.NONE:
            c["critiques"] += 1
            c["critiques good" if e.critique == m.GOOD else "critiques bad"] += 1

    def publish_counts(self):
        self.diag.set("session", self.header["id"])
        for key, value in self.counts.items():
            self.diag.set(key, value)
        self.diag.set("updates", self.updates)
        self.diag.set("theta", ",".join(f"{v:.6g}" for v in self.theta))

    # ------------------------------------------------------------ callbacks
    def on_experience(self, msg):
        try:
            e = m.unpack_experience(msg, self.n, self.k)
        except m.MessageError as exc:
            self.diag.reject(topics.EXPERIENCE.name, exc)
            return
        if e.step <= self.last_step:
            self.diag.reject(topics.EXPERIENCE.name, m.MessageError(
                "unknown_step", f"{topics.EXPERIENCE.name}: step {e.step} is not after the last recorded "
                f"step {self.last_step} (steps strictly increase within a session)"))
            return
        self.last_arrival = time.monotonic()
        self.log.append_experience(e)          # durable before it is counted
        self.experience.append(e)
        self.last_step = e.step
        self.count(e)
        self.publish_counts()
        if self.due():
            self.update(f"batch of {self.p['batch']} {self.p['batch_mode']}")

    def on_mode(self, msg):
        try:
            mode = m.unpack_mode(msg)
        except m.MessageError as exc:
            self.diag.reject(topics.MODE.name, exc)
            return
        self.diag.set("mode", mode)
        if mode in ("learn", "satisfied"):
            self.mode_update = f"mode {mode}"

    def on_settle_timer(self):
        # Experience and mode come from different writers, with no order between them: the update
        # a mode change asks for waits until the experience stream has been quiet for `settle` s.
        # (Steady time, not the node clock: this is about message delivery, not the robot's time.)
        if self.mode_update is None or time.monotonic() - self.last_arrival < self.p["settle"]:
            return
        reason, self.mode_update = self.mode_update, None
        if len(self.experience) > self.updated_at:
            self.update(reason)

    def on_update_service(self, request, response):
        fit = self.update("service request")
        response.success = True
        response.message = json.dumps(self.summary(fit))
        return response

    def on_reset_service(self, request, response):
        old = self.log.path
        self.log.close()
        self.open_session(resume=False)
        response.success = True
        response.message = json.dumps({"closed": str(old), "session": self.header["id"], "log": str(self.log.path)})
        self.get_logger().info(f"reset: {old} closed, new session {self.log.path}")
        return response

    # ------------------------------------------------------------ estimation
    def due(self):
        since = self.experience[self.updated_at:]
        if self.p["batch_mode"] == "steps":
            n = sum(e.source == m.OWN for e in since)
        else:
            n = sum(e.source == m.OWN and e.critique != m.NONE for e in since)
        return n >= self.p["batch"]

    def data(self):
        """``(pairs (N, 2), critiques (M, 3))``: D_T ∪ D_L and F (§6)."""
        rows = [(e.state, e.action) for e in self.experience
                if e.source == m.DEMONSTRATION or e.critique != m.NONE]
        crit = [(e.state, e.action, e.critique) for e in self.experience
                if e.source == m.OWN and e.critique != m.NONE]
        return (np.array(rows, dtype=np.int64).reshape(-1, 2), np.array(crit, dtype=np.int64).reshape(-1, 3))

    def update(self, reason):
        pairs, critiques = self.data()
        fit = mlirldc(self.mdp, pairs, critiques, self.p["beta"], self.p["epsilon"], self.theta,
                      xi=self.p["xi"], full_output=True, max_iter=self.p["max_iter"])
        self.theta = np.asarray(fit.theta, dtype=float)
        self.updated_at = len(self.experience)
        self.log.append_update(xlog.Update(self.updated_at, self.theta.tolist(), fit.log_likelihood, fit.seconds))
        self.updates += 1
        self.last_fit = fit
        self.publish_estimate(fit.solution.pi)
        self.diag.set("last update", reason)
        self.diag.set("solve seconds", float(fit.seconds))
        self.diag.set("log-likelihood", float(fit.log_likelihood))
        self.diag.set("converged", bool(fit.converged))
        self.publish_counts()
        self.diag.publish()
        self.get_logger().info(f"update ({reason}): {len(pairs)} pairs, {len(critiques)} critiques, "
                               f"L = {fit.log_likelihood:.3f}, {fit.seconds:.3f} s")
        return fit

    def publish_estimate(self, pi):
        self.pub_policy.publish(m.pack_policy(pi))
        self.pub_reward.publish(m.pack_reward(self.theta, self.world.feature_names))
        if hasattr(self.world, "rows"):        # a map of cells (grid, arena); the highway has none
            self.pub_map.publish(reward_map(self.world, self.theta, frame_id=self.p["frame_id"], cell=self.cell,
                                            stamp=self.get_clock().now().to_msg()))

    def summary(self, fit=None):
        pairs, critiques = self.data()
        out = {"session": self.header["id"], "records": len(self.experience), "pairs": len(pairs),
               "critiques": len(critiques), "updates": self.updates, "theta": self.theta.tolist(),
               "features": list(self.world.feature_names)}
        if fit is not None:
            out.update(log_likelihood=float(fit.log_likelihood), seconds=float(fit.seconds))
        return out

    def shutdown(self):
        if self.log is not None:
            self.log.close()


def main(args=None):
    return run_node(RewardEstimator, args)


if __name__ == "__main__":
    sys.exit(main())
