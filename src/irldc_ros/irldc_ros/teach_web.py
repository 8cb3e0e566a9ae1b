"""The web teacher: a live teaching page in the browser, a teacher like ``teleop_key`` (docs/GUIDE.md,
"Teaching from the browser"; "Security notes" for its defaults: 127.0.0.1, Origin and Host checked, a token
on any other host).

It publishes what the person does on the teacher's topics exactly as the keyboard teacher does: the keys
are the domain registry's, every command from the page is checked by :mod:`.web_commands`, and a critique
is credited to the decision the person saw (:func:`irldc_core.teaching.meant_step`). The page shows the
world (an arena's camera through :mod:`.camera_feed`), the learned reward, the decision with its
countdown, every refusal in words and the curve of ``irldc/estimator_status``. Tornado runs in its own
thread (:mod:`.web_server`); every publish and count happens on the executor's thread. On exit it
publishes mode ``pause`` and a zero ``cmd_vel``, as teleop_key does.
"""

from __future__ import annotations

import queue
import secrets
import sys
import time
from collections import deque

import numpy as np
from geometry_msgs.msg import Twist
from rclpy.duration import Duration
from rclpy.node import Node

from irldc_core import Scorer, teaching
from irldc_core.domains.arena import planning_mdp
from irldc_core.domains import registry
from irldc_core.estimator import Parameter
from irldc_ros_base import topics
from irldc_ros_base.diagnostics import Diagnostics
from irldc_ros_base.node_main import run_node
from irldc_ros_base.params import declare_table

from . import messages as m
from .reward_map import cell_rewards
from .web_commands import WS_TOPIC, _refusal, key_map, parse_command  # noqa: F401 (the page's commands)
from .web_server import WebServer, is_loopback
from .camera_feed import CameraFeed
from .worlds import load_world

NO_PAGE_PAUSE = 3.0                # s with no page open before the robot pauses (a reload takes less)
PARAMETERS = (                     # all read-only
    Parameter("domain_file", "grid_10x10", "domain YAML file, or a shipped domain's name"),
    Parameter("host", "127.0.0.1", "address to serve the page on; any address but a loopback one requires the token"),
    Parameter("port", 8080, "TCP port of the page (0: any free port)", 0, 65535),
    Parameter("token", "", "secret the page's URL must carry (?token=...); empty: none on a loopback host, a fresh "
                           "one printed at start otherwise"),
    Parameter("camera_fps", 20.0, "most camera frames a second sent to the page", 0.5, 60.0),
    Parameter("jpeg_quality", 80, "JPEG quality of the camera frames", 10, 100),
    Parameter("transition_model", "", "§7 transition model to score θ on (as the estimator plans); empty: nominal"),
    Parameter("max_message_bytes", 4096, "longest websocket message accepted from the page", 64, 1 << 20),
    Parameter("idle_timeout", 10.0, "seconds a connection may stay idle (headers, body, an unanswered websocket "
                                    "ping) before it is closed", 1.0, 3600.0),
    Parameter("results_dir", "", "where the session writes its results (irldc-session sets it): the page says so "
                                 "when the session ends"),
)


