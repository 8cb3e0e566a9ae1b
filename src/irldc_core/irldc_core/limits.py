"""Size limits on external inputs, said once (irldc_ros reuses them; irldc_core never imports irldc_ros).

- :data:`MAX_ELEMENTS`: the largest array a message may carry. The policy π is the
  largest (``n_states × n_actions``), so a domain whose π exceeds it can never be
  served: :func:`check_policy_size` refuses it when the domain file is read, before
  anything is allocated (with 5 actions: at most 200 000 states).
- :data:`MAX_WEIGHT`: the largest ``|θ_i|`` accepted from a file (domain files, session logs).
- :data:`INT32_MAX`: steps and states travel as int32 (ARCHITECTURE.md, "Topics"): nothing beyond it
  is a valid record, on a topic or in a session log.
- :func:`read_regular_file`: a file's bytes, read only if it is a regular file of at most
  ``limit`` bytes (a FIFO or ``/dev/zero`` is refused at once, not waited on or read forever).
- :func:`finite_number` and :func:`shown`: the number test and the short repr every
  validator of an input uses.
"""

from __future__ import annotations

import math
import os
import stat
from pathlib import Path

MAX_ELEMENTS = 1_000_000
MAX_WEIGHT = 1e6
INT32_MAX = 2 ** 31 - 1
MAX_SECONDS = 60.0          # the longest critique window, grace, step period or reaction time of a teacher


class TooLarge(ValueError):
    """An input beyond a limit; the text says the figure and the limit."""


def check_policy_size(n_states: int, n_actions: int) -> None:
    """:class:`TooLarge` when π (``n_states × n_actions``) would exceed :data:`MAX_ELEMENTS`."""
    if n_states * n_actions > MAX_ELEMENTS:
        raise TooLarge(f"{n_states} states × {n_actions} actions is a policy of {n_states * n_actions} "
                       f"entries, more than the {MAX_ELEMENTS} a message can carry "
                       f"(at most {MAX_ELEMENTS // max(n_actions, 1)} states)")


def open_regular(path, flags=os.O_RDONLY):
    """``(fd, stat)`` of ``path`` opened without blocking; OSError, or ValueError if it is not a regular file."""
    fd = os.open(path, flags | os.O_NONBLOCK | getattr(os, "O_CLOEXEC", 0))
    try:
        st = os.fstat(fd)
        if not stat.S_ISREG(st.st_mode):
            raise ValueError("not a regular file")
    except BaseException:
        os.close(fd)
        raise
    return fd, st


def read_regular_file(path, limit: int) -> bytes:
    """The bytes of ``path``: OSError if unreadable, ValueError if not a regular file or over ``limit`` bytes."""
    fd, st = open_regular(path)
    with os.fdopen(fd, "rb") as f:
        if st.st_size > limit:
            raise TooLarge(f"{st.st_size} bytes, more than the {limit} accepted")
        data = f.read(limit + 1)
    if len(data) > limit:                       # grew while being read
        raise TooLarge(f"more than the {limit} bytes accepted")
    return data


def write_replacing(path, data: bytes) -> None:
    """``data`` into ``path`` atomically: a uniquely named temporary file beside it, fsync-ed, then renamed over
    it, so a reader or a kill mid-write never sees half a file (the temporary file is removed on failure)."""
    import tempfile

    path = Path(path)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    try:
        with os.fdopen(fd, "wb") as f:
            f.write(data)
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


def finite_number(value) -> bool:
    """An int or float (not a bool) that is finite — an integer beyond any float is not."""
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        return False
    try:
        return math.isfinite(value)
    except OverflowError:
        return False


def shown(value, limit=40) -> str:
    """A value for an error message: its repr, at most ``limit`` characters (a 10⁴⁰⁰ is ``1e+400``)."""
    if isinstance(value, int) and not isinstance(value, bool) and abs(value) >= 10 ** 30:
        text = f"{value:.3g}" if abs(value) < 10 ** 308 else f"an integer of {value.bit_length()} bits"
    else:
        text = repr(value)
    return text if len(text) <= limit else text[:limit] + "…"
