"""The learner's acting loop (ALGORITHM.md §6), as plain logic on an injected clock.

Events in: a mode, a policy, a query table, a critique, a teacher action, a tick; each call passes
``now`` (seconds of a clock that never runs back). What the loop wants said goes out in order on
:attr:`ActingLoop.out` as ``(kind, payload)`` pairs, for the caller to carry (the learner node
publishes them; a test reads them):

- ``("record", Experience | ModeChange)``: the experience stream, in step order;
- ``("decision", (step, state, action))``, ``("request", (step, asks))``, ``("state", s)``;
- ``("event", (kind, fields))``: a word for the teachers (``irldc/learner_events``);
- ``("stop", None)``: halt the robot now (a zero Twist);
- ``("log", (level, text))``.

Counters for diagnostics are in :attr:`ActingLoop.counts`. The loop owns the *body* (the interface of
``irldc_ros.bodies``: ``reset``, ``state``, ``execute``, ``poll``, ``stop``, ``is_terminal``) and the
critique windows (:class:`irldc_core.teaching.CritiqueWindows`), so every rule of a step —
which input is taken, when the next decision comes, when a record leaves — is here and tested
without a graph (test/core/test_acting.py).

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
``[step, -1, mode, -1, 0, 2]``; docs/CONTRACT.md, "Additions to the contract"), once the
running action's record is out: the estimator sees "the demonstrations are
all in" where it happens in the stream, with no timer. Steps continue the
estimator's session (``next_step`` of ``irldc/session``), so a learner started
again never sends steps an old session already holds. A record that DDS
refuses to take (a full history under back-pressure) is kept and sent again,
in order, on the next tick; nothing is dropped. The records of the session are kept:
an estimator that lacks some (restarted mid-session, or started after they went out)
says so on ``irldc/session`` (``next_step``), and they go again, in order, on
``irldc/experience_again`` (docs/GUIDE.md, "The estimator restarted mid-session").

After each step it publishes ``irldc/state`` (the state the next action starts
from); an episode restarts at a goal or after ``episode_length`` steps. The
body is pluggable (:mod:`irldc_ros.bodies`): ``domain_mode: grid`` steps the
grid world in-process; ``domain_mode: epuck`` drives the e-puck in an arena
domain — the five actions as closed-loop primitives on ``epuck/pose``
(odometry between camera fixes), the state numbered as in ARCHITECTURE.md.
While the body reports no state (localisation lost for more than 0.5 s: the
body has already sent a zero Twist) the learner neither decides nor accepts
demonstrations; it resumes, and publishes ``irldc/state``, when poses return.
"""

from __future__ import annotations

from collections import Counter, deque
from typing import Callable, Optional

from .. import active
from ..estimator import DEMONSTRATION, LEARN, NO_CRITIQUE, OWN, PAUSE, SATISFIED, Experience, ModeChange
from ..framework import choose_action
from ..limits import INT32_MAX
from . import rules as teaching
from .settings import BatchWait, Pending, Settings


