"""The estimator's durable session log (ARCHITECTURE.md, "Durability").

One JSON-lines file per session in a log directory,
``session-<UTC time>-<n>.jsonl``. Every line is written, flushed and
``os.fsync``-ed before the estimator counts what it records, so a crash loses
nothing that was acknowledged:

    {"kind": "session", "id": ..., "domain_file": ..., "domain_sha256": ..., "started": ..., "parameters": {...}}
    {"kind": "experience", "step": 3, "state": 12, "action": 0, "next_state": 22, "critique": 1, "source": 1}
    {"kind": "mode", "step": 20, "mode": "learn"}
    {"kind": "update", "records": 40, "theta": [...], "log_likelihood": -51.2, "seconds": 0.21}
    {"kind": "torn", "bytes": 27, "copy": "session-...jsonl.torn-1"}

``update`` lines keep the θ each MLIRLDC update reached, so a restarted
estimator warm-starts from exactly the θ it had; ``mode`` lines keep the mode
changes in order among the records (``step``: the step the learner gave the change,
in the same strictly increasing numbering).

**Append-only, never rewritten.** :func:`load` only reads. A last line without
its newline (the crash came mid-write) is used if it is a complete record and
otherwise skipped as *torn*. When :class:`ExperienceLog` opens a log to append
to it and finds such a tail, it copies the torn bytes to ``<log>.torn-<n>``
(fsync-ed), then appends a newline and a ``torn`` marker line naming the copy
— nothing is cut off; the torn bytes stay where they were, now a line of their
own that :func:`load` passes over without a warning (it lists the copy in
:attr:`Loaded.set_aside`). A complete last record only gets its newline.

**A log that cannot be written stops the writer, losing nothing** (:class:`LogWriteError`, one line naming the
file): a full disk or any other failed write leaves every line before it as it was (a partial last line is a
torn tail, set aside as above when the log is next opened); a log whose file was deleted or replaced while it
was open (its folder removed mid-session) is first restored at its path from the open file, with every line
written so far. No record is taken after either: the writer stops, and says so.

**Every line is validated as a message is** (:func:`experience_from_json`, the rule `irldc_ros.messages` uses): an
experience record's step 0..2³¹−1, its states and action within the domain's
sizes, critique and source in their sets; an update's ``records`` not beyond
the records before it, θ of the domain's feature count, finite and at most
:data:`irldc_core.limits.MAX_WEIGHT` in size. Give :func:`load` the domain's
``n_states``, ``n_actions`` and ``n_features`` for the full check. A bad line
is skipped, counted (:attr:`Loaded.skipped`) and reported (the first
:data:`MAX_WARNINGS` in full), never fatal. Pure Python: no ROS (the reward_estimator node writes it,
the studies and benchmarks read it).
"""

from __future__ import annotations

import errno
import fcntl
import json
import os
import re
import shutil
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import List, Optional

from .estimator import BAD, DEMONSTRATION, GOOD, MODES, NO_CRITIQUE, OWN, Experience
from .failures import ConfigError, write_failed
from .limits import INT32_MAX, MAX_WEIGHT, finite_number, open_regular, shown as _short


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


PREFIX, SUFFIX = "session-", ".jsonl"
TORN = ".torn-"
MAX_LINE_BYTES = 1 << 20        # a θ of 1000 features is ~25 kB
MAX_WARNINGS = 20
# An experience line exactly as ExperienceLog writes it: read without the JSON parser (3× faster; the
# pattern matches only that JSON, with integers as JSON writes them). Any other line is parsed as JSON.
_INT = rb"(-?(?:0|[1-9][0-9]{0,18}))"
_EXPERIENCE_LINE = re.compile(rb'\{"kind": "experience", "step": ' + _INT + rb', "state": ' + _INT + rb', "action": '
                              + _INT + rb', "next_state": ' + _INT + rb', "critique": ' + _INT + rb', "source": '
                              + _INT + rb"\}\r?")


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


DEFAULT_NODE = "/reward_estimator"     # the writer a header without "node" names (logs before 18 Dec 2026)


class LogInUse(OSError):
    """The log is open for appending in another process (another estimator writes it)."""


class LogWriteError(OSError):
    """A line could not be appended (the disk is full, the file was deleted, ...): its one-line message names
    the log, the problem and what became of the lines before (kept); the writer must stop taking records."""


