"""A real pseudo-terminal for driving ``irldc-highway`` as a person would."""

import fcntl
import os
import select
import shutil
import struct
import subprocess
import termios
import time
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]


def _find_program():
    found = shutil.which("irldc-highway")
    if found:
        return found
    installed = ROOT / "install" / "irldc_core" / "lib" / "irldc_core" / "irldc-highway"
    if installed.exists():
        return str(installed)
    pytest.fail("irldc-highway is not installed: run ./project setup")


class Terminal:
    """``irldc-highway`` on the slave side of a pty; the test types on the master side."""

    def __init__(self, args, rows=40, cols=120):
        self.master, self.slave = os.openpty()
        fcntl.ioctl(self.slave, termios.TIOCSWINSZ, struct.pack("HHHH", rows, cols, 0, 0))
        self.initial_attrs = termios.tcgetattr(self.slave)
        self.output = ""
        self.cursor = 0             # end of the last text read_until matched
        # setsid(1) --ctty: a new session whose controlling terminal is the pty, so Ctrl-C is a SIGINT. Not a
        # preexec_fn: Python code between fork and exec is unsafe in a process with threads (an xdist worker's).
        self.proc = subprocess.Popen(
            ["setsid", "--ctty", "--wait", _find_program(), *args], stdin=self.slave, stdout=self.slave,
            stderr=self.slave, close_fds=True)

    def attrs(self):
        return termios.tcgetattr(self.slave)

    def send(self, keys):
        os.write(self.master, keys.encode() if isinstance(keys, str) else keys)

    def read_until(self, text, timeout=30.0):
        """Output from the end of the previous match up to and including the next ``text``."""
        start = self.cursor
        deadline = time.monotonic() + timeout
        while text not in self.output[start:]:
            left = deadline - time.monotonic()
            if left <= 0:
                raise AssertionError(f"no {text!r} within {timeout} s; the screen ends with:\n"
                                     f"{self.output[-2000:]}")
            self._pump(min(left, 0.2))
        self.cursor = self.output.index(text, start) + len(text)
        return self.output[start:self.cursor]

    def _pump(self, timeout):
        ready, _, _ = select.select([self.master], [], [], timeout)
        if ready:
            try:
                data = os.read(self.master, 65536)
            except OSError:         # EIO: the program exited and closed its side
                return False
            self.output += data.decode("utf-8", errors="replace")
            return bool(data)
        return False

    def wait(self, timeout=30.0):
        deadline = time.monotonic() + timeout
        while self.proc.poll() is None and time.monotonic() < deadline:
            self._pump(0.1)
        while self._pump(0.05):
            pass
        try:
            return self.proc.wait(timeout=max(0.1, deadline - time.monotonic()))
        except subprocess.TimeoutExpired:
            raise AssertionError(f"irldc-highway still running after {timeout} s; the screen ends with:\n"
                                 f"{self.output[-2000:]}") from None

    def close(self):
        if self.proc.poll() is None:
            self.proc.kill()
            self.proc.wait(timeout=10)
        for fd in (self.master, self.slave):
            try:
                os.close(fd)
            except OSError:
                pass


@pytest.fixture
def terminal():
    """A factory: ``terminal(args)`` starts ``irldc-highway`` on a fresh pty; closed at the end."""
    opened = []

    def start(args):
        term = Terminal(args)
        opened.append(term)
        return term

    yield start
    for term in opened:
        term.close()
