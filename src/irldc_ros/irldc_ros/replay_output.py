"""Where ``irldc-replay`` writes its result, and what it never writes over: the bag itself, a symbolic link, a
file that is not an earlier irldc-replay result (:data:`RESULT_MARKER`). Written atomically."""

from __future__ import annotations

import json
import os
import re
import stat
from pathlib import Path

from irldc_core.limits import write_replacing

RESULT_MARKER = "irldc_replay"          # the key that marks a result of this program; its value, the format
RESULT_FORMAT = 1
LEGACY_RESULT_KEYS = {"bag", "storage", "session", "schedule", "features", "theta", "log_likelihood"}  # unmarked
MAX_RESULT_BYTES = 64 << 20             # a larger file is not taken for an earlier result
DEFAULT_DIR = Path("out/replay")


class OutputError(ValueError):
    """A result file irldc-replay will not write; said as ``<path>: <problem>``."""

    def __init__(self, path, problem):
        super().__init__(f"{path}: {problem}")


def earlier_result(path):
    """The irldc-replay result (a dict) in the existing regular file ``path``, or None if it holds anything else."""
    try:
        if path.stat().st_size > MAX_RESULT_BYTES:
            return None
        doc = json.loads(path.read_bytes().decode("utf-8"))
    except (ValueError, RecursionError):                       # not UTF-8, not JSON, nested too deeply
        return None
    if isinstance(doc, dict) and (isinstance(doc.get(RESULT_MARKER), int) or LEGACY_RESULT_KEYS <= doc.keys()):
        return doc
    return None


def check_output(out, bag):
    """The earlier result at ``out`` (None if there is no file): :class:`OutputError` if ``out`` is in the bag
    ``bag`` (or in another rosbag2 directory), under a path that is not a directory, or holds anything but an
    earlier irldc-replay result."""
    parent = out.parent
    while not parent.exists() and parent != parent.parent:    # the first existing folder on the way
        parent = parent.parent
    if not parent.is_dir():
        raise OutputError(out, f"cannot write: {parent} is not a directory")
    if (out.parent.resolve() / out.name).is_relative_to(Path(bag).resolve()):
        raise OutputError(out, f"is in the bag {bag}: irldc-replay never writes into a recording")
    if (out.parent / "metadata.yaml").is_file():
        raise OutputError(out, f"is in the bag {out.parent}: irldc-replay never writes into a recording")
    try:
        mode = out.lstat().st_mode
    except FileNotFoundError:
        return None
    if stat.S_ISLNK(mode):
        raise OutputError(out, "is a symbolic link: not writing through it (pass the file it names)")
    if not stat.S_ISREG(mode):
        raise OutputError(out, f"exists and is {'a directory' if stat.S_ISDIR(mode) else 'not a regular file'}: "
                               "not writing there")
    previous = earlier_result(out)
    if previous is None:
        raise OutputError(out, "exists and is not an irldc-replay result: not writing over it (pass another --json)")
    return previous


def default_output(result):
    """``out/replay/<bag>-<session id>.json`` (``<bag>.json`` without a session id); ``-2``, ``-3``, … when that
    holds another bag's result or another file. The same bag's earlier result is replaced."""
    name = Path(result["bag_dir"]).name or "bag"
    session = re.sub(r"[^A-Za-z0-9._-]+", "_", str(result["session"] or ""))[:120].strip("._")
    stem = name if not session or session == name else f"{name}-{session}"
    for n in range(1, 1000):
        out = DEFAULT_DIR / (f"{stem}.json" if n == 1 else f"{stem}-{n}.json")
        try:
            previous = check_output(out, result["bag"])
        except OutputError:
            if not os.path.lexists(out):                       # not a taken name: a path that cannot be written
                raise
            continue
        if previous is None or _same_bag(previous, result["bag_dir"]):
            return out
    raise OutputError(DEFAULT_DIR / f"{stem}.json", "taken, and so are its 998 numbered variants: pass --json FILE")


def _same_bag(previous, bag_dir):
    recorded = previous.get("bag_dir")
    if not isinstance(recorded, str):                          # a result from before bag_dir
        recorded = str(Path(str(previous.get("bag"))).resolve())
    return recorded == bag_dir


def write_result(out, result, bag):
    """``result`` as JSON in ``out``, atomically (a temporary file beside it, then ``os.replace``), after
    :func:`check_output`; an OSError is ``<out>: cannot write: ...``."""
    check_output(out, bag)
    try:
        out.parent.mkdir(parents=True, exist_ok=True)
        write_replacing(out, json.dumps(result, indent=2).encode("utf-8"))
    except OSError as exc:                  # said by the one rule as "irldc-replay: <out>: cannot write: ..."
        raise OSError(exc.errno, f"cannot write: {exc.strerror or exc}", str(out)) from None
