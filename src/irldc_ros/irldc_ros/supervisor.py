"""The process supervisor of ``irldc-session``: the node processes it starts, watches and stops.

Each child logs to its own file, appended to (a session run again into an unfinished ``--out``
never truncates the log of the one before; its part starts after a line naming the new start). Its output
comes through a pipe that this process copies to the file (:class:`_LogCopy`), keeping the last lines in
memory: when the file cannot be written (a full disk) the child's last words still reach the session's
message, and :meth:`Children.check` fails naming the file;
:meth:`Children.check` raises :class:`SessionFailed` (naming the child, its exit status and the
tail of its log) when one dies unasked or the session has run out of time, and
:class:`NodeRefused` (its one line, exit status 2 for the session) when one exited refusing its
configuration; a child started with ``may_end`` (a person's teacher) that exits with status 0 has
ended the session instead (:attr:`Children.ended`); :meth:`Children.stop` stops every child (or the
ones named), whatever happened.

A node's parameters reach it in a parameters file (:func:`node_argv`), never as ``-p name:=value``:
the command line parses each value as YAML, so a folder named ``run #3`` would arrive as ``run``.
"""

from __future__ import annotations

import collections
import os
import signal
import subprocess
import threading
import time
from pathlib import Path

import yaml

from irldc_core.failures import CONFIG_ERROR_STATUS, ConfigError, write_failed

LOG_TAIL_LINES = 20


class SessionFailed(RuntimeError):
    """A child died, or the session ran out of time: the message says which and where its log is."""


class NodeRefused(ConfigError):
    """A child exited refusing its configuration (status 2): the message is its one line and where its log is."""


def ros_argv(exe_path, ros_args, params):
    """The command line of a node: its executable, ``ros_args``, then ``-p name:=value`` for each of ``params``."""
    return [str(exe_path)] + ros_args + [a for k, v in params.items() for a in ("-p", f"{k}:={ros_value(v)}")]


def node_argv(exe_path, ros_args, params, params_file):
    """The command line of a node: its executable, ``ros_args``, then ``--params-file params_file``, written here
    with ``params`` (``{name: value}``, for the node whatever its name) as YAML quotes them."""
    path = Path(params_file)
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(yaml.safe_dump({"/**": {"ros__parameters": dict(params)}}, allow_unicode=True))
    except OSError as exc:
        raise write_failed(path, exc, "cannot write the node's parameters") from None
    args = list(ros_args) if ros_args else ["--ros-args"]
    return [str(exe_path)] + args + ["--params-file", str(path)]


def ros_value(v):
    """A parameter value as ``-p`` spells it (booleans in lower case)."""
    if isinstance(v, bool):
        return "true" if v else "false"
    return str(v)


class _LogCopy(threading.Thread):
    """Copies a child's output (a pipe) to its log file line by line, keeping the last lines; a write that fails
    is kept (:attr:`failure`, naming the file) and the rest is still read, so the child never blocks."""

    def __init__(self, name, pipe, log, path):
        super().__init__(daemon=True, name=f"log {name}")
        self.pipe, self.log, self.path = pipe, log, path
        self.last = collections.deque(maxlen=LOG_TAIL_LINES)
        self.failure = None

    def run(self):
        for line in iter(self.pipe.readline, b""):
            self.last.append(line.decode(errors="replace"))
            if self.failure is None:
                try:
                    self.log.write(line)
                except OSError as exc:
                    self.failure = write_failed(self.path, exc, "cannot write the node's log",
                                                "its lines before are kept")
                except ValueError:          # closed by Children.stop (a grandchild still held the pipe)
                    pass
        self.pipe.close()

    def tail(self, lines=LOG_TAIL_LINES):
        return "".join(list(self.last)[-lines:])


