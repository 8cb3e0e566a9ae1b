"""The estimator's durable session log (ARCHITECTURE.md, "Durability").

One JSON-lines file per session in a log directory,
``session-<UTC time>-<n>.jsonl``. Every line is written, flushed and
``os.fsync``-ed before the estimator counts what it records, so a crash loses
nothing that was acknowledged:

    {"kind": "session", "id": ..., "domain_file": ..., "domain_sha256": ..., "started": ..., "parameters": {...}}
    {"kind": "experience", "step": 3, "state": 12, "action": 0, "next_state": 22, "critique": 1, "source": 1}
    {"kind": "update", "records": 40, "theta": [...], "log_likelihood": -51.2, "seconds": 0.21}

``update`` lines keep the θ each MLIRLDC update reached, so a restarted
estimator warm-starts from exactly the θ it had. On reload a torn last line
(the crash came mid-write) is reported and cut off; any other unreadable line
is reported and skipped. Pure Python: no ROS.
"""

from __future__ import annotations

import json
import math
import os
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import List, Optional

from .messages import Experience, experience_from_json

PREFIX, SUFFIX = "session-", ".jsonl"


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


def new_session_path(directory) -> Path:
    directory = Path(directory).expanduser()
    directory.mkdir(parents=True, exist_ok=True)
    stamp = time.strftime("%Y%m%dT%H%M%S", time.gmtime())
    i = 0
    while (directory / f"{PREFIX}{stamp}-{i:03d}{SUFFIX}").exists():
        i += 1
    return directory / f"{PREFIX}{stamp}-{i:03d}{SUFFIX}"      # names sort in creation order


def latest_session(directory) -> Optional[Path]:
    directory = Path(directory).expanduser()
    if not directory.is_dir():
        return None
    logs = sorted(p for p in directory.glob(f"{PREFIX}*{SUFFIX}") if p.is_file())
    return logs[-1] if logs else None


class ExperienceLog:
    """Append-only, fsync-ed JSON lines."""

    def __init__(self, path):
        self.path = Path(path)
        self._file = open(self.path, "a", encoding="utf-8")

    @classmethod
    def create(cls, directory, header: dict):
        log = cls(new_session_path(directory))
        log._write(dict(header, kind="session"))
        return log

    def append_experience(self, e: Experience):
        self._write(dict(kind="experience", **e._asdict()))

    def append_update(self, u: Update):
        self._write(dict(kind="update", records=u.records, theta=list(map(float, u.theta)),
                         log_likelihood=float(u.log_likelihood), seconds=float(u.seconds)))

    def _write(self, obj):
        self._file.write(json.dumps(obj, allow_nan=False) + "\n")
        self._file.flush()
        os.fsync(self._file.fileno())

    def close(self):
        if not self._file.closed:
            self._file.close()


def load(path) -> Loaded:
    """Read a session log; a torn last line is cut off (and reported), other bad lines skipped."""
    path = Path(path)
    data = path.read_bytes()
    out = Loaded(path, {})
    if data and not data.endswith(b"\n"):
        cut = data.rfind(b"\n") + 1
        out.warnings.append(f"{path}: torn last line ({len(data) - cut} bytes, the write was interrupted): dropped")
        with open(path, "r+b") as f:
            f.truncate(cut)
            f.flush()
            os.fsync(f.fileno())
        data = data[:cut]
    for number, raw in enumerate(data.decode("utf-8", errors="replace").splitlines(), start=1):
        try:
            obj = json.loads(raw)
            kind = obj.get("kind") if isinstance(obj, dict) else None
            if kind == "session" and number == 1:
                out.header = obj
            elif kind == "experience":
                out.experience.append(experience_from_json(obj))
            elif kind == "update":
                theta = obj["theta"]
                if not isinstance(theta, list) or not all(isinstance(v, (int, float)) and math.isfinite(v)
                                                          for v in theta):
                    raise ValueError("theta: expected a list of finite numbers")
                out.updates.append(Update(int(obj["records"]), [float(v) for v in theta],
                                          float(obj["log_likelihood"]), float(obj["seconds"])))
            else:
                raise ValueError(f"unexpected kind {kind!r}")
        except (ValueError, KeyError, TypeError) as exc:
            out.warnings.append(f"{path}: line {number}: {exc}: skipped")
    return out
