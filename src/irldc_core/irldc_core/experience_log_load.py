"""Reading an estimator's session log (:mod:`irldc_core.experience_log` writes it): every line validated as a
message is, a bad one skipped, counted and reported, never fatal; a torn tail set aside, never read as a record.

:func:`load` only reads; :func:`experience_from_json` is the one rule for an experience record read from a file
(``irldc_ros.messages`` re-exports it).
"""

from __future__ import annotations

import json
import os
import re
from dataclasses import dataclass, field
from pathlib import Path
from typing import List

from .estimator import BAD, DEMONSTRATION, GOOD, MODES, NO_CRITIQUE, OWN, Experience
from .limits import INT32_MAX, MAX_WEIGHT, finite_number, open_regular, shown as _short


@dataclass
class Update:
    records: int
    theta: List[float]
    log_likelihood: float
    seconds: float


@dataclass
class Loaded:
    path: Path
    header: dict
    experience: List[Experience] = field(default_factory=list)
    updates: List[Update] = field(default_factory=list)
    warnings: List[str] = field(default_factory=list)
    # the experience records and mode markers in file order: ("experience", Experience) / ("mode", step, mode)
    events: list = field(default_factory=list)
    modes: list = field(default_factory=list)          # (step, mode) in file order
    skipped: int = 0                                   # bad lines (torn ones included)
    set_aside: List[str] = field(default_factory=list)  # the .torn-<n> copies the markers name


def experience_from_json(obj, n_states=None, n_actions=None) -> Experience:
    """An :class:`Experience` from a mapping (a log line), with the ranges ``irldc_ros.messages.unpack_experience``
    checks: step 0..2³¹−1, states in ``0..n_states−1`` and the action in ``0..n_actions−1`` (without the
    domain's sizes: 0..2³¹−1), critique ±1 or 0, source 0 or 1. ValueError saying the field otherwise."""
    if not isinstance(obj, dict):
        raise ValueError(f"expected a JSON object, got {type(obj).__name__}")
    ns = INT32_MAX + 1 if n_states is None else n_states
    na = INT32_MAX + 1 if n_actions is None else n_actions
    g = obj.get
    step, state, action, next_state, critique, source = (g("step"), g("state"), g("action"), g("next_state"),
                                                         g("critique"), g("source"))
    if (type(step) is int and type(state) is int and type(action) is int and type(next_state) is int
            and type(critique) is int and type(source) is int and 0 <= step <= INT32_MAX and 0 <= state < ns
            and 0 <= action < na and 0 <= next_state < ns and BAD <= critique <= GOOD
            and DEMONSTRATION <= source <= OWN):
        return Experience(step, state, action, next_state, critique, source)    # (a log reloads 10⁶ of these)
    values = []
    for name in Experience._fields:
        v = obj.get(name)
        if type(v) is not int:
            raise ValueError(f"field {name!r}: expected an integer, got {_short(v)}")
        values.append(v)
    e = Experience(*values)
    if not 0 <= e.step <= INT32_MAX:
        raise ValueError(f"step {_short(e.step)} outside 0..{INT32_MAX}")
    for name, value, limit in (("state", e.state, ns), ("action", e.action, na), ("next_state", e.next_state, ns)):
        if not 0 <= value < limit:
            raise ValueError(f"{name} {_short(value)} outside 0..{limit - 1}")
    if e.critique not in (GOOD, BAD, NO_CRITIQUE):
        raise ValueError(f"critique {_short(e.critique)}, expected +1, -1 or 0")
    if e.source not in (DEMONSTRATION, OWN):
        raise ValueError(f"source {_short(e.source)}, expected 0 (demonstration) or 1 (own)")
    return e


MAX_LINE_BYTES = 1 << 20        # a θ of 1000 features is ~25 kB
MAX_WARNINGS = 20
# An experience line exactly as ExperienceLog writes it: read without the JSON parser (3× faster; the
# pattern matches only that JSON, with integers as JSON writes them). Any other line is parsed as JSON.
_INT = rb"(-?(?:0|[1-9][0-9]{0,18}))"
_EXPERIENCE_LINE = re.compile(rb'\{"kind": "experience", "step": ' + _INT + rb', "state": ' + _INT + rb', "action": '
                              + _INT + rb', "next_state": ' + _INT + rb', "critique": ' + _INT + rb', "source": '
                              + _INT + rb"\}\r?")


_UNREAD = object()                                  # a bad line that is not JSON
OTHER_KINDS = ("session", "mode", "update", "torn")  # a bad line of these was not an experience record


def _is_json_object(raw: bytes) -> bool:
    try:
        return isinstance(json.loads(raw), dict)
    except (ValueError, RecursionError):
        return False


