"""The keyboard teacher: demonstrations and critiques from a person at a terminal.

Like ``teleop_twist_keyboard`` it shows its key table at start, keeps the
bindings as data, reads single keys from a raw (cbreak) terminal, and on exit
— ``q``, Ctrl-C or SIGTERM — always publishes mode ``pause`` and a zero
``cmd_vel`` and restores the terminal. For each ``irldc/decision`` it says in
words what the robot did (``step 7: cell (2, 3) on grass: up``), so the
person can answer ``g`` (good) or ``b`` (bad) while its window counts down.
The critique names the decision printed when the key was pressed — or the one
before it when that one appeared less than a reaction time earlier
(:func:`irldc_core.teaching.meant_step`): the person was answering what they
had read. In budget mode (active critiques asked only where they matter,
``irldc/critique_request``) the words end in "asking: g good / b bad" or "not
asking, acting on".

A key does exactly what it would do on the web page in that mode: a critique
outside learn mode, a move outside demonstrate mode, a second answer for one
decision or any key with no learner listening is not sent, and the terminal
says why in words (:func:`irldc_core.teaching.refusal_words`). The learner's
verdict on every critique and move (``irldc/learner_events``: taken, too late,
busy, …), an episode's end and a move that slipped are printed the same way.
ROS log lines go to the log file, not to this terminal.

On a highway domain (paper §5.2; ``domain_mode: highway`` on the learner) every
decision is drawn as the road — :func:`irldc_core.domains.highway_view.render_road`,
the learner's car among the traffic ahead, the action taken and, once given, the
verdict — with the same words below it, redrawn in place per decision when the
output is a terminal (``redraw``), in ANSI colour unless ``colour`` is off.
"""

from __future__ import annotations

import os
import select
import signal
import sys
import termios
import math
import threading
import time
import tty

import rclpy
from geometry_msgs.msg import Twist
from rclpy.duration import Duration
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rclpy.signals import SignalHandlerOptions

from irldc_core import teaching
from irldc_core.domains import registry
from irldc_core.domains.highway_view import render_road
from irldc_core.failures import command
from irldc_ros_base import topics
from irldc_ros_base.diagnostics import Diagnostics
from irldc_ros_base.node_main import BackgroundSpin, Stop, build_node, raise_stop
from irldc_ros_base.params import declare

from . import messages as m

CRITIQUE_KEYS = {"g": (m.GOOD, "good"), "b": (m.BAD, "bad")}
MODE_KEYS = {"1": m.DEMONSTRATE, "2": m.LEARN, " ": m.PAUSE, "s": m.SATISFIED}
QUIT_KEYS = ("q", "\x03")
CLEAR = "\x1b[H\x1b[J"           # cursor home, clear to the end: the road is redrawn in place
REMEMBERED = 1000               # answers remembered, in steps back (a second answer is not sent)
REPEAT_GAP = 0.1                # s: the same key again sooner is the terminal repeating a held key
MODE_WORDS = {m.DEMONSTRATE: "show the robot your way: the move keys drive it",
              m.LEARN: "the robot decides; answer g good or b bad for each decision",
              m.PAUSE: "the robot stands still; 1 demonstrate, 2 learn",
              m.SATISFIED: "done teaching; q quits and saves"}


def key_hint(spec):
    """One line of the keys, under the road view (which replaces the key table on screen)."""
    keys = registry.kind(spec).keys
    shown = {",": ","}
    acts = " ".join(f"{shown.get(k, k)} {spec.actions[a].replace('_', ' ')}" for k, a in keys.items())
    return f"keys: {acts} | g good, b bad | 1 demonstrate, 2 learn, space pause, s satisfied, q quit"


def key_table(spec):
    keys = registry.kind(spec).keys
    shown = {",": "',' (comma)", " ": "space"}
    lines = [f"IRLDC keyboard teacher — {spec.name} ({spec.kind})", "",
             "  demonstrate (in demonstrate mode):"]
    lines += [f"    {shown.get(k, k):<12} {spec.actions[a].replace('_', ' ')}" for k, a in keys.items()]
    lines += ["  critique the robot's last decision (in learn mode):"]
    lines += [f"    {k:<12} {word}" for k, (_, word) in CRITIQUE_KEYS.items()]
    lines += ["  mode:"]
    lines += [f"    {shown.get(k, k):<12} {mode}" for k, mode in MODE_KEYS.items()]
    lines += ["    q / Ctrl-C   quit (pauses the robot)", ""]
    return "\n".join(lines)