class ActingLoop:
    """The step machine of the learner node (its module docstring says the modes)."""

    def __init__(self, world, body, rng, *, mode=PAUSE, first_step=0, settings: Optional[Settings] = None,
                 ready: Callable[[], bool] = lambda: True):
        self.world, self.body, self.rng = world, body, rng
        self.settings = settings or Settings()
        self.ready = ready               # whether the estimator reads the experience stream (the node knows)
        self.out = deque()
        self.counts = Counter()
        self.mode = mode
        self.pi = None
        self.query = None                # the latest query table (active exploration)
        self.query_info = None           # its information table I_w, recovered when budget mode needs it
        self.query_due_since = None      # a new fit's policy came; its query table follows
        self.awaiting_policy_since = None
        self.policies = 0
        self.batch = BatchWait()
        self.pending: Optional[Pending] = None
        self.windows = teaching.CritiqueWindows(window=self.settings.critique_window)
        self.tune_windows()
        self.next_step = first_step
        self.last_start = None
        self.t = 0                       # steps into the episode
        self.mode_change = None          # a mode change still to be told on the experience stream
        self.published_state = None
        self.warned = set()
        self.waiting_said = None
        body.reset()
        self.publish_state()

    # ------------------------------------------------------------ what goes out
    def say(self, kind, payload=None):
        self.out.append((kind, payload))

    def event(self, kind, **fields):
        self.say("event", (kind, fields))

    def log(self, level, text):
        self.say("log", (level, text))

    def warn_once(self, key, text):
        if key not in self.warned:
            self.warned.add(key)
            self.log("warning", text)

    # ------------------------------------------------------------ events in
    def on_mode(self, mode, now):
        if mode == self.mode:
            return
        self.log("info", f"mode {self.mode} -> {mode}")
        self.mode = self.mode_change = mode
        if mode == LEARN:
            self.awaiting_policy_since = now
            self.batch = BatchWait()     # the estimator's batches count from its update at this change
        else:
            # no grace now; a window still open takes the critique in flight (it goes before the mode change)
            self.windows.end_graces(now)
        if mode in (PAUSE, SATISFIED):
            self.body.stop()
            self.say("stop")
            if self.pending is not None and self.pending.next_state is None:
                self.interrupted(self.pending)
        self.tick(now)                   # tell the change now if nothing is running

    def on_policy(self, pi, now):
        self.pi = pi
        self.awaiting_policy_since = None
        self.policies += 1
        self.counts["policies received"] += 1
        if self.settings.exploration == "active":
            self.query_due_since = now

    def on_query(self, table):
        self.query, self.query_info = table, None
        self.query_due_since = None
        self.counts["query tables received"] += 1

    def on_teacher_action(self, action, now) -> Optional[str]:
        """Start a demonstration of ``action``; the reason of :data:`irldc_core.teaching.REFUSALS` it is
        refused for, or None when taken."""
        reason = (teaching.mode_refusal("action", self.mode) or ("no_steps" if self.steps_used_up() else None)
                  or ("busy" if self.pending is not None else None)
                  or ("no_state" if self.body.state() is None else None)
                  # the record of this step could not reach the estimator: the teacher sends it again
                  or ("no_estimator" if not self.ready() else None))
        if reason is not None:
            self.event("verdict", input="action", action=action, reason=reason,
                       words=teaching.refusal_words(reason, mode=self.mode, what="action"))
            return reason
        self.event("verdict", input="action", action=action, reason="accepted",
                   words=f"demonstrating: {self.world.spec.actions[action].replace('_', ' ')}")
        self.start(action, DEMONSTRATION, now)
        return None

    def on_critique(self, step, value, now) -> teaching.Verdict:
        """Take or refuse a critique (:meth:`irldc_core.teaching.CritiqueWindows.answer`); out of learn
        mode, what no window takes is refused for the mode."""
        self.tune_windows()
        verdict = self.windows.answer(step, value, now)
        if not verdict.accepted and verdict.reason in ("late", "unknown_step", "no_decision") and \
                teaching.mode_refusal("critique", self.mode):
            verdict = teaching.Verdict(verdict.step, value, "wrong_mode")
        words = (verdict.words() if verdict.reason != "wrong_mode"
                 else teaching.refusal_words("wrong_mode", mode=self.mode, what="critique"))
        self.event("verdict", input="critique", step=verdict.step, value=value, reason=verdict.reason, words=words)
        if verdict.accepted:
            self.counts["critiques good" if value > 0 else "critiques bad"] += 1
            self.tick(now)
        return verdict

    def tune_windows(self):
        """The window settings as set now (they may change at run time; the open decisions keep theirs)."""
        s, w = self.settings, self.windows
        w.window, w.grace, w.advance = s.critique_window, s.critique_grace, s.advance_on_critique

    # ------------------------------------------------------------ the step machine
    def tick(self, now):
        self.release(now)
        p = self.pending
        if p is not None:
            if p.next_state is None:
                p.next_state = self.body.poll()
                if p.next_state is None:
                    return
            # the window stays open until it ends, or — advance_on_critique — until the critique came
            if p.source == OWN and self.windows.waiting(p.step, now):
                return
            self.finish(p, now)
            return
        self.tell_mode_change(now)
        s = self.body.state()
        if s is not None and s != self.published_state:
            self.publish_state()       # localised at last, or again after a loss
        if self.mode == LEARN:
            self.maybe_decide(now)

    def release(self, now):
        """The records of the decisions whose critique can no longer change, in step order."""
        for step, critique, e in self.windows.due(now):
            self.say("record", e._replace(critique=critique))
            self.counts["experience published"] += 1
            self.event("closed", step=step, critique=critique)
            if self.batch.step(critique != NO_CRITIQUE, self.settings.sync_batch, self.policies, now):
                self.counts["batch waits"] += 1

    def steps_used_up(self):
        """Whether the session's step numbers (int32, ARCHITECTURE.md) are used up: then nothing more is
        numbered or sent (never an overflow), and the teachers are told once."""
        if self.next_step <= INT32_MAX:
            return False
        if "no_steps" not in self.warned:
            self.warned.add("no_steps")
            self.log("error", f"step {self.next_step} is past int32: nothing more is recorded in this session "
                              "(start a new one: irldc/reset on the estimator)")
            self.event("waiting", words=teaching.refusal_words("no_steps"))
        return True

    def maybe_decide(self, now):
        s = self.settings
        if self.steps_used_up():
            return
        if self.last_start is not None and now - self.last_start < s.step_period:
            return
        if self.pi is None:
            self.warn_once("no_policy", "learn mode but no irldc/policy yet: waiting for the estimator")
            if self.waiting_said is None or now - self.waiting_said >= 5.0:       # the teachers are told too
                self.waiting_said = now
                self.event("waiting", words="waiting for the reward estimator's policy before deciding "
                                            "(is reward_estimator running?)")
            return
        if self.awaiting_policy_since is not None:
            # Entering learn mode, the estimator refits on the demonstrations: act on that policy.
            if now - self.awaiting_policy_since < s.policy_timeout:
                return
            self.log("warning", "no fresh policy since entering learn mode: acting on the last one")
            self.awaiting_policy_since = None
        if self.batch.waiting(self.policies):
            if now - self.batch.since < s.policy_timeout:
                return
            self.log("warning", f"no irldc/policy within policy_timeout after a batch of {s.sync_batch} steps: "
                                "acting on the last one")
            self.counts["batch waits timed out"] += 1
            self.batch.since = None
        state = self.body.state()
        if state is None:
            return
        row = self.pi[state]
        exploration, q_row = s.exploration, row    # greedy needs only argmax Q = argmax of Boltzmann π_θ (§2)
        if exploration == "active":
            exploration, q_row = self.query_choice(state, now)
            if exploration is None:
                return
        a = choose_action(self.rng, exploration, row, q_row)
        self.start(a, OWN, now, requested=self.asks(state, a, exploration))

    def asks(self, s, a, exploration):
        """Whether the decision ``(s, a)`` asks for a critique: always, unless acting by the query table
        in budget mode (``ask_threshold`` > 0), where :func:`irldc_core.active.worth_asking` decides on the
        information recovered from that table."""
        threshold = self.settings.ask_threshold
        if threshold <= 0 or exploration != "active":
            return True
        if self.query_info is None:
            self.query_info = active.information_from_table(self.world.mdp, self.query)
        return bool(active.worth_asking(self.query_info[s, a], threshold))

    def query_choice(self, s, now):
        """``(exploration, row)`` for active exploration: the query table's row of ``s``; ``None`` while
        the table of the latest fit is on its way (at most ``policy_timeout``); the policy while there
        is no table (an estimator without irldc/query, or before its first fit)."""
        if self.query_due_since is not None:
            if now - self.query_due_since < self.settings.policy_timeout:
                return None, None
            self.query_due_since = None
        if self.query is None:
            self.warn_once("no_query", "active exploration but no irldc/query from the estimator: acting by the "
                                       "policy (probabilistic) until one comes")
            return "probabilistic", self.pi[s]
        return "active", self.query[s]

    def budget_mode(self):
        """Active critiques asked only where they matter (docs, "Active critiques")."""
        return self.settings.exploration == "active" and self.settings.ask_threshold > 0

    def tell_mode_change(self, now):
        """The pending mode change as a record of the experience stream, after every record before it."""
        self.release(now)
        if self.mode_change is None or self.windows.pending() or self.steps_used_up():
            return
        change = ModeChange(self.next_step, self.mode_change)
        self.next_step += 1
        self.mode_change = None
        self.say("record", change)
        self.counts["mode changes published"] += 1

    def start(self, action, source, now, requested=True):
        self.tell_mode_change(now)
        s = self.body.state()
        step = self.next_step
        self.next_step += 1
        self.pending = Pending(step, s, int(action), source, now)
        self.last_start = now
        if source == OWN:
            if self.budget_mode():           # said before the decision it is about
                self.say("request", (step, requested))
            self.tune_windows()
            self.windows.open(step, now, asks=requested)
            self.say("decision", (step, s, int(action)))
            if requested:
                self.event("window", step=step, window=self.windows.window, grace=self.windows.grace)
                self.counts["critiques requested"] += 1
            self.counts["decisions"] += 1
        else:
            self.counts["demonstrations"] += 1
        self.body.execute(action)
        self.tick(now)

    def interrupted(self, p):
        """The running action stopped by pause/satisfied: it ends where the robot stands (its start state
        while it is not localised); a decision still gets its critique window, so its record — and the
        critique in flight — goes out before the mode change."""
        here = self.body.state()
        p.next_state = p.state if here is None else here
        self.counts["actions interrupted"] += 1

    def finish(self, p, now):
        """The action is done: a demonstration's record goes out; a decision's waits in its window."""
        self.pending = None
        e = Experience(p.step, p.state, p.action, p.next_state, NO_CRITIQUE, p.source)
        if p.source == OWN:
            self.windows.finish(p.step, e)
            self.release(now)
        else:
            self.say("record", e)
            self.counts["experience published"] += 1
        self.say_slip(p)
        self.t += 1
        terminal = self.body.is_terminal(p.next_state)
        if terminal or self.t >= self.settings.episode_length:
            self.event("episode", step=p.step, why="goal" if terminal else "length", steps=self.t)
            self.body.reset()
            self.published_state = None      # say the start state, even if it is where the last episode ended
            self.t = 0
            self.counts["episodes"] += 1
        self.publish_state()

    def say_slip(self, p):
        """A grid move that ended elsewhere than its action leads (the domain's ``failure``), in words:
        the learner's own decision, or the teacher's demonstrated move ("your right slipped")."""
        intended = getattr(self.world, "next_cell", None)
        if intended is None or p.next_state is None:
            return
        meant = int(intended[p.state, p.action])
        if meant != p.next_state:
            action = self.world.spec.actions[p.action].replace("_", " ")
            whose = action if p.source == OWN else f"your {action}"
            self.event("slip", step=p.step, action=p.action, state=p.state, next_state=int(p.next_state),
                       source=int(p.source), words=f"step {p.step}: {whose} slipped: the robot went to cell "
                             f"{self.world.row_col(p.next_state)}, not {self.world.row_col(meant)} "
                             f"(moves fail {self.world.failure:.0%} of the time)")

    def publish_state(self):
        s = self.body.state()
        if s is not None:
            self.say("state", s)
            self.published_state = s

    def shutdown(self, now):
        """Stop: the robot halts; decisions done but in their grace have their records go now."""
        self.body.stop()
        self.say("stop")
        self.windows.close_all(now)
        self.release(now)