def _new_session_file(directory):
    """``(path, file)`` of a new, empty log in ``directory`` (made if missing), created exclusively: two
    estimators starting in the same second in one directory never get the same file."""
    directory = Path(directory).expanduser()
    try:
        directory.mkdir(parents=True, exist_ok=True)
    except FileExistsError:
        raise ConfigError(f"log_dir {directory}: not a directory") from None
    except OSError as exc:
        raise ConfigError(f"log_dir {directory}: cannot be created ({exc.strerror or exc})") from None
    stamp = time.strftime("%Y%m%dT%H%M%S", time.gmtime())
    for i in range(100_000):                                       # names sort in creation order
        path = directory / f"{PREFIX}{stamp}-{i:03d}{SUFFIX}"
        try:
            fd = os.open(path, os.O_RDWR | os.O_CREAT | os.O_EXCL | os.O_APPEND | getattr(os, "O_CLOEXEC", 0),
                         0o644)
        except FileExistsError:
            continue
        except OSError as exc:
            raise ConfigError(f"log_dir {directory}: cannot write a session log ({exc.strerror or exc})") from None
        return path, os.fdopen(fd, "ab")
    raise ConfigError(f"log_dir {directory}: no free session log name for {stamp}")


def session_node(path) -> Optional[str]:
    """The node that wrote the log ``path`` (its header's ``node``; :data:`DEFAULT_NODE` if it names none),
    ``""`` for an empty file (a log whose header is not written yet, or never was: nobody's), or None when the
    header cannot be read."""
    try:
        fd, _ = open_regular(path)
        with os.fdopen(fd, "rb") as f:
            first = f.readline(MAX_LINE_BYTES + 1)
        if not first:
            return ""
        header = json.loads(first)
    except (OSError, ValueError, RecursionError):
        return None
    if not (isinstance(header, dict) and header.get("kind") == "session"):
        return None
    node = header.get("node", DEFAULT_NODE)
    return node if isinstance(node, str) else None


def latest_session(directory, node=None) -> Optional[Path]:
    """The newest log in ``directory``; with ``node``, the newest that ``node`` wrote (a log whose header
    cannot be read counts as anyone's, so that it is reported, never passed over for an older one; an empty
    one as nobody's)."""
    directory = Path(directory).expanduser()
    if not directory.is_dir():
        return None
    logs = sorted((p for p in directory.glob(f"{PREFIX}*{SUFFIX}") if p.is_file()), reverse=True)
    for path in logs:
        if node is None or session_node(path) in (node, None):
            return path
    return None


