"""The learner's acting loop (ALGORITHM.md §6), as plain logic on an injected clock.

Events in: a mode, a policy stamped with the last step its fit covers, a query (U and I_w, stamped so),
the estimator's status (the steps it took, the last one its latest fit covers), a critique, a teacher
action, a tick; each call passes ``now`` (seconds of a clock that never runs back). What the loop
wants said goes out in order on :attr:`ActingLoop.out` as ``(kind, payload)`` pairs, for the caller
to carry (the learner node publishes them; a test reads them):

- ``("record", Experience | ModeChange)``: the experience stream, in step order;
- ``("decision", (step, state, action))``, ``("request", (step, asks))``, ``("state", s)``;
- ``("event", (kind, fields))``: a word for the teachers (``irldc/learner_events``);
- ``("stop", None)``: halt the robot now (a zero Twist);
- ``("log", (level, text))``.

Counters for diagnostics are in :attr:`ActingLoop.counts`. The loop owns the *body* (``irldc_ros.bodies``'
interface) and the critique windows (:class:`irldc_core.teaching.CritiqueWindows`), so every rule of a
step is here and tested without a graph (test/core/test_acting.py).

Modes (``irldc/mode``):

- ``demonstrate``: every ``irldc/teacher_action`` is executed by the body and published on
  ``irldc/experience`` as a demonstration (``source 0``, critique 0);
- ``learn``: choose an action from the latest ``irldc/policy`` by the ``exploration`` policy
  (probabilistic, greedy, random; :func:`irldc_core.framework.choose_action`) — or, ``active``, by
  the estimator's latest ``irldc/query`` table U (:mod:`irldc_core.active`; while it has none, by the
  policy) — publish ``irldc/decision`` ``[step, state, action]``, execute it, wait up to
  ``critique_window`` seconds for an ``irldc/critique`` ``[step, ±1]`` (``step -1`` = the latest
  decision), then publish ``irldc/experience`` with the critique received (or 0, ``source 1``).
  Active, with ``ask_threshold`` > 0 (budget mode): a critique is requested only where the estimator's
  I_w reaches the threshold (:func:`irldc_core.active.worth_asking`), said on
  ``irldc/critique_request`` before the decision; elsewhere the step is recorded at once, uncritiqued;
- ``pause``, ``satisfied``: stand still.

The fits it acts on (:meth:`ActingLoop.fit_wait`): entering learn mode — and, ``follow_fits``, after
every record — it decides only once the estimator's status says it took that step and, if it fitted
there, the policy stamped with that fit (or a later one) has come; an active learner then waits for
the query of that fit too. No timer: while the estimator says nothing it waits and says so. A policy
without a stamp (a tool's) is acted on as it comes.

Every mode change is also told, in order, on ``irldc/experience`` (``source 2``,
``[step, -1, mode, -1, 0, 2]``; docs/CONTRACT.md, "Additions to the contract"), once the
running action's record is out: the estimator sees "the demonstrations are all in" where it
happens in the stream, with no timer. Steps continue the estimator's session (``next_step`` of
``irldc/session``); the records are kept, and sent again when it asks (the node's
:class:`irldc_core.teaching.stream.RecordStream`; docs/GUIDE.md, "The estimator restarted mid-session").

After each step it publishes ``irldc/state`` (the state the next action starts from); an episode
restarts at a goal or after ``episode_length`` steps. The body is pluggable (:mod:`irldc_ros.bodies`:
the grid in-process, the e-puck on ``epuck/pose``, the highway). While the body reports no state
(localisation lost: it has already sent a zero Twist) the learner neither decides nor accepts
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
from .settings import Pending, Settings

SAY_WAIT_S = 0.5     # seconds a wait for the estimator lasts before it is said (the words only; nothing acts on it)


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
        self.pi, self.pi_through = None, None        # the latest policy and its fit's stamp (None: unstamped)
        self.query = None                # the latest irldc/query (active exploration): U, I_w, stamp
        # the estimator's status: the last step taken, the last one fitted, and that if fitted in its process (a query)
        self.taken, self.fitted, self.fitted_here = None, -1, None
        self.said_through = self.learn_from = None     # the steps of the last record and last change to learn said
        self.pending: Optional[Pending] = None
        self.windows = teaching.CritiqueWindows(window=self.settings.critique_window)
        self.tune_windows()
        self.next_step = first_step
        self.last_start = None
        self.t = 0                       # steps into the episode
        self.mode_change = None          # a mode change still to be told on the experience stream
        self.published_state = None
        self.warned = set()
        self.waiting_said, self.waiting_for, self.waiting_since = None, None, None
        body.reset()
        self.publish_state()

    # ------------------------------------------------------------ what goes out
    def say(self, kind, payload=None):
        self.out.append((kind, payload))

    def event(self, kind, **fields):
        self.say("event", (kind, fields))

    def log(self, level, text):
        self.say("log", (level, text))

    def warn_once(self, key, text, level="warning"):
        if key not in self.warned:
            self.warned.add(key)
            self.log(level, text)

    # ------------------------------------------------------------ events in
    def on_mode(self, mode, now):
        if mode == self.mode:
            return
        self.log("info", f"mode {self.mode} -> {mode}")
        self.mode = self.mode_change = mode
        if mode != LEARN:       # no grace now; a window still open takes the critique in flight (before the change)
            self.windows.end_graces(now)
        if mode in (PAUSE, SATISFIED):
            self.body.stop()
            self.say("stop")
            if self.pending is not None and self.pending.next_state is None:
                self.interrupted(self.pending)
        self.tick(now)                   # tell the change now if nothing is running

    def on_policy(self, pi, now, fitted_through=None):
        """π_θ of the estimator, stamped with the last step its fit covers (``None``: unstamped)."""
        self.pi, self.pi_through = pi, fitted_through
        self.counts["policies received"] += 1

    def on_query(self, table, info=None, fitted_through=None):
        """The query of active critiques: U, what to act by, I_w beside it (``None``: an estimator that sends U only),
        stamped as its fit's policy."""
        self.query = (table, info, fitted_through)
        self.counts["query tables received"] += 1

    def on_status(self, next_step, fitted_through, now, fitted_here=True):
        """The estimator's status: the first step it lacks, the last step its latest fit covers (-1: none), and
        whether it made that fit in its process (``log_likelihood`` known; a resumed log's θ has no query)."""
        self.taken, self.fitted = next_step - 1, fitted_through
        self.fitted_here = fitted_through if fitted_here else None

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
            self.said_through = step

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
            self.say_waiting(now, "waiting for the reward estimator's policy before deciding (is reward_estimator "
                                  "running?)", "no_policy")
            return
        if self.mode_change is not None or self.fit_wait(now):     # the change is in the stream first
            return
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

    def say_waiting(self, now, words, key):
        """Waiting for the estimator (counted), said once it lasts ``SAY_WAIT_S`` (not the round trip of every
        step, following the fits): a log line once per thing waited for, the teachers every 5 s."""
        if key != self.waiting_for:
            self.waiting_for, self.waiting_since = key, now
            self.counts["waits for the estimator"] += 1
        if now - self.waiting_since < SAY_WAIT_S:
            return
        self.warn_once(key, words, "info")
        if self.waiting_said is None or now - self.waiting_said >= 5.0:
            self.waiting_said = now
            self.event("waiting", words=words)

    def fit_wait(self, now) -> bool:
        """Whether the next decision waits for the estimator: entering learn mode (``follow_fits``: after every
        record) until its status says it took that step and, if it fitted there, the policy stamped with that fit
        (or a later one) is here. A policy without a stamp is acted on as it comes."""
        step = self.said_through if self.settings.follow_fits else self.learn_from
        if step is None or self.pi_through is None or self.pi_through >= step:
            return False
        if self.taken is None or self.taken < step:
            self.say_waiting(now, f"waiting for the estimator (fit through step {step}): it has not said it took "
                                  f"that step{'' if self.taken is not None else ' (is reward_estimator running?)'}",
                             ("taken", step))
            return True
        if self.fitted >= step:
            self.say_waiting(now, f"waiting for the estimator (fit through step {step}): its policy of that fit",
                             ("policy", step))
            return True
        return False                         # taken, not fitted on (no update due): the policy held is its fit

    def asks(self, s, a, exploration):
        """Whether the decision ``(s, a)`` asks for a critique: always, unless acting by the query table
        in budget mode (``ask_threshold`` > 0), where :func:`irldc_core.active.worth_asking` decides on the
        estimator's information I_w sent beside that table (an estimator that sends none: always)."""
        threshold = self.settings.ask_threshold
        if threshold <= 0 or exploration != "active":
            return True
        info = self.query[1]
        if info is None:
            self.warn_once("no_information", "irldc/query carries no information table I_w (an older estimator): "
                                             "asking at every decision")
            return True
        return bool(active.worth_asking(info[s, a], threshold))

    def query_choice(self, s, now):
        """``(exploration, row)`` for active exploration: the query table's row of ``s``; ``None`` while
        the query of the policy's fit is on its way (the estimator's status says it fitted there); the policy
        while there is none (an estimator without irldc/query, or before its first fit)."""
        through, query = self.pi_through, self.query
        due = None not in (through, self.fitted_here) and self.fitted_here >= through
        if due and (query is None or (query[2] is not None and query[2] < through)):
            self.say_waiting(now, f"waiting for the estimator (fit through step {through}): its query table of "
                                  "that fit", ("query", through))
            return None, None
        if query is None:
            self.warn_once("no_query", "active exploration but no irldc/query from the estimator: acting by the "
                                       "policy (probabilistic) until one comes")
            return "probabilistic", self.pi[s]
        return "active", query[0][s]

    def tell_mode_change(self, now):
        """The pending mode change as a record of the experience stream, after every record before it."""
        self.release(now)
        if self.mode_change is None or self.windows.pending() or self.steps_used_up():
            return
        change = ModeChange(self.next_step, self.mode_change)
        self.next_step += 1
        self.mode_change = None
        self.say("record", change)
        self.said_through = change.step
        if change.mode == LEARN:
            self.learn_from = change.step
        self.counts["mode changes published"] += 1

    def start(self, action, source, now, requested=True):
        self.tell_mode_change(now)
        s = self.body.state()
        step = self.next_step
        self.next_step += 1
        self.pending = Pending(step, s, int(action), source, now)
        self.last_start = now
        if source == OWN:
            if self.settings.exploration == "active" and self.settings.ask_threshold > 0:   # budget mode: said first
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
            self.said_through = e.step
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
        meant = None if intended is None or p.next_state is None else int(intended[p.state, p.action])
        if meant is not None and meant != p.next_state:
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