class _Lines:
    """The validation of one log's lines, in file order."""

    def __init__(self, out: Loaded, n_states, n_actions, n_features):
        self.out, self.n_states, self.n_actions, self.n_features = out, n_states, n_actions, n_features
        self.lost = 0           # bad lines so far that may have been experience records

    def update(self, obj):
        records, theta = obj.get("records"), obj.get("theta")
        most = len(self.out.experience) + self.lost
        if type(records) is not int or not 0 <= records <= most:
            raise ValueError(f"records {_short(records)}: expected an integer in 0..{most} "
                             "(the experience lines before this line)")
        if not isinstance(theta, list) or (self.n_features is not None and len(theta) != self.n_features):
            want = "a list" if self.n_features is None else f"a list of {self.n_features} numbers"
            got = f"{len(theta)} values" if isinstance(theta, list) else type(theta).__name__
            raise ValueError(f"theta: expected {want} (the domain's features), got {got}")
        if not all(finite_number(v) and abs(v) <= MAX_WEIGHT for v in theta):
            raise ValueError(f"theta: expected finite numbers of at most {MAX_WEIGHT:g} in size")
        ll, seconds = obj.get("log_likelihood"), obj.get("seconds")
        if not finite_number(ll):
            raise ValueError(f"log_likelihood {_short(ll)}: expected a finite number")
        if not finite_number(seconds) or seconds < 0:
            raise ValueError(f"seconds {_short(seconds)}: expected a finite number ≥ 0")
        # one damaged record before it costs that record, not this update (θ stays the log's)
        records = min(records, len(self.out.experience))
        self.out.updates.append(Update(records, [float(v) for v in theta], float(ll), float(seconds)))

    def mode(self, obj):
        step, mode = obj.get("step"), obj.get("mode")
        if type(step) is not int or not -1 <= step <= INT32_MAX:
            raise ValueError(f"step {_short(step)}: expected an integer in -1..{INT32_MAX}")
        if not isinstance(mode, str) or mode not in MODES:
            raise ValueError(f"mode {_short(mode)}: expected one of {', '.join(MODES)}")
        self.out.modes.append((step, mode))
        self.out.events.append(("mode", step, mode))


def load(path, *, n_states=None, n_actions=None, n_features=None) -> Loaded:
    """Read a session log (never writing it): valid lines in, bad ones skipped, counted and reported.

    With the domain's ``n_states``, ``n_actions`` and ``n_features`` every record is checked against them
    (see the module docstring). OSError / ValueError only when the file itself cannot be read.
    """
    path = Path(path)
    fd, _ = open_regular(path)
    with os.fdopen(fd, "rb") as f:
        data = f.read()
    out = Loaded(path, {})
    lines = _Lines(out, n_states, n_actions, n_features)
    pieces = data.split(b"\n")
    torn_tail = pieces[-1] != b""               # the last line has no newline
    if not torn_tail:
        pieces.pop()
    experience, events = out.experience, out.events
    bad = {}                                    # line number -> problem (the first MAX_WARNINGS kept)
    loads = json.loads
    fast = _EXPERIENCE_LINE.fullmatch
    ns = INT32_MAX + 1 if n_states is None else n_states
    na = INT32_MAX + 1 if n_actions is None else n_actions
    last_bad, last_lost, last = 0, 0, len(pieces)
    for number, raw in enumerate(pieces, start=1):
        match = fast(raw)
        if match is not None and (number != last or not torn_tail):
            step, state, action, next_state, critique, source = map(int, match.groups())
            if (0 <= step <= INT32_MAX and 0 <= state < ns and 0 <= action < na and 0 <= next_state < ns
                    and -1 <= critique <= 1 and 0 <= source <= 1):
                e = Experience(step, state, action, next_state, critique, source)
                experience.append(e)
                events.append(("experience", e))
                continue                        # (else the full check below says what is wrong)
        obj = _UNREAD
        try:
            if len(raw) > MAX_LINE_BYTES:
                raise ValueError(f"{len(raw)} bytes, longer than any record ({MAX_LINE_BYTES})")
            obj = loads(raw)                    # NaN and Infinity: refused by the finite checks
            kind = obj.get("kind") if obj.__class__ is dict else None
            if kind == "experience":
                e = experience_from_json(obj, n_states, n_actions)
                experience.append(e)
                events.append(("experience", e))
            elif kind == "mode":
                lines.mode(obj)
            elif kind == "update":
                lines.update(obj)
            elif kind == "session":
                if number != 1:
                    raise ValueError("a session header is only the first line")
                out.header = obj
            elif kind == "torn":                 # the bad line before it was set aside: not a problem any more
                out.set_aside.append(str(path.parent / str(obj.get("copy"))))
                if last_bad == number - 1:
                    out.skipped -= 1
                    bad.pop(number - 1, None)
                    lines.lost -= last_lost      # a torn write: the estimator never counted it
            else:
                raise ValueError(f"unexpected kind {_short(kind)}")
        except (ValueError, TypeError, RecursionError) as exc:
            out.skipped += 1
            last_bad = number
            last_lost = int(obj is _UNREAD or not (obj.__class__ is dict and obj.get("kind") in OTHER_KINDS))
            lines.lost += last_lost
            if torn_tail and number == len(pieces):
                problem = (f"torn last line ({len(raw)} bytes, the write was interrupted); set aside when the "
                           "log is next appended to")
            elif isinstance(exc, RecursionError):
                problem = "nested too deeply"
            elif isinstance(exc, UnicodeDecodeError):
                problem = "not UTF-8 text"
            else:
                problem = str(exc) or type(exc).__name__
            if len(bad) < MAX_WARNINGS:
                bad[number] = problem
            continue
        if torn_tail and number == len(pieces):
            out.warnings.append(f"{path}: line {number}: a complete record without its newline: used")
    out.warnings[:0] = [f"{path}: line {n}: {problem}: skipped" for n, problem in sorted(bad.items())]
    if out.skipped > len(bad):
        out.warnings.append(f"{path}: {out.skipped - len(bad)} more bad lines skipped")
    return out