class ExperienceLog:
    """Append-only, fsync-ed JSON lines; a torn tail found on opening is set aside (see the module docstring).

    The log is locked (``flock``) while it is open: a second writer gets :class:`LogInUse`, so two estimators
    never append to one log (the lock goes with the process, also when it is killed)."""

    def __init__(self, path, _file=None):
        self.path = Path(path)
        self._file = open(self.path, "a+b") if _file is None else _file      # readable: to restore it (below)
        self.failed = None              # the LogWriteError that stopped it
        try:
            fcntl.flock(self._file.fileno(), fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            self._file.close()
            raise LogInUse(f"{self.path}: in use by another estimator") from None
        except OSError:                 # a file system without locks (some network mounts): written unlocked
            self.locked = False
        else:
            self.locked = True
        st = os.fstat(self._file.fileno())
        self._identity = (st.st_dev, st.st_ino)
        self.set_aside = self._seal_tail()

    @classmethod
    def create(cls, directory, header: dict):
        """A new session log in ``directory`` starting with ``header``; :class:`ConfigError` naming the
        directory when it cannot be made or written."""
        log = cls(*_new_session_file(directory))
        log._write(dict(header, kind="session"))
        return log

    def append_experience(self, e: Experience):
        self._write(dict(kind="experience", **e._asdict()))

    def append_mode(self, step: int, mode: str):
        if mode not in MODES:
            raise ValueError(f"mode: expected one of {', '.join(MODES)}, got {mode!r}")
        self._write(dict(kind="mode", step=int(step), mode=mode))

    def append_update(self, u: Update):
        self._write(dict(kind="update", records=u.records, theta=list(map(float, u.theta)),
                         log_likelihood=float(u.log_likelihood), seconds=float(u.seconds)))

    def _write(self, obj):
        self._append((json.dumps(obj, allow_nan=False) + "\n").encode("utf-8"))

    def _append(self, data: bytes):
        """``data`` at the end of the log, fsync-ed; :class:`LogWriteError` (and no more writes) if it cannot be."""
        if self.failed is not None:
            raise self.failed
        self._still_in_place()
        fd = self._file.fileno()
        try:
            view = memoryview(data)
            while view:
                view = view[os.write(fd, view):]
            os.fsync(fd)
        except OSError as exc:
            self._fail(write_failed(self.path, exc, "cannot append a record",
                                    f"every line before it is kept ({os.fstat(fd).st_size} bytes)"))

    def check(self):
        """:class:`LogWriteError` if the log cannot take more lines: it failed before, or its file is no longer at
        its path (then restored first, see :meth:`_still_in_place`)."""
        if self.failed is not None:
            raise self.failed
        self._still_in_place()

    def _fail(self, exc: OSError):
        self.failed = LogWriteError(exc.errno, exc.strerror, exc.filename)
        raise self.failed

    def _still_in_place(self):
        """The path still names the open file; if the file was deleted (its folder removed) or replaced, put
        what it holds back at the path (or beside it) and fail: no record is written where nobody reads it."""
        try:
            st = os.stat(self.path)
            if (st.st_dev, st.st_ino) == self._identity:
                return
            gone, where = "replaced by another file", _free_copy_path(self.path, ".restored-")
        except FileNotFoundError:
            gone, where = "deleted" + (" with its folder" if not self.path.parent.exists() else ""), self.path
        except OSError as exc:
            self._fail(write_failed(self.path, exc, "cannot check the log"))
        try:
            where.parent.mkdir(parents=True, exist_ok=True)
            with open(where, "xb") as out:
                size = os.fstat(self._file.fileno()).st_size
                offset = 0
                while offset < size:
                    chunk = os.pread(self._file.fileno(), min(1 << 20, size - offset), offset)
                    if not chunk:
                        break
                    out.write(chunk)
                    offset += len(chunk)
                out.flush()
                os.fsync(out.fileno())
        except OSError as exc:
            self._fail(write_failed(where, exc, f"the session log was {gone} while the estimator wrote it, and "
                                                "cannot be restored", "its records are lost with the process"))
        self._fail(OSError(errno.ENOENT, f"{gone} while the estimator wrote it; restored "
                           + ("there" if where == self.path else f"as {where}")
                           + f" with every line written before ({offset} bytes); no record is taken after it",
                           str(self.path)))

    def _seal_tail(self) -> Optional[Path]:
        """Make the log end in a newline before appending; the path of the torn bytes' copy (or None)."""
        f = self._file
        size = os.fstat(f.fileno()).st_size
        if size == 0:
            return None
        with open(self.path, "rb") as r:
            r.seek(size - 1)
            if r.read(1) == b"\n":
                return None
            start = _last_line_start(r, size)
            r.seek(start)
            tail = r.read(min(size - start, MAX_LINE_BYTES + 1))
            if size - start <= MAX_LINE_BYTES and _is_json_object(tail):
                self._append(b"\n")                 # a complete record without its newline: keep it
                return None
            copy = _free_copy_path(self.path)
            with open(copy, "xb") as out:           # the torn bytes, byte for byte
                r.seek(start)
                shutil.copyfileobj(r, out, length=1 << 20)
                out.flush()
                os.fsync(out.fileno())
        self._append(b"\n")
        self._write({"kind": "torn", "bytes": size - start, "copy": copy.name})
        return copy

    def close(self):
        if not self._file.closed:
            self._file.close()


def _last_line_start(r, size, block=1 << 16):
    """The offset just after the last newline of the file (0 if it has none)."""
    end = size
    while end > 0:
        begin = max(0, end - block)
        r.seek(begin)
        chunk = r.read(end - begin)
        i = chunk.rfind(b"\n")
        if i >= 0:
            return begin + i + 1
        end = begin
    return 0


def _free_copy_path(path: Path, infix=TORN) -> Path:
    n = 1
    while Path(f"{path}{infix}{n}").exists():
        n += 1
    return Path(f"{path}{infix}{n}")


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
