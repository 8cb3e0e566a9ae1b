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
import shutil
import time
from pathlib import Path
from typing import Optional

from .estimator import MODES, Experience
from .failures import ConfigError, write_failed
# Reading is its own module; re-exported, the log's API is this module's.
from .experience_log_load import (MAX_LINE_BYTES, MAX_WARNINGS, OTHER_KINDS, Loaded, Update,  # noqa: F401
                                  _is_json_object, experience_from_json, load)
from .limits import open_regular


PREFIX, SUFFIX = "session-", ".jsonl"
TORN = ".torn-"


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