class TeleopKey(Node):
    prog = "teleop_key"

    def __init__(self, out=None, **kwargs):
        super().__init__("teleop_key", **kwargs)
        domain_file = declare(self, "domain_file", "grid_10x10", "domain YAML file, or a shipped domain's name",
                              read_only=True)
        self.colour = declare(self, "colour", True, "highway: ANSI colours in the road view")
        self.redraw = declare(self, "redraw", True, "highway: redraw the road in place per decision when the "
                                                    "output is a terminal (off: print each view below the last)")
        self.world = registry.load_world(domain_file)
        self.spec = self.world.spec
        self.road = not registry.kind(self.spec).cells      # a road to draw (the highway), not a map of cells
        self.n = self.world.n_states
        self.k = len(self.spec.actions)
        self.out = out or sys.stdout
        self.lock = threading.Lock()
        self.write_lock = threading.Lock()
        self.last_decision = None
        self.shown_at = None             # time.monotonic() when the last decision was printed
        self.previous_step = None        # the decision printed before it
        self.answered = {}               # step → value sent (a second answer is not sent)
        self.window = None               # (step, closes at in time.monotonic()) of the decision counting down
        self.status = ""                 # the countdown line, redrawn in place on a terminal
        self.last_key, self.last_key_at, self.said_held = None, 0.0, False
        self.mode = None
        self.diag = Diagnostics(self, hardware_id=self.spec.name)
        self.pub_mode = topics.publisher(self, topics.MODE)
        self.pub_action = topics.publisher(self, topics.TEACHER_ACTION)
        self.pub_critique = topics.publisher(self, topics.CRITIQUE)
        self.pub_cmd_vel = topics.publisher(self, topics.CMD_VEL)
        topics.subscription(self, topics.DECISION, self.on_decision)
        self.requests = {}               # step → asks for a critique (irldc/critique_request, budget mode)
        topics.subscription(self, topics.CRITIQUE_REQUEST, self.on_critique_request)
        topics.subscription(self, topics.STATE, self.on_state)
        topics.subscription(self, topics.MODE, self.on_mode)
        topics.subscription(self, topics.LEARNER_EVENTS, self.on_event)
        self.create_timer(0.25, self.count_down)

    def in_place(self):
        return hasattr(self.out, "isatty") and self.out.isatty()

    def say(self, text):
        with self.write_lock:
            clear = "\r\x1b[K" if self.status and self.in_place() else ""
            self.out.write(clear + text + "\n" + (self.status if clear else ""))
            self.out.flush()

    def set_status(self, text):
        """The countdown line, rewritten in place on a terminal (elsewhere not shown)."""
        with self.write_lock:
            if text == self.status:
                return
            self.status = text
            if self.in_place():
                self.out.write("\r\x1b[K" + text)
                self.out.flush()

    def count_down(self):
        with self.lock:
            w = self.window
        if w is None:
            return
        step, closes = w
        left = closes - time.monotonic()
        if step in self.answered or self.mode != m.LEARN:
            self.window = None
            self.set_status("")
        elif left <= 0:
            self.window = None
            self.set_status("")
            self.say(f"step {step}: time is up, no answer recorded")
        else:
            self.set_status(f"step {step}: {math.ceil(left)} s left to answer (g good / b bad)")

    def show_road(self, state, action=None, *, step=None, critique=None, words=""):
        """The highway view: the road, then ``words``, redrawn in place on a terminal."""
        lines = render_road(self.world, state, action, step=step, critique=critique, colour=self.colour,
                            title=f"IRLDC keyboard teacher — {self.spec.name}")
        lines += [words, key_hint(self.spec)]
        in_place = self.redraw and hasattr(self.out, "isatty") and self.out.isatty()
        with self.write_lock:
            self.out.write((CLEAR if in_place else "") + "\n".join(lines) + "\n")
            self.out.flush()

    def describe(self, state, action=None):
        return self.world.describe(state, action)

    # ------------------------------------------------------------ what the robot does
    def on_decision(self, msg):
        try:
            d = m.unpack_decision(msg, self.n, self.k)
        except m.MessageError as exc:
            self.diag.reject(topics.DECISION.name, exc)
            return
        with self.lock:
            last = None if self.last_decision is None else self.last_decision.step
            if m.new_numbering(self.requests, d.step, last):
                self.answered.clear()
                last = None
            self.previous_step, self.last_decision, self.shown_at = last, d, time.monotonic()
            for old in [s for s in self.answered if s < d.step - REMEMBERED]:
                del self.answered[old]
        self.window = None
        self.set_status("")              # the last decision's countdown is over
        words = f"step {d.step}: {self.describe(d.state, d.action)}   {self.asking_words(d.step)}"
        if self.road:
            self.show_road(d.state, d.action, step=d.step, words=words)
        else:
            self.say(words)

    def asking_words(self, step):
        """The hint after a decision's words: "(g good / b bad)", or in budget mode whether it asks."""
        if not self.requests:
            return "(g good / b bad)"
        asks = m.decision_asks(self.requests, step)
        if asks is None:
            return "waiting for the learner: asking or not"
        return "asking: g good / b bad" if asks else "not asking, acting on"

    def on_critique_request(self, msg):
        """Budget mode: remember whether the decision asks; said at once if its words are already out."""
        r = m.take_request(self.requests, msg, self.diag, topics.CRITIQUE_REQUEST.name)
        if r is None:
            return
        with self.lock:
            shown = self.last_decision is not None and self.last_decision.step == r.step
        if shown:
            self.say(f"step {r.step}: {self.asking_words(r.step)}")

    def on_state(self, msg):
        try:
            s = m.unpack_state(msg, self.n)
        except m.MessageError as exc:
            self.diag.reject(topics.STATE.name, exc)
            return
        if self.mode == m.DEMONSTRATE:
            if self.road:
                self.show_road(s, words=f"car at {self.describe(s)}   (j/l change lane, i/, speed)")
            else:
                self.say(f"robot at {self.describe(s)}")

    def on_mode(self, msg):
        try:
            self.mode = m.unpack_mode(msg)
        except m.MessageError as exc:
            self.diag.reject(topics.MODE.name, exc)
            return
        self.say(f"mode: {self.mode} — {MODE_WORDS[self.mode]}")

    def on_event(self, msg):
        """The learner's word: a decision's window (the countdown), a verdict, an episode's end, a slip."""
        e = m.take_learner_event(msg, self.diag, topics.LEARNER_EVENTS.name)
        if e is None:
            return
        event = e["event"]
        if event == "window":
            with self.lock:
                self.window = (e["step"], time.monotonic() + e["window"])
            self.count_down()
        elif event == "verdict":
            if e["reason"] != "accepted" or e["input"] == "critique":
                self.say(("  " if e["reason"] == "accepted" else "  refused: ") + e["words"])
        elif event == "episode":
            why = "reached the goal" if e["why"] == "goal" else f"{e['steps']} steps"
            self.say(f"episode over ({why}): the robot starts again")
        elif event in ("slip", "waiting"):
            self.say("  " + e["words"])

    # ------------------------------------------------------------ keys
    def handle_key(self, key):
        """Publish what ``key`` means; False to quit."""
        if key in QUIT_KEYS:
            return False
        now = time.monotonic()
        held = key == self.last_key and now - self.last_key_at < REPEAT_GAP
        self.last_key, self.last_key_at = key, now
        if held:                         # the terminal's auto-repeat of a held key: one press is one answer
            if not self.said_held:
                self.said_held = True
                self.say("  a held key counts once: press it again to answer again")
            return True
        self.said_held = False
        actions = registry.kind(self.spec).keys
        if key not in actions and key not in CRITIQUE_KEYS and key not in MODE_KEYS and key.lower() != key:
            key = key.lower()            # Shift or Caps Lock: G is g
        if key in actions:
            refused = teaching.mode_refusal("action", self.mode or m.PAUSE) or self.no_learner(self.pub_action)
            if refused:
                return self.refuse(refused, what="action")
            self.pub_action.publish(m.pack_action(actions[key]))
            self.diag.count("demonstrations")
            self.say(f"demonstrate: {self.spec.actions[actions[key]].replace('_', ' ')}")
        elif key in CRITIQUE_KEYS:
            value, word = CRITIQUE_KEYS[key]
            now = time.monotonic()
            with self.lock:
                d, shown_at, previous = self.last_decision, self.shown_at, self.previous_step
            refused = teaching.mode_refusal("critique", self.mode or m.PAUSE) or self.no_learner(self.pub_critique)
            if refused:
                return self.refuse(refused, what="critique")
            if d is None:
                return self.refuse("no_decision")
            step = teaching.meant_step(d.step, now - shown_at, previous)
            if step in self.answered:
                return self.refuse("duplicate", step=step)
            if m.decision_asks(self.requests, step) is not True:
                # budget mode: the learner would refuse it (not_requested), or its request is not here yet
                self.diag.count("critiques held back (not asking)")
                self.say(f"step {step}: {self.asking_words(step)}; critique not sent")
                return True
            self.answered[step] = value
            self.pub_critique.publish(m.pack_critique(m.Critique(step, value)))
            self.diag.count("critiques")
            if self.road and d is not None:
                self.show_road(d.state, d.action, step=d.step, critique=value,
                               words=f"step {d.step}: {self.describe(d.state, d.action)}   critique: {word}")
            else:
                if self.window is not None and self.window[0] == step:
                    self.window = None
                    self.set_status("")      # answered: its countdown is over
                self.say(f"critique: step {step} {word}")
        elif key in MODE_KEYS:
            self.pub_mode.publish(m.pack_mode(MODE_KEYS[key]))
            self.mode = MODE_KEYS[key]       # the keys after it act in that mode (its echo confirms it)
            self.say(f"set mode {MODE_KEYS[key]}")
        elif key.isprintable() and key != " ":
            self.say(f"  the key {key!r} does nothing: {key_hint(self.spec).removeprefix('keys: ')}")
        return True

    def no_learner(self, publisher):
        """``"no_learner"`` when nobody reads what ``publisher`` would send."""
        return None if publisher.get_subscription_count() else "no_learner"

    def refuse(self, reason, *, what="critique", step=None):
        """Say in words why a key sent nothing; True (go on reading keys)."""
        self.diag.count(f"keys refused {reason}")
        self.say("  not sent: " + teaching.refusal_words(reason, step=step, mode=self.mode or m.PAUSE, what=what))
        return True

    def stop_robot(self):
        self.pub_mode.publish(m.pack_mode(m.PAUSE))
        self.pub_cmd_vel.publish(Twist())
        for pub in (self.pub_mode, self.pub_cmd_vel):
            pub.wait_for_all_acked(Duration(seconds=1.0))


