"""The critique exchange with a person: which decision an answer is for, and whether it is taken.

Plain rules on an injected clock (``now`` in seconds of any monotonic clock: the learner's node
clock, a page's ``performance.now()``, a test's counter); no ROS, no threads. The learner and the
teachers (``teleop_key``, ``teach_web``, the simulated person) call them and only carry their
results over topics (docs/CONTRACT.md, "Additions to the contract": ``irldc/learner_events``).

The rules (docs/GUIDE.md, "A person's timing"):

- **An answer names the decision the person saw.** The teacher sends the step that was on screen
  (page) or printed last (terminal) when the answer began — unless that decision had appeared less
  than a reaction time (:data:`REACTION`) before: then the person was answering the one before it
  (:func:`meant_step`).
- **A decision takes an answer while its window is open, and for a grace after.** A decision that
  asks for a critique opens a window of ``window`` seconds; the next decision may appear when it
  closes (or, with ``advance``, as soon as the answer came). An answer naming it is still taken up
  to ``grace`` seconds after the window closed (:data:`GRACE`), so a person who began to answer
  just before the next decision appeared is credited on the decision they judged, never on the
  next one. After that it is refused as ``late`` ("too late for step 9"). The decision's record
  waits until its acceptance has ended (:meth:`CritiqueWindows.due`): records leave in step order.
- **Every refusal has a reason and words** (:data:`REFUSALS`, :func:`refusal_words`): the learner
  says them to the teacher, the teacher shows them where the person looks.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, List, Optional

LATEST = -1          # a critique's step meaning "the newest decision" (ARCHITECTURE.md, irldc/critique)
REACTION = 0.5       # s: an answer begun sooner after a decision appeared was meant for the one before it
GRACE = 1.0          # s: how long after a decision's window closed an answer naming it is still taken

# reason -> words shown to the person; {step}, {mode}, {value} are filled in by refusal_words
REFUSALS = {
    "late": "too late for step {step}: its window had closed",
    "duplicate": "step {step} already has your answer",
    "not_requested": "step {step} did not ask for a critique (acting on)",
    "unknown_step": "step {step} is not a decision waiting for a critique",
    "no_decision": "no decision to critique yet",
    "wrong_mode": "{mode} mode: {hint}",
    "busy": "the robot is still moving: wait until it stops",
    "no_state": "the robot is not localised: wait until the camera sees it",
    "no_estimator": "the reward estimator is not listening yet: try again in a moment",
    "no_learner": "no learner is listening: nothing was sent",
    "no_steps": "this session's step numbers are used up: start a new session (irldc/reset on the estimator)",
}
# what a person should do instead, per input and mode it is refused in
MODE_HINTS = {
    ("critique", "demonstrate"): "the robot is not deciding; press 2 (learn) to critique its decisions",
    ("critique", "pause"): "paused; press 2 (learn) to critique",
    ("critique", "satisfied"): "you said you are satisfied; press 2 (learn) to go on",
    ("action", "learn"): "the robot is deciding; press 1 (demonstrate) to show it a move",
    ("action", "pause"): "paused; press 1 (demonstrate) to show the robot a move",
    ("action", "satisfied"): "you said you are satisfied; press 1 (demonstrate) to show it more",
}
ALLOWED = {"critique": ("learn",), "action": ("demonstrate",)}     # the mode in which each input acts


def refusal_words(reason: str, *, step: Optional[int] = None, mode: Optional[str] = None,
                  what: str = "critique") -> str:
    """The words a person reads for a refusal (:data:`REFUSALS`); ``what`` is "critique" or "action"."""
    hint = MODE_HINTS.get((what, mode), f"{what}s act in {' or '.join(ALLOWED.get(what, ()))} mode")
    return REFUSALS.get(reason, reason.replace("_", " ")).format(step=step, mode=mode, hint=hint)


def mode_refusal(what: str, mode: Optional[str]) -> Optional[str]:
    """``"wrong_mode"`` when an input (``"critique"``, ``"action"``) does nothing in ``mode``, else None:
    the rule a key, its greyed-out button and the learner share."""
    return None if mode in ALLOWED[what] else "wrong_mode"


def meant_step(shown: Optional[int], shown_for: float, previous: Optional[int], reaction: float = REACTION):
    """The step an answer is for (see the module's first rule).

    ``shown``: the decision on screen when the answer began (None: none yet); ``shown_for``: how long it
    had been on screen then, in seconds; ``previous``: the decision shown before it (None: none).
    """
    if shown is not None and shown_for < reaction and previous is not None:
        return previous
    return shown


@dataclass(frozen=True)
class Verdict:
    """What became of one answer: taken for ``step``, or refused with a ``reason`` of :data:`REFUSALS`."""
    step: int
    value: int
    reason: str = "accepted"          # "accepted" or a key of REFUSALS

    @property
    def accepted(self) -> bool:
        return self.reason == "accepted"

    def words(self) -> str:
        if self.accepted:
            return f"step {self.step}: {'good' if self.value > 0 else 'bad'} taken"
        return refusal_words(self.reason, step=self.step)


@dataclass
class _Open:
    step: int
    opened: float                     # when the decision was shown
    asks: bool
    closed: Optional[float] = None    # when its window closed (None: still open)
    ends: Optional[float] = None      # when answers naming it stop being taken (None: grace after closed)
    critique: int = 0
    record: Any = None                # the learner's record of the step, once the action is done
    done: bool = False


@dataclass
class CritiqueWindows:
    """The decisions that may still take an answer, oldest first; rules of the module docstring.

    ``window``: seconds a decision waits for an answer; ``grace``: seconds after its window closed that
    an answer naming it is still taken; ``advance``: the window closes as soon as the answer came.
    """
    window: float
    grace: float = GRACE
    advance: bool = True
    _open: List[_Open] = field(default_factory=list)
    _last_step: Optional[int] = None  # the newest step ever opened: anything older and gone is late

    def open(self, step: int, now: float, asks: bool = True):
        """A decision shown at ``now``; ``asks`` False: it takes no critique (budget mode), no window."""
        if self._open and step <= self._open[-1].step:
            raise ValueError(f"step {step} opened after step {self._open[-1].step}: steps strictly increase")
        entry = _Open(step, now, asks)
        if not asks:
            entry.closed = now
        self._open.append(entry)
        self._last_step = step

    def answer(self, step: int, value: int, now: float) -> Verdict:
        """Take or refuse an answer naming ``step`` (``LATEST``: the newest decision) at ``now``."""
        self._close_windows(now)
        if step == LATEST:
            if not self._open:
                return Verdict(step, value, "no_decision" if self._last_step is None else "late")
            step = self._open[-1].step
        entry = next((e for e in self._open if e.step == step), None)
        if entry is None:
            known = self._last_step is not None and step <= self._last_step
            return Verdict(step, value, "late" if known else "unknown_step")
        if not entry.asks:
            return Verdict(step, value, "not_requested")
        if entry.critique != 0:
            return Verdict(step, value, "duplicate")
        if not self._takes(entry, now):
            return Verdict(step, value, "late")
        entry.critique = value
        if self.advance and entry.closed is None:
            entry.closed = now
        return Verdict(step, value)

    def waiting(self, step: int, now: float) -> bool:
        """Whether the step machine still waits on decision ``step`` (its window open) before the next."""
        self._close_windows(now)
        entry = next((e for e in self._open if e.step == step), None)
        return entry is not None and entry.closed is None

    def finish(self, step: int, record):
        """The decision's action is done: its ``record`` leaves once its acceptance has ended (:meth:`due`)."""
        entry = next((e for e in self._open if e.step == step), None)
        if entry is None:
            raise KeyError(f"step {step} is not open")
        entry.record, entry.done = record, True

    def close_all(self, now: float):
        """End every window and grace at ``now`` (the learner stops): what is done is due."""
        self._close_windows(now)
        for e in self._open:
            if e.closed is None:
                e.closed = now
            e.ends = now if e.ends is None else min(e.ends, now)

    def end_graces(self, now: float):
        """The teacher left learn mode at ``now``: no grace for any decision; one whose window is still open
        keeps it (a critique sent just before the mode change is in flight on another topic)."""
        self._close_windows(now)
        for e in self._open:
            end = e.opened + self.window if e.closed is None else min(e.closed, now)
            e.ends = end if e.ends is None else min(e.ends, end)

    def due(self, now: float):
        """``[(step, critique, record)]`` of the finished decisions whose acceptance has ended, oldest
        first, up to the first that may still take an answer or is still running (order is kept)."""
        self._close_windows(now)
        out = []
        while self._open and self._released(self._open[0], now):
            e = self._open.pop(0)
            out.append((e.step, e.critique, e.record))
        return out

    def _released(self, e: _Open, now: float) -> bool:
        # done, its window closed, and nothing can change it any more: answered, or past its grace
        return e.done and e.closed is not None and (e.critique != 0 or not self._takes(e, now))

    def pending(self) -> int:
        return len(self._open)

    # ------------------------------------------------------------ the clock
    def _close_windows(self, now: float):
        for e in self._open:
            if e.closed is None and now - e.opened >= self.window:
                e.closed = e.opened + self.window

    def _ends(self, e: _Open) -> float:
        if e.ends is not None:
            return e.ends
        return (e.closed if e.closed is not None else e.opened + self.window) + self.grace

    def _takes(self, e: _Open, now: float) -> bool:
        return e.asks and now < self._ends(e)