class Children:
    """The node processes; stopped with SIGINT, then SIGTERM, then SIGKILL, whatever happens.

    ``timeout``: seconds from construction after which :meth:`check` gives up (``inf``: never);
    ``logs``: the folder the node logs are in, for the message.
    """

    def __init__(self, timeout=float("inf"), logs="."):
        self.procs = {}
        self.copies = {}               # name -> the _LogCopy of its output (not for a child on the terminal)
        self.finished = set()          # names that were meant to exit (collect_transitions)
        self.may_end = set()           # names whose exit with status 0 ends the session (a person's teacher)
        self.ended = []                # of them, the ones that have
        self.terminal = set()          # names that keep this terminal (no log file)
        self.timeout, self.logs = timeout, logs
        self.started = time.monotonic()

    def start(self, name, argv, log_path, *, terminal=False, may_end=False):
        """``terminal``: the child keeps this terminal (the keyboard teacher); otherwise it logs to ``log_path``
        (appended: an earlier run's log there is kept, this run's part follows a line saying when it started).
        ``may_end``: its exit with status 0 ends the session (the person quit), not a failure."""
        if terminal:
            self.terminal.add(name)
        if may_end:
            self.may_end.add(name)
        try:
            log = open(os.devnull if terminal else log_path, "ab", buffering=0)   # nothing held back to fail later
            if log.tell() > 0:
                log.write(f"\n--- {time.strftime('%Y-%m-%dT%H:%M:%S%z')}: {name} started again (a new session); "
                          "the lines above are an earlier run's ---\n".encode())
                log.flush()
        except OSError as exc:
            raise write_failed(log_path, exc, "cannot write the node's log") from None
        out = {} if terminal else {"stdout": subprocess.PIPE, "stderr": subprocess.STDOUT, "stdin": subprocess.DEVNULL}
        proc = subprocess.Popen(argv, **out)
        if not terminal:
            self.copies[name] = _LogCopy(name, proc.stdout, log, log_path)
            self.copies[name].start()
        self.procs[name] = (proc, log, log_path)
        return proc

    def tail(self, name, lines=LOG_TAIL_LINES):
        """The last ``lines`` lines of what child ``name`` logged in this run."""
        copy = self.copies.get(name)
        if copy is not None and self.procs[name][0].poll() is not None:
            copy.join(1.0)                  # its last words, still in the pipe
        return "" if copy is None else copy.tail(lines)

    def refused(self, name):
        """:class:`NodeRefused` for child ``name``, which exited with status 2: its last line and its log."""
        last = self.tail(name).strip().splitlines()
        return NodeRefused((last[-1] if last else f"{name} refused its configuration")
                           + (f" (its log is {self.procs[name][2]})" if last else " (it wrote to the terminal)"))

    def dead(self):
        """``(name, exit status, log path)`` of each child that has exited without being meant to; a ``may_end``
        child that exited with status 0 is moved to :attr:`ended` instead."""
        out = []
        for name, (p, _, path) in self.procs.items():
            if name in self.finished or p.poll() is None:
                continue
            if name in self.may_end and p.returncode == 0:
                self.finished.add(name)
                self.ended.append(name)
                continue
            out.append((name, p.returncode, path))
        return out

    def where(self, name):
        """Where child ``name``'s output is, for a message: its log, or the terminal."""
        return "it wrote to the terminal" if name in self.terminal else f"its log is {self.procs[name][2]}"

    def check(self, what):
        """Raise :class:`SessionFailed` if a child has died or the time is up (``what``: what the session was
        doing); :class:`NodeRefused` if it exited refusing its configuration."""
        dead = self.dead()
        if dead:
            name, code, path = dead[0]
            if code == CONFIG_ERROR_STATUS:
                raise self.refused(name)
            tail = "" if name in self.terminal else self.tail(name)
            last = (tail.strip().splitlines() or [""])[-1]
            if last.startswith(f"{name}: "):        # its own one-line failure (irldc_core.failures): that line
                raise SessionFailed(f"{name} exited with status {code}: {last[len(name) + 2:]}; {self.where(name)}")
            raise SessionFailed(f"{name} exited with status {code}; {self.where(name)}" + (tail and f"\n{tail}"))
        for copy in self.copies.values():
            if copy.failure is not None:
                raise copy.failure
        if time.monotonic() - self.started > self.timeout:
            raise SessionFailed(f"no result after {self.timeout:.0f} s ({what}); node logs in {self.logs}")

    def stop(self, grace=5.0, names=None):
        """SIGINT (as Ctrl-C would), then SIGTERM, then SIGKILL, each after ``grace`` seconds; to every child, or
        to those ``names`` (which are then meant to have exited)."""
        if names is not None:
            self.finished.update(names)
        chosen = [v for k, v in self.procs.items() if names is None or k in names]
        for sig in (signal.SIGINT, signal.SIGTERM, signal.SIGKILL):
            running = [p for p, _, _ in chosen if p.poll() is None]
            for p in running:
                p.send_signal(sig)
            deadline = time.monotonic() + grace
            for p in running:
                try:
                    p.wait(timeout=max(0.1, deadline - time.monotonic()))
                except subprocess.TimeoutExpired:
                    pass
        for name, (_, log, _) in self.procs.items():
            if names is None or name in names:
                if name in self.copies:
                    self.copies[name].join(2.0)      # the child's last lines, to the end of its pipe
                log.close()
