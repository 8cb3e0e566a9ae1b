"""A pseudo-terminal for teleop_key (grid, arena or highway): the test holds the master side, the
teleop's stdin/stdout is the slave."""

from __future__ import annotations

import os
import select
import time

from irldc_core.domains.highway_view import strip_ansi


class Terminal:
    """The master side of a pty whose slave is the teleop's stdin/stdout."""

    def __init__(self):
        self.master, self.slave = os.openpty()
        self.output = ""

    def read(self, seconds=0.2):
        end = time.monotonic() + seconds
        while time.monotonic() < end:
            ready, _, _ = select.select([self.master], [], [], 0.05)
            if ready:
                try:
                    self.output += os.read(self.master, 65536).decode(errors="replace")
                except OSError:
                    break
        return self.output

    @property
    def plain(self):
        """What a person sees, colours removed (the pty turns \\n into \\r\\n)."""
        return strip_ansi(self.output).replace("\r\n", "\n")

    def wait_for_text(self, text, timeout=30):
        end = time.monotonic() + timeout
        while time.monotonic() < end:
            self.read(0.1)
            if text in self.plain:
                return
        raise AssertionError(f"{text!r} never appeared; terminal shows:\n{self.plain}")

    def press(self, keys):
        os.write(self.master, keys.encode())

    def close(self):
        os.close(self.master)
        os.close(self.slave)
