"""The experience stream as the learner sends it: in order, held while no estimator reads, kept to go again.

Plain logic, no ROS: the learner node gives it a ``publish`` that may refuse (DDS back-pressure) and says
whether the estimator reads; the rules are here (docs/GUIDE.md, "The estimator restarted mid-session"):

- **In order, nothing dropped.** A record waits in the outbox until it is published; one that is refused
  waits, with everything after it, for the next flush.
- **Held for the estimator.** While the estimator's reader is not matched, records wait (DDS drops a
  message no reader is matched for).
- **Kept, and sent again on request.** The records of the session are kept (:data:`KEPT_RECORDS`, the
  estimator's largest gap); when the estimator's session says it lacks records from a step the learner
  already sent, those go again, in order, on the resend topic.
"""

from __future__ import annotations

from collections import deque
from typing import Callable, List, Optional, Tuple

from ..estimator import MAX_STEP_GAP
from ..limits import INT32_MAX

# Records of the session kept (as tuples of their six fields) to be sent again when the estimator asks:
# an estimator down for longer than this many records gets the rest counted as missed.
KEPT_RECORDS = MAX_STEP_GAP     # the estimator refuses a gap larger than this (irldc_core.estimator)

Publish = Callable[[tuple], bool]     # True: published; False: refused now (back-pressure), try later


class RecordStream:
    def __init__(self, kept: int = KEPT_RECORDS, resend: str = "the resend topic"):
        self.resend = resend            # where records asked for again go (said in the log line)
        self.outbox: List[tuple] = []   # records to publish, in order
        self.sent = deque(maxlen=kept)  # the six fields of each record published in this session
        self.again = deque()            # records asked for again, still to send
        self.session_id = None          # the estimator's session id, once read
        self.asked: Optional[Tuple[int, int]] = None    # (first, last) steps of the records last sent again

    def send(self, fields: tuple):
        self.outbox.append(tuple(int(v) for v in fields))

    def flush(self, publish: Publish) -> bool:
        """Publish the outbox in order; False when a record was refused (the rest wait for the next flush)."""
        while self.outbox:
            if not publish(self.outbox[0]):
                return False
            self.sent.append(self.outbox.pop(0))
        return True

    def flush_again(self, publish: Publish) -> int:
        """Publish the records asked for again, in order; how many went."""
        n = 0
        while self.again and publish(self.again[0]):
            self.again.popleft()
            n += 1
        return n

    def on_session(self, sid, step: Optional[int], refresh: bool, next_step: int):
        """The estimator's session header (its ``id``, ``next_step``, ``refresh``).

        Returns ``(next_step, new, lines)``: the step the learner numbers on from, whether this is a
        session not known before (a (re)started estimator: check that it reads before sending more), and
        the log lines to say, ``(level, text)``.
        """
        lines = []
        known = sid == self.session_id   # the first one read is not known: it asks only when it sees a gap
        last = self.sent[-1][0] if self.sent else None
        if refresh and known:
            # the latched session kept current: continue after it, ask nothing
            if step is not None and next_step < step <= INT32_MAX and not (last is not None and step <= last):
                lines.append(("warning", f"the estimator's session {sid} is at step {step}: continuing there "
                                         f"(steps {next_step}..{step - 1} are taken by an earlier learner)"))
                next_step = step
            return next_step, False, lines
        if not known and self.session_id is not None:
            self.sent.clear()            # another session: the old one's records are in the old one's log
            self.again.clear()
        self.session_id = sid
        if known and step is not None and last is not None and step <= last:
            # the estimator lacks what it was sent from ``step`` on (it was down, or restarted from its log)
            self.again = deque(r for r in self.sent if r[0] >= step)
            if self.asked is None or not self.asked[0] <= step <= self.asked[1]:     # one line per gap
                lines.append(("warning", f"the estimator of session {sid} lacks the records from step {step}: "
                                         f"sending {len(self.again)} again on {self.resend}"
                                         + ("" if len(self.sent) < self.sent.maxlen or self.sent[0][0] <= step
                                            else f" (steps before {self.sent[0][0]} are no longer kept)")))
                self.asked = (step, last)
        if step is not None and next_step < step <= INT32_MAX:
            lines.append(("info", f"continuing session {sid} at step {step}"))
            next_step = step
        return next_step, True, lines
