"""A simulated person answering a learner's decisions: reaction delays, slips and pauses.

A person critiquing a robot answers late, presses the wrong key now and then, and looks away for a
while. :class:`Person` is that behaviour as plain logic on given times: it hears each decision's
critique with the time the decision was received (:meth:`Person.hear`) and gives the answers back
when they are due (:meth:`Person.due`). The caller supplies the clock — a node its own (ROS or
simulated) time, a test plain numbers — and does the I/O; nothing here sleeps or reads a clock.

For each decision heard, in order (a draw is made only where its setting is on, each kind from its own stream
of the seeded ``rng``, so that changing one setting leaves the others' draws as they were: the same slips with
any reaction time):

- **pause**: a decision heard outside a pause starts one with probability ``pause_probability``;
  the pause lasts an exponentially distributed time of mean ``pause_seconds`` from that decision,
  and no decision heard in it (that one included) is answered;
- **delay**: log-normal with median ``reaction_time`` and ``reaction_spread`` the σ of its logarithm,
  ``delay = reaction_time · exp(σ z)``, ``z ~ N(0, 1)``; the answer is due at the time heard + delay;
- **slip**: with probability ``slip`` the other key, the critique's value flipped (beside the
  critic's own feedback error ε, which the caller applies before).

``reaction_time = 0`` with no slip and no pauses answers every decision at once, unchanged, and
draws nothing.
"""

from __future__ import annotations

import heapq
import math
from dataclasses import dataclass
from typing import List, NamedTuple, Optional

import numpy as np


@dataclass(frozen=True)
class PersonModel:
    """The settings of a simulated person (seconds and probabilities); ValueError naming a bad one."""

    reaction_time: float = 0.0      # median seconds from a decision to its answer
    reaction_spread: float = 0.5    # σ of the logarithm of the delay (0: always exactly reaction_time)
    slip: float = 0.0               # probability of pressing the wrong key, in [0, 1)
    pause_probability: float = 0.0  # probability that a decision starts a pause
    pause_seconds: float = 10.0     # mean length of a pause

    def __post_init__(self):
        for name, ok, allowed in (
                ("reaction_time", 0.0 <= self.reaction_time < math.inf, "0 or more seconds"),
                ("reaction_spread", 0.0 <= self.reaction_spread < math.inf, "0 or more"),
                ("slip", 0.0 <= self.slip < 1.0, "a probability in [0, 1)"),
                ("pause_probability", 0.0 <= self.pause_probability <= 1.0, "a probability in [0, 1]"),
                ("pause_seconds", 0.0 <= self.pause_seconds < math.inf, "0 or more seconds")):
            if not ok:                          # NaN fails every comparison, so it lands here too
                raise ValueError(f"{name}: must be {allowed}, got {getattr(self, name)!r}")


class Answer(NamedTuple):
    """The answer to one decision: the critique ``value`` (±1, slip applied) for ``step``, given at ``due``."""

    step: int
    value: int
    due: float          # the caller's time (seconds) at which the person answers
    slipped: bool       # the value is the wrong key's


class Person:
    """Hears critiques of decisions with their times and gives them back, delayed, slipped or not at all.

    ``model``: a :class:`PersonModel`; ``rng``: a seed or a ``numpy.random.Generator``.
    """

    def __init__(self, model: PersonModel, rng=None):
        self.model = model
        self._pause_rng, self._delay_rng, self._slip_rng = np.random.default_rng(rng).spawn(3)
        self.paused_until = -math.inf     # the end of the current (or last) pause
        self.pauses = 0                   # pauses started
        self.unanswered = 0               # decisions heard during a pause
        self.slips = 0
        self._pending = []                # heap of (due, order heard, Answer)
        self._heard = 0

    def hear(self, step, value, now) -> Optional[Answer]:
        """The critique ``value`` (±1) the person means for decision ``step``, received at ``now`` (seconds):
        the :class:`Answer` scheduled for it, or None when the person is pausing."""
        m = self.model
        if now < self.paused_until:
            self.unanswered += 1
            return None
        if m.pause_probability > 0.0 and self._pause_rng.random() < m.pause_probability:
            self.paused_until = now + (self._pause_rng.exponential(m.pause_seconds) if m.pause_seconds > 0 else 0.0)
            self.pauses += 1
            self.unanswered += 1
            return None
        delay = m.reaction_time
        if delay > 0.0 and m.reaction_spread > 0.0:
            delay *= math.exp(m.reaction_spread * self._delay_rng.standard_normal())
        slipped = m.slip > 0.0 and self._slip_rng.random() < m.slip
        self.slips += int(slipped)
        answer = Answer(int(step), -int(value) if slipped else int(value), now + delay, slipped)
        heapq.heappush(self._pending, (answer.due, self._heard, answer))
        self._heard += 1
        return answer

    def due(self, now) -> List[Answer]:
        """The answers due at ``now`` or before, earliest first (in the order heard at equal times); they are
        given, so no longer pending."""
        out = []
        while self._pending and self._pending[0][0] <= now:
            out.append(heapq.heappop(self._pending)[2])
        return out

    @property
    def next_due(self) -> Optional[float]:
        """When the earliest pending answer is due (None: none pending)."""
        return self._pending[0][0] if self._pending else None

    @property
    def pending(self) -> int:
        """Answers scheduled and not yet given."""
        return len(self._pending)

    def forget(self) -> int:
        """Drop every pending answer (the person has stopped teaching); how many there were."""
        n = len(self._pending)
        self._pending.clear()
        return n
