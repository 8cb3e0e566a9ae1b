"""Domain files: the YAML that configures sim, learner, estimator and teachers.

Read with ``yaml.safe_load`` and validated at the boundary (ARCHITECTURE.md,
"State and action numbering"); every problem raises :class:`DomainError`
naming the file and the field.
"""

from __future__ import annotations

import hashlib
import math
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path
from typing import Any, Mapping, Optional, Tuple

import yaml

KINDS = ("grid", "arena", "highway")
DEFAULT_ACTIONS = {
    "grid": ("up", "down", "left", "right", "stay"),
    "arena": ("forward", "backward", "rotate_cw", "rotate_ccw", "stay"),
}


class DomainError(ValueError):
    """A domain file is unreadable or breaks the contract; the message names file and field."""

    def __init__(self, source, field_name, problem):
        self.source, self.field, self.problem = str(source), field_name, problem
        where = f"{self.source}: {field_name}" if field_name else self.source
        super().__init__(f"{where}: {problem}")


@dataclass(frozen=True)
class DomainSpec:
    name: str
    kind: str
    rows: int
    cols: int
    features: Tuple[str, ...]
    cell_features: Tuple[Tuple[str, ...], ...]   # [row][col] feature name, row 0 at the bottom
    goal: Tuple[str, ...]
    start: Any                                   # "uniform" or tuple of (row, col[, heading])
    true_theta: Optional[Tuple[float, ...]]      # in `features` order, or None
    actions: Tuple[str, ...]
    failure: float
    gamma: float
    cell_size: Optional[float]
    source: str
    sha256: str
    raw: Mapping[str, Any] = field(repr=False, compare=False, default_factory=dict)

    def cell(self, row, col):
        return self.cell_features[row][col]


def builtin_domain_path(name):
    """Path of a domain file shipped with irldc_core (``grid_10x10``, ...)."""
    ref = resources.files("irldc_core.domains") / "data" / f"{name}.yaml"
    return Path(str(ref))


def load_domain(path_or_name) -> DomainSpec:
    """Load and validate a domain file; a bare name refers to a shipped domain."""
    path = Path(path_or_name)
    if not path.suffix and not path.exists():
        path = builtin_domain_path(str(path_or_name))
    try:
        text = path.read_bytes()
    except OSError as exc:
        raise DomainError(path, None, f"cannot read: {exc.strerror or exc}") from None
    try:
        data = yaml.safe_load(text)
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        where = f" at line {mark.line + 1}" if mark is not None else ""
        raise DomainError(path, None, f"not valid YAML{where}") from None
    return parse_domain(data, source=str(path), sha256=hashlib.sha256(text).hexdigest())


