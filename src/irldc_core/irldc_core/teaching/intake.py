"""The experience stream as the estimator takes it: in step order, a gap held while it is asked for again.

Plain logic on an injected clock (``clock()``, seconds of a clock that never runs back); the reward
estimator node unpacks each record and calls :meth:`Intake.offer`, and runs :meth:`Intake.tick`
on a timer. The other end is :class:`irldc_core.teaching.stream.RecordStream` (docs/GUIDE.md, "The
estimator restarted mid-session"):

- **In order.** A record at the session's next step is taken (``admit``: logged, then fitted on).
- **A gap is asked for.** A record after a gap waits in memory, not logged, up to ``gap_wait`` s
  without progress; meanwhile the session is said again with its first missing step (``ask``),
  every :data:`ASK_EVERY` s, and the learner sends those records on the resend topic. When the wait
  ends, the held record is taken and the records before it are counted as missed.
- **Once each.** A record sent again that was not asked for, or came live after all, and a live
  copy of one already taken from the resend topic are repeats, counted and dropped.
- **A resumed session asks** for what its log lacks, every :data:`ASK_EVERY` s for
  :data:`RESUME_ASKS` s, until a record at its next step comes (the learner's reader may not have
  matched the estimator's when the first ask went).
"""

from __future__ import annotations

from typing import Callable, Dict, List, Optional

from ..estimator import StepOrderError

ASK_EVERY = 0.5         # s between two asks for the same missing records
RESUME_ASKS = 10.0      # s a resumed session keeps asking for the records after its log's end


class Intake:
    """``next_step``/``check_step``: the estimator's (:class:`irldc_core.estimator.Estimator`);
    ``admit(record)`` takes a record (logs and fits it); ``ask()`` says the session again with the
    first missing step; ``say(level, text)`` is the node's log."""

    def __init__(self, next_step: Callable[[], int], check_step: Callable[[int], None],
                 admit: Callable[[object], None], ask: Callable[[], None], say: Callable[[str, str], None],
                 gap_wait: float, clock: Callable[[], float], topic: str = "irldc/experience",
                 session_topic: str = "irldc/session"):
        self.clock = clock
        self.next_step, self.check_step, self._admit, self._ask, self.say = next_step, check_step, admit, ask, say
        self.gap_wait, self.topic, self.session_topic = gap_wait, topic, session_topic
        self.held: Dict[int, object] = {}   # step -> record that came after a gap, until the missing ones come
        self.gap_since: Optional[float] = None    # time of the open gap's last progress; None: no gap
        self.asked: Optional[float] = None        # time the missing records were last asked for
        self.asking = False                       # this session has asked for records: the resend topic is read
        self.again_upto = -1                      # the last step taken from the resend topic
        self.resume_until: Optional[float] = None

    # ------------------------------------------------------------ session
    def start(self, resumed: bool):
        """A new or resumed session: a resumed one asks for what its log lacks; a new one asks only at a gap
        (so records sent again to the session before a reset stay out of the new one)."""
        now = self.clock()
        self.held.clear()
        self.gap_since = None
        self.asking, self.again_upto = resumed, -1
        self.resume_until = now + RESUME_ASKS if resumed else None
        self.asked = now

    @property
    def quiet(self) -> bool:
        """No gap open and no resume asks running: the session said is only kept current."""
        return self.gap_since is None and self.resume_until is None

    # ------------------------------------------------------------ records
    def offer(self, e, again: bool = False) -> Optional[str]:
        """A record (or mode change, with ``.step``) from the live or the resend topic.

        Returns None when it was taken or held, ``"repeated"`` for a repeat (count it, drop it); raises
        :class:`StepOrderError` for a step the session cannot take (the caller rejects it)."""
        step, nxt = e.step, self.next_step()
        if again and (not self.asking or step < nxt or step in self.held):
            return "repeated"       # asked for twice, came live after all, or not asked for
        if not again and step <= self.again_upto and step < nxt:
            return "repeated"       # sent again and taken, then the live copy came
        if step in self.held:
            raise StepOrderError(f"step {step} again (it is held, waiting for the steps before it)")
        self.check_step(step)
        if step > nxt and (self.held or self.gap_wait > 0):
            self._hold(e)
            return None
        self._admit(e)
        self.resume_until = None
        if again:
            self.again_upto = step
        self._release()
        return None

    def drain(self):
        """Take every held record now, gaps counted as missed (a reset: they end the old session)."""
        while self.held:
            self._admit(self.held.pop(min(self.held)))
        self.gap_since = None       # records asked for and still coming are the old session's: dropped

    def tick(self):
        """Give a gap up after ``gap_wait`` s without progress; ask again every :data:`ASK_EVERY` s."""
        now = self.clock()
        if self.gap_since is None:
            if self.resume_until is not None and now - self.asked >= ASK_EVERY:
                if now < self.resume_until:
                    self._ask_again(now)
                else:
                    self.resume_until = None
            return
        if now - self.gap_since >= self.gap_wait:
            self._admit(self.held.pop(min(self.held)))     # the gap is given up: counted as records missed
            self.gap_since = None
            self._release()
            if self.held:                                 # another gap behind it: its own wait
                self.gap_since = self.clock()
                self._ask_again(self.gap_since)
        elif now - self.asked >= ASK_EVERY:               # the learner's reader may not have been matched yet
            self._ask_again(now)

    def held_steps(self) -> List[int]:
        return sorted(self.held)

    # ------------------------------------------------------------ inside
    def _hold(self, e):
        self.held[e.step] = e
        if self.gap_since is None:
            self.gap_since = now = self.clock()
            nxt = self.next_step()
            first = min(self.held)
            self.say("warning", f"{self.topic}: step {first} follows step {nxt - 1}: holding it up to "
                                f"{self.gap_wait:g} s and asking for the {first - nxt} missing record(s) again "
                                f"({self.session_topic} next_step {nxt})")
            self._ask_again(now)

    def _ask_again(self, now):
        self.asked = now
        self.asking = True
        self._ask()

    def _release(self):
        """Take the held records that now follow on (after a record was taken: progress, so an open gap's
        wait starts again)."""
        while self.held and min(self.held) == self.next_step():
            self._admit(self.held.pop(min(self.held)))
        if self.gap_since is not None:
            self.gap_since = self.asked = self.clock()     # the fits above may have taken a while
            if not self.held:
                self.say("info", f"{self.topic}: the missing records came; the session's log has every step to "
                                 f"{self.next_step() - 1}")
                self.gap_since = None