# ---------------------------------------------------------------- the node
class TeachWeb(Node):
    prog = "teach_web"

    def __init__(self, **kwargs):
        super().__init__("teach_web", **kwargs)
        p = declare_table(self, PARAMETERS, read_only=True)
        host, port, token, idle_timeout = p["host"], p["port"], p["token"], p["idle_timeout"]
        self.camera_fps, self.jpeg_quality = p["camera_fps"], p["jpeg_quality"]
        self.max_message_bytes, self.results_dir = p["max_message_bytes"], p["results_dir"]
        domain_file, transition_model = p["domain_file"], p["transition_model"]
        self.world = load_world(domain_file)
        self.spec = self.world.spec
        self.kind = registry.kind(self.spec)
        self.n, self.k = self.world.n_states, self.world.n_actions
        self.hw = None if self.kind.cells else self.world       # a road (the highway), not a map of cells
        self.scorer = None
        if self.world.true_theta is not None:
            self.scorer = Scorer(planning_mdp(self.world, transition_model), self.world.true_theta)
        if not is_loopback(host) and not token:
            token = secrets.token_urlsafe(16)

        self.diag = Diagnostics(self, hardware_id=self.world.name)
        for key in ("pages connected", "critiques", "demonstrations", "mode changes", "camera frames sent",
                    "websocket refused"):
            self.diag.set(key, 0)
        self.pub_mode = topics.publisher(self, topics.MODE)
        self.pub_action = topics.publisher(self, topics.TEACHER_ACTION)
        self.pub_critique = topics.publisher(self, topics.CRITIQUE)
        self.pub_cmd_vel = topics.publisher(self, topics.CMD_VEL)

        self.inbound = queue.SimpleQueue()
        self.guard = self.create_guard_condition(self.on_inbound)
        self.web = WebServer(host=host, port=port, token=token, inbound=self.inbound, wake=self.guard.trigger,
                             max_message_bytes=self.max_message_bytes, idle_timeout=idle_timeout)
        self.recent_steps = deque(maxlen=64)
        self.requests = {}               # step → asks for a critique (irldc/critique_request, budget mode)
        self.critiqued = set()
        self.mode = None                 # irldc/mode as last heard
        self.listening = None            # whether a learner reads irldc/critique (said to the page when it changes)
        self.pages = 0                   # pages connected, as last counted
        self.no_page_since = None        # time.monotonic() when the last page closed (the robot pauses later)
        self.paused_for_no_page = False  # the robot is in the pause that pause_for_no_page made
        self.state = None
        self.pi = None
        self.theta = None
        self.curve = []
        self.estimator_updates = None
        self.web.send("config", self.config())

        topics.subscription(self, topics.DECISION, self.on_decision)
        topics.subscription(self, topics.CRITIQUE_REQUEST, self.on_critique_request)
        topics.subscription(self, topics.STATE, self.on_state)
        topics.subscription(self, topics.MODE, self.on_mode)
        topics.subscription(self, topics.REWARD, self.on_reward)
        topics.subscription(self, topics.POLICY, self.on_policy)
        topics.subscription(self, topics.ESTIMATOR_STATUS, self.on_status)
        topics.subscription(self, topics.LEARNER_EVENTS, self.on_event)
        self.create_timer(1.0, self.check_learner)
        if self.kind.camera:
            self.camera = CameraFeed(self)
        self.web.start()
        self.diag.set("url", self.web.url)
        self.diag.set("token required", bool(token))
        shown = self.web.url + (f"?token={token}" if token else "")
        # the token goes to this terminal only: the log and /rosout are readable by anyone on the domain
        self.get_logger().info(f"teaching page on {self.web.url}" + (" (the token is in the URL printed on the "
                                                                      "terminal)" if token else ""))
        print(f"teach_web: open {shown}", flush=True)
        self.diag.publish()            # where the page is, at once (tools and tests look here)

    def config(self):
        spec = self.spec
        out = {"domain": spec.name, "kind": spec.kind, "features": list(self.world.feature_names),
               "actions": [a.replace("_", " ") for a in spec.actions], "modes": list(m.MODES),
               "keys": key_map(spec.kind), "camera": self.kind.camera,
               "refusals": {what: {mode: teaching.refusal_words("wrong_mode", mode=mode, what=what)
                                   for mode in m.MODES if teaching.mode_refusal(what, mode)}
                            for what in teaching.ALLOWED},
               "reaction_ms": 1000 * teaching.REACTION,
               "curve": "normalised score" if self.scorer is not None else "log-likelihood"}
        if self.hw is not None:
            out.update(lanes=list(self.hw.lanes), speeds=list(self.hw.speed_names), window=self.hw.window)
        else:
            out.update(rows=spec.rows, cols=spec.cols,
                       cells=[[spec.cell(r, c) for c in range(spec.cols)] for r in range(spec.rows)],
                       goal=list(spec.goal))
        return out

    # ------------------------------------------------------------ from the graph
    def on_decision(self, msg):
        try:
            d = m.unpack_decision(msg, self.n, self.k)
        except m.MessageError as exc:
            self.diag.reject(topics.DECISION.name, exc)
            return
        if m.new_numbering(self.requests, d.step, self.recent_steps[-1] if self.recent_steps else None):
            self.recent_steps.clear()           # the learner restarted: the old decisions are not its
            self.critiqued.clear()              # ... nor their answers
        self.recent_steps.append(d.step)
        self.web.send("decision", {"step": d.step, "state": d.state, "action": d.action,
                                   "words": self.world.describe(d.state, d.action), "view": self.world.view(d.state),
                                   "greedy": self.greedy(d.state), "asking": self.requests.get(d.step),
                                   "budget": bool(self.requests)})

    def on_critique_request(self, msg):
        """Budget mode: whether a decision asks (usually before it, else the page updates the shown one)."""
        r = m.take_request(self.requests, msg, self.diag, topics.CRITIQUE_REQUEST.name)
        if r is None:
            return
        self.web.send("request", {"step": r.step, "asking": r.requested, "budget": True})

    def on_state(self, msg):
        try:
            self.state = m.unpack_state(msg, self.n)
        except m.MessageError as exc:
            self.diag.reject(topics.STATE.name, exc)
            return
        self.web.send("state", {"state": self.state, "words": self.world.describe(self.state),
                                "view": self.world.view(self.state), "greedy": self.greedy(self.state)})

    def on_mode(self, msg):
        try:
            mode = m.unpack_mode(msg)
        except m.MessageError as exc:
            self.diag.reject(topics.MODE.name, exc)
            return
        self.diag.set("mode", mode)
        self.mode = mode
        # a word kept for the next page applied to the mode before (but "paused while no page was open" is
        # about this very pause)
        self.paused_for_no_page = self.paused_for_no_page and mode == m.PAUSE
        if not self.paused_for_no_page:
            self.web.forget("notice")
        self.web.send("mode", {"mode": mode})

    def on_event(self, msg):
        """The learner's word (a window, a verdict, a closed step, an episode's end, a slip), for the page."""
        e = m.take_learner_event(msg, self.diag, topics.LEARNER_EVENTS.name)
        if e is None:
            return
        if e["event"] == "verdict" and e["input"] == "critique" and e["reason"] != "accepted":
            self.diag.count(f"critiques refused by the learner {e['reason']}")
        self.web.send("event", e, keep=False)

    def check_learner(self):
        """Tell the page whether a learner reads the critiques (none: what it sends goes nowhere); pause the
        robot once no page has been open for NO_PAGE_PAUSE s."""
        if self.no_page_since is not None and time.monotonic() - self.no_page_since >= NO_PAGE_PAUSE:
            self.no_page_since = None
            self.pause_for_no_page()
        listening = self.pub_critique.get_subscription_count() > 0
        if listening != self.listening:
            self.listening = listening
            self.web.send("learner", {"listening": listening})

    def on_reward(self, msg):
        try:
            self.theta = m.unpack_reward(msg, self.world.feature_names)
        except m.MessageError as exc:
            self.diag.reject(topics.REWARD.name, exc)
            return
        self.send_estimate()

    def on_policy(self, msg):
        try:
            self.pi = m.unpack_policy(msg, self.n, self.k)
        except m.MessageError as exc:
            self.diag.reject(topics.POLICY.name, exc)
            return
        self.send_estimate()

    def greedy(self, state):
        return None if self.pi is None else int(np.argmax(self.pi[int(state)]))

    def send_estimate(self):
        """θ, the reward per cell and the greedy moves: one message, redrawn by the page."""
        if self.theta is None:
            return
        out = {"theta": [float(v) for v in self.theta]}
        if self.hw is None:
            out["cells"] = cell_rewards(self.world, self.theta).tolist()
            if self.pi is not None and np.ptp(self.pi, axis=1).max() > 1e-9:     # uniform: no move preferred yet
                out["moves"] = self.greedy_moves(np.argmax(self.pi, axis=1)).tolist()
        if self.state is not None:
            out["greedy"] = self.greedy(self.state)
        self.diag.count("estimates shown")
        self.web.send("estimate", out)

    def greedy_moves(self, policy):
        """``(rows, cols)`` the cell each cell's greedy move leads to (the world's rule: arena through rotations)."""
        return self.world.greedy_moves(policy)

    def on_status(self, msg):
        """The estimator's irldc/estimator_status: the counts, and a point of the curve at each new fit."""
        try:
            status = m.unpack_estimator_status(msg, len(self.world.feature_names))
        except m.MessageError as exc:
            self.diag.reject(topics.ESTIMATOR_STATUS.name, exc)
            return
        out = {k: status[k] for k in ("records", "critiques", "updates")}
        if status["log_likelihood"] is not None:
            out["log_likelihood"] = status["log_likelihood"]
        if status["updates"] != self.estimator_updates:
            self.estimator_updates = status["updates"]
            if status["updates"] > 0:
                y = (float(self.scorer.normalised(np.array(status["theta"]))) if self.scorer is not None
                     else out.get("log_likelihood"))
                if y is not None:
                    self.curve.append([status["critiques"], y])
        out["curve"] = self.curve
        self.web.send("progress", out)

    # ------------------------------------------------------------ from the page (executor thread)
    def on_inbound(self):
        messages = False
        while True:
            try:
                item = self.inbound.get_nowait()
            except queue.Empty:
                break
            if item[0] == "messages":
                messages = True
            elif item[0] == "pages":
                self.pages_changed()
            elif item[0] == "dropped":
                self.flooded(*item[1:])
            elif item[0] == "refused":
                self.diag.count("websocket refused")
                self.diag.count(f"websocket refused {item[1]}")
                self.get_logger().warning(f"refused a websocket: wrong {item[1]} (not this page)")
        if messages:
            # one round (a message of each page) per call: what arrives meanwhile joins the next round
            batch, more = self.web.take()
            for client, raw in batch:
                self.on_page_message(client, raw)
            if more:
                self.inbound.put(("messages",))
                self.guard.trigger()
        self.diag.set("pages connected", self.web.n_clients)

    def on_page_message(self, client, raw):
        try:
            cmd = parse_command(raw, self.k, max_bytes=self.max_message_bytes, known_steps=self.recent_steps,
                                requests=self.requests)
            self.apply(cmd)
        except m.MessageError as exc:
            self.diag.reject(WS_TOPIC, exc)
            if exc.reason in teaching.REFUSALS or exc.reason == "request_pending":     # to the page that sent it
                self.web.send_to(client, "refused", {"reason": exc.reason, "words": self.refusal_words(exc)})
            else:
                self.web.send_to(client, "error", {"text": str(exc)})

    def flooded(self, dropped, refused):
        """The web server's once-a-second report: messages over a connection's rate, connections refused."""
        if dropped:
            self.diag.count("websocket dropped (rate limit)", dropped)
        if refused:
            self.diag.count("connections refused (too many, or no file descriptors)", refused)
        self.get_logger().warning(f"{dropped} websocket message(s) over the rate limit dropped, {refused} "
                                  "connection(s) refused in the last second", throttle_duration_sec=10.0)

    def refusal_words(self, exc):
        if exc.reason == "request_pending":
            return "the learner has not said yet whether this decision asks: try again in a moment"
        return teaching.refusal_words(exc.reason, step=getattr(exc, "step", None), mode=self.mode or m.PAUSE,
                                      what=getattr(exc, "what", "critique"))

    def pages_changed(self):
        """The last page closed: the robot pauses a little later (a reload is not a person leaving)."""
        pages, self.pages = self.pages, self.web.n_clients
        if pages > 0 and self.pages == 0:
            self.no_page_since = time.monotonic()
        elif self.pages > 0:
            self.no_page_since = None

    def pause_for_no_page(self):
        """Nobody is watching the robot: it pauses; the page says so when one is back."""
        if self.mode in (m.LEARN, m.DEMONSTRATE):
            self.get_logger().info(f"no page is open: pausing the robot (it was in {self.mode} mode)")
            self.pub_mode.publish(m.pack_mode(m.PAUSE))
            self.pub_cmd_vel.publish(Twist())
            self.diag.count("paused with no page open")
            self.paused_for_no_page = True
            self.web.send("notice", {"text": f"paused while no page was open (it was in {self.mode} mode): "
                                             f"press {'2' if self.mode == m.LEARN else '1'} to go on",
                                     "scope": "mode"})

    def apply(self, cmd):
        """Publish what the page asked for, or refuse it as its greyed-out button would (in words)."""
        what = cmd["type"]
        if what in teaching.ALLOWED:
            reason = teaching.mode_refusal(what, self.mode or m.PAUSE)
            publisher = self.pub_critique if what == "critique" else self.pub_action
            reason = reason or (None if publisher.get_subscription_count() else "no_learner")
            if reason:
                raise _refusal(reason, what, f"{WS_TOPIC}: {what} refused in mode {self.mode}: {reason}")
        if cmd["type"] == "critique":
            step = cmd["step"]
            if step == m.LATEST and self.recent_steps:
                step = self.recent_steps[-1]
            if step == m.LATEST:
                raise _refusal("no_decision", "critique", f"{WS_TOPIC}: a critique before any decision")
            if step in self.critiqued:
                raise _refusal("duplicate", "critique", f"{WS_TOPIC}: step {step} was already critiqued", step)
            self.pub_critique.publish(m.pack_critique(m.Critique(step, cmd["value"])))
            self.critiqued.add(step)
            self.diag.count("critiques")
            self.web.send("critiqued", {"step": step, "value": cmd["value"]})
        elif cmd["type"] == "action":
            self.pub_action.publish(m.pack_action(cmd["action"]))
            self.diag.count("demonstrations")
            self.web.send("demonstrated", {"action": cmd["action"]}, keep=False)
        else:
            self.pub_mode.publish(m.pack_mode(cmd["mode"]))
            self.diag.count("mode changes")

    # ------------------------------------------------------------ exit
    def shutdown(self):
        """Pause and stop the robot (as teleop_key does), say the session ended, close the page's connections."""
        self.web.send("ended", {"results": self.results_dir})
        self.pub_mode.publish(m.pack_mode(m.PAUSE))
        self.pub_cmd_vel.publish(Twist())
        for pub in (self.pub_mode, self.pub_cmd_vel):
            pub.wait_for_all_acked(Duration(seconds=1.0))
        self.web.stop()

    def destroy_node(self):
        self.web.stop()
        super().destroy_node()


def main(args=None):
    return run_node(TeachWeb, args)


if __name__ == "__main__":
    sys.exit(main())