def read_keys(fd, node, should_stop):
    while not should_stop():
        ready, _, _ = select.select([fd], [], [], 0.1)
        if not ready:
            continue
        data = os.read(fd, 32)
        if not data:
            return
        for key in data.decode("utf-8", errors="ignore"):
            if not node.handle_key(key):
                return


@command("teleop_key")
def main(args=None):
    fd = sys.stdin.fileno()
    if not os.isatty(fd):
        print("teleop_key: needs an interactive terminal (stdin is not a tty)", file=sys.stderr)
        return 2
    # ROS log lines go to the log file: this terminal is the person's (refusals are said in words)
    rclpy.init(args=list(sys.argv if args is None else args) + ["--ros-args", "--disable-stdout-logs"],
               signal_handler_options=SignalHandlerOptions.NO)
    previous = signal.signal(signal.SIGTERM, raise_stop)
    node = build_node(TeleopKey, "teleop_key")
    if node is None:
        rclpy.try_shutdown()
        return 2
    executor = SingleThreadedExecutor()
    executor.add_node(node)
    spinner = BackgroundSpin(executor).start()
    saved = termios.tcgetattr(fd)
    try:
        tty.setcbreak(fd)
        print(key_table(node.spec), flush=True)
        read_keys(fd, node, lambda: not rclpy.ok())
    except (KeyboardInterrupt, Stop):
        pass
    finally:
        try:
            node.stop_robot()
        finally:
            termios.tcsetattr(fd, termios.TCSADRAIN, saved)
            signal.signal(signal.SIGTERM, previous)
            spinner.stop(timeout=2.0)
            node.destroy_node()
            rclpy.try_shutdown()
    return 0


if __name__ == "__main__":
    sys.exit(main())
