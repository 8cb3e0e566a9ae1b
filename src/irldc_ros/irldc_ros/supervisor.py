"""The process supervisor of ``irldc-session``: the node processes it starts, watches and stops.

Each child logs to its own file, appended to (a session run again into an unfinished ``--out``
never truncates the log of the one before; its part starts after a line naming the new start);
:meth:`Children.check` raises :class:`SessionFailed` (naming the child, its exit status and the
tail of its log) when one dies unasked or the session has run out of time, and
:class:`NodeRefused` (its one line, exit status 2 for the session) when one exited refusing its
configuration; :meth:`Children.stop` stops every child, whatever happened.
"""

from __future__ import annotations

import os
import signal
import subprocess
import time
from pathlib import Path

from irldc_core.failures import CONFIG_ERROR_STATUS, ConfigError

LOG_TAIL_LINES = 20


class SessionFailed(RuntimeError):
    """A child died, or the session ran out of time: the message says which and where its log is."""


class NodeRefused(ConfigError):
    """A child exited refusing its configuration (status 2): the message is its one line and where its log is."""


def ros_argv(exe_path, ros_args, params):
    """The command line of a node: its executable, ``ros_args``, then ``-p name:=value`` for each of ``params``."""
    return [str(exe_path)] + ros_args + [a for k, v in params.items() for a in ("-p", f"{k}:={ros_value(v)}")]


def ros_value(v):
    """A parameter value as ``-p`` spells it (booleans in lower case)."""
    if isinstance(v, bool):
        return "true" if v else "false"
    return str(v)


def log_tail(path, lines=LOG_TAIL_LINES, start=0):
    """The last ``lines`` lines of a log file from byte ``start`` on ("" if it cannot be read)."""
    try:
        with open(path, "rb") as f:
            f.seek(start)
            return "".join(f.read().decode(errors="replace").splitlines(True)[-lines:])
    except OSError:
        return ""


class Children:
    """The node processes; stopped with SIGINT, then SIGTERM, then SIGKILL, whatever happens.

    ``timeout``: seconds from construction after which :meth:`check` gives up (``inf``: never);
    ``logs``: the folder the node logs are in, for the message.
    """

    def __init__(self, timeout=float("inf"), logs="."):
        self.procs = {}
        self.starts = {}               # name -> where this run's part of its log begins (bytes)
        self.finished = set()          # names that were meant to exit (collect_transitions)
        self.timeout, self.logs = timeout, logs
        self.started = time.monotonic()

    def start(self, name, argv, log_path, *, terminal=False):
        """``terminal``: the child keeps this terminal (the keyboard teacher); otherwise it logs to ``log_path``
        (appended: an earlier run's log there is kept, this run's part follows a line saying when it started)."""
        log = open(os.devnull if terminal else log_path, "a")
        if log.tell() > 0:
            log.write(f"\n--- {time.strftime('%Y-%m-%dT%H:%M:%S%z')}: {name} started again (a new session); "
                      "the lines above are an earlier run's ---\n")
            log.flush()
        self.starts[name] = log.tell()
        out = {} if terminal else {"stdout": log, "stderr": subprocess.STDOUT, "stdin": subprocess.DEVNULL}
        self.procs[name] = (subprocess.Popen(argv, **out), log, log_path)
        return self.procs[name][0]

    def tail(self, name, lines=LOG_TAIL_LINES):
        """The last ``lines`` lines of what child ``name`` logged in this run."""
        return log_tail(self.procs[name][2], lines, start=self.starts.get(name, 0))

    def refused(self, name):
        """:class:`NodeRefused` for child ``name``, which exited with status 2: its last line and its log."""
        last = self.tail(name).strip().splitlines() if Path(self.procs[name][2]).is_file() else []
        return NodeRefused((last[-1] if last else f"{name} refused its configuration")
                           + (f" (its log is {self.procs[name][2]})" if last else " (it wrote to the terminal)"))

    def dead(self):
        """``(name, exit status, log path)`` of each child that has exited without being meant to."""
        return [(name, p.returncode, path) for name, (p, _, path) in self.procs.items()
                if name not in self.finished and p.poll() is not None]

    def check(self, what):
        """Raise :class:`SessionFailed` if a child has died or the time is up (``what``: what the session was
        doing); :class:`NodeRefused` if it exited refusing its configuration."""
        dead = self.dead()
        if dead:
            name, code, path = dead[0]
            if code == CONFIG_ERROR_STATUS:
                raise self.refused(name)
            raise SessionFailed(f"{name} exited with status {code}; its log is {path}\n{self.tail(name)}")
        if time.monotonic() - self.started > self.timeout:
            raise SessionFailed(f"no result after {self.timeout:.0f} s ({what}); node logs in {self.logs}")

    def stop(self, grace=5.0):
        """SIGINT (as Ctrl-C would), then SIGTERM, then SIGKILL, each after ``grace`` seconds."""
        for sig in (signal.SIGINT, signal.SIGTERM, signal.SIGKILL):
            running = [p for p, _, _ in self.procs.values() if p.poll() is None]
            for p in running:
                p.send_signal(sig)
            deadline = time.monotonic() + grace
            for p in running:
                try:
                    p.wait(timeout=max(0.1, deadline - time.monotonic()))
                except subprocess.TimeoutExpired:
                    pass
        for _, log, _ in self.procs.values():
            log.close()