def parse_domain(data, source="<domain>", sha256="") -> DomainSpec:
    if not isinstance(data, dict):
        raise DomainError(source, None, "expected a mapping at the top level")

    def need(key, kind):
        if key not in data:
            raise DomainError(source, key, "missing")
        value = data[key]
        if not isinstance(value, kind) or isinstance(value, bool) and kind is not bool:
            raise DomainError(source, key, f"expected {_kind_name(kind)}, got {type(value).__name__}")
        return value

    name = str(need("name", str))
    kind = need("kind", str)
    if kind not in KINDS:
        raise DomainError(source, "kind", f"expected one of {', '.join(KINDS)}, got {kind!r}")
    if kind == "highway":
        # The highway domain is generated, not drawn: only the common keys are checked here.
        return DomainSpec(name, kind, 0, 0, tuple(map(str, data.get("features", ()))), (), (), "uniform",
                          None, tuple(data.get("actions", ())), 0.0, float(data.get("gamma", 0.95)),
                          None, source, sha256, data)
    rows, cols = need("rows", int), need("cols", int)
    if rows < 1 or cols < 1:
        raise DomainError(source, "rows" if rows < 1 else "cols", "must be a positive integer")
    features = need("features", list)
    if not features or not all(isinstance(f, str) for f in features) or len(set(features)) != len(features):
        raise DomainError(source, "features", "expected a list of distinct names")
    legend = need("legend", dict)
    for sym, feat in legend.items():
        if not isinstance(sym, str) or len(sym) != 1:
            raise DomainError(source, "legend", f"symbol {sym!r} is not a single character")
        if feat not in features:
            raise DomainError(source, "legend", f"symbol {sym!r} maps to {feat!r}, not a feature")
    cells = need("cells", list)
    if len(cells) != rows:
        raise DomainError(source, "cells", f"has {len(cells)} lines, rows is {rows}")
    grid = []
    for line_no, line in enumerate(cells):
        row = rows - 1 - line_no
        if not isinstance(line, str) or len(line) != cols:
            raise DomainError(source, "cells", f"line {line_no + 1} (row {row}) must be a string of {cols} symbols")
        for col, sym in enumerate(line):
            if sym not in legend:
                raise DomainError(source, "cells", f"line {line_no + 1} (row {row}), column {col}: unknown symbol {sym!r}")
        grid.append(tuple(legend[s] for s in line))
    cell_features = tuple(reversed(grid))       # index by row, row 0 at the bottom

    goal = data.get("goal", [])
    if not isinstance(goal, list) or any(g not in features for g in goal):
        raise DomainError(source, "goal", "expected a list of feature names")

    start = data.get("start", "uniform")
    if start != "uniform":
        if not isinstance(start, list) or not start:
            raise DomainError(source, "start", 'expected "uniform" or a list of [row, col] / [row, col, heading]')
        parsed = []
        for i, entry in enumerate(start):
            if (not isinstance(entry, list) or len(entry) not in (2, 3)
                    or not all(isinstance(v, int) and not isinstance(v, bool) for v in entry)):
                raise DomainError(source, "start", f"entry {i} must be [row, col] or [row, col, heading]")
            r, c = entry[0], entry[1]
            if not (0 <= r < rows and 0 <= c < cols) or (len(entry) == 3 and not 0 <= entry[2] < 4):
                raise DomainError(source, "start", f"entry {i} {entry} is outside the {rows}x{cols} map")
            parsed.append(tuple(entry))
        start = tuple(parsed)

    true_theta = None
    if "true_theta" in data:
        tt = data["true_theta"]
        if not isinstance(tt, dict):
            raise DomainError(source, "true_theta", "expected a mapping feature -> weight")
        for key, val in tt.items():
            if key not in features:
                raise DomainError(source, "true_theta", f"{key!r} is not a feature")
            if isinstance(val, bool) or not isinstance(val, (int, float)) or not math.isfinite(val):
                raise DomainError(source, "true_theta", f"weight of {key!r} must be a finite number")
        true_theta = tuple(float(tt.get(f, 0.0)) for f in features)

    actions = data.get("actions", list(DEFAULT_ACTIONS.get(kind, ())))
    if not isinstance(actions, list) or not actions or not all(isinstance(a, str) for a in actions):
        raise DomainError(source, "actions", "expected a list of action names")
    if kind in DEFAULT_ACTIONS and tuple(actions) != DEFAULT_ACTIONS[kind]:
        raise DomainError(source, "actions", f"a {kind} uses {list(DEFAULT_ACTIONS[kind])} (the numbering contract)")
    failure = _number(data, "failure", 0.1 if kind == "grid" else 0.0, source)
    if not 0.0 <= failure <= 1.0:
        raise DomainError(source, "failure", f"must be a probability, got {failure}")
    gamma = _number(data, "gamma", 0.95, source)
    if not 0.0 <= gamma < 1.0:
        raise DomainError(source, "gamma", f"must be in [0, 1), got {gamma}")
    cell_size = None
    if kind == "arena":
        cell_size = _number(data, "cell_size", None, source)
        if cell_size is None or cell_size <= 0:
            raise DomainError(source, "cell_size", "an arena needs a positive cell size in metres")
    return DomainSpec(name, kind, rows, cols, tuple(features), cell_features, tuple(goal), start, true_theta,
                      tuple(actions), failure, gamma, cell_size, source, sha256, data)


def _number(data, key, default, source):
    if key not in data:
        return default
    val = data[key]
    if isinstance(val, bool) or not isinstance(val, (int, float)) or not math.isfinite(val):
        raise DomainError(source, key, f"expected a finite number, got {val!r}")
    return float(val)


def _kind_name(kind):
    return {int: "an integer", str: "a string", list: "a list", dict: "a mapping"}.get(kind, kind.__name__)
