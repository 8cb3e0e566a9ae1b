"""Domain files: the YAML that configures sim, learner, estimator and teachers.

Read with ``yaml.safe_load`` and validated at the boundary (ARCHITECTURE.md,
"State and action numbering"); every problem raises :class:`DomainError`
naming the file and the field: an unknown key, a value of the wrong type or
outside its range, a file that is not a regular file or over
:data:`MAX_FILE_BYTES`, YAML nested too deeply, a map with no cell to start
from, and a domain whose policy π (``n_states × n_actions``) could never be
sent (over :data:`irldc_core.limits.MAX_ELEMENTS`; said before anything is
allocated). What a kind's file holds is its :class:`FileFormat`, carried by its row of the registry
(:mod:`irldc_core.domains.registry`), so nothing here branches on a kind; a generated kind's own keys
(the highway's, :func:`irldc_core.domains.highway.parse_highway`) are checked by its row.
"""

from __future__ import annotations

import hashlib
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path
from typing import Any, Mapping, Optional, Tuple

import yaml

from ..failures import ConfigError
from ..limits import MAX_WEIGHT, TooLarge, check_policy_size, finite_number, read_regular_file, shown as _shown

MAX_FILE_BYTES = 4 << 20            # a 447 × 447 map (the largest π allows) is ~200 kB
MAX_NAME_CHARS = 100
MAX_FEATURES = 1000
N_HEADINGS = 4                      # a start entry's heading 0..3 (east, north, west, south: the arena's)
COMMON_KEYS = ("name", "kind", "description", "features", "actions", "gamma")
MAP_KEYS = ("rows", "cols", "legend", "cells", "goal", "start", "true_theta", "failure")


@dataclass(frozen=True)
class FileFormat:
    """What a kind's domain file holds besides :data:`COMMON_KEYS`: its row of the domain registry
    (:data:`irldc_core.domains.registry.KINDS`) carries it, its domain module defines it, so the parser
    has no branch on a kind. A map kind (``cells``) has a drawn map (:data:`MAP_KEYS`); a generated one
    (the highway) checks its own keys (its row's ``check``)."""
    kind: str
    keys: Tuple[str, ...] = MAP_KEYS        # its keys besides the common ones
    actions: Tuple[str, ...] = ()           # the fixed action names of the numbering contract (none: its own check)
    cells: bool = True                      # a map of cells: rows, cols, legend, cells, goal, start, true_theta
    headings: int = 1                       # states per cell
    failure: float = 0.0                    # the default probability that an action fails
    cell_size: bool = False                 # a cell size in metres (a robot's arena)

    def states(self, rows, cols):
        """How many states a map of ``rows × cols`` cells has."""
        return rows * cols * self.headings


class DomainError(ConfigError):
    """A domain file is unreadable or breaks the contract; the message names file and field."""

    def __init__(self, source, field_name, problem):
        self.source, self.field, self.problem = str(source), field_name, problem
        where = f"{self.source}: {field_name}" if field_name else self.source
        text = f"{where}: {problem}"
        super().__init__(text if text.isprintable() else _one_line(text))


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


def load_domain(path_or_name, formats: Mapping[str, FileFormat], reader=None) -> DomainSpec:
    """Load and validate a domain file of a kind in ``formats``; a bare name refers to a shipped domain."""
    path = Path(path_or_name)
    if not path.suffix and not path.exists():
        path = builtin_domain_path(str(path_or_name))
    try:
        text = read_regular_file(path, MAX_FILE_BYTES)
    except OSError as exc:
        raise DomainError(path, None, f"cannot read: {exc.strerror or exc}") from None
    except ValueError as exc:
        raise DomainError(path, None, f"cannot read: {exc}") from None
    try:
        # libyaml: linear in the nesting and capped at 1000 levels (the pure-Python scanner is quadratic in it)
        data = yaml.load(text, Loader=getattr(yaml, "CSafeLoader", yaml.SafeLoader))
    except RecursionError:
        raise DomainError(path, None, "not valid YAML: nested too deeply") from None
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        where = f" at line {mark.line + 1}" if mark is not None else ""
        deep = ": nested too deeply" if "nesting depth" in str(getattr(exc, "problem", "")) else ""
        raise DomainError(path, None, f"not valid YAML{deep}{where}") from None
    except (ValueError, TypeError, OverflowError) as exc:     # a value YAML's constructors refuse
        raise DomainError(path, None, f"not valid YAML: {exc}") from None
    return parse_domain(data, formats, source=str(path), sha256=hashlib.sha256(text).hexdigest(), reader=reader)


def world_spec(domain, fmt: FileFormat, reader: str) -> DomainSpec:
    """The spec a world of ``fmt``'s kind is built from: ``domain`` as a spec, or a domain file or shipped name
    read with that kind's format; a file or spec of another kind is refused, naming the ``reader``."""
    spec = domain if isinstance(domain, DomainSpec) else load_domain(domain, {fmt.kind: fmt}, reader)
    if spec.kind != fmt.kind:
        raise DomainError(spec.source, "kind", f"{spec.kind!r}: {reader} needs {fmt.kind!r}")
    return spec


def parse_domain(data, formats: Mapping[str, FileFormat], source="<domain>", sha256="", reader=None) -> DomainSpec:
    """A domain file's data checked against its kind's :class:`FileFormat` in ``formats`` (the registry's, or
    only the kinds a ``reader`` — a world class — takes)."""
    if not isinstance(data, dict):
        raise DomainError(source, None, "expected a mapping at the top level")

    def need(key, kind):
        if key not in data:
            raise DomainError(source, key, "missing")
        value = data[key]
        if not isinstance(value, kind) or isinstance(value, bool) and kind is not bool:
            raise DomainError(source, key, f"expected {_kind_name(kind)}, got {type(value).__name__}")
        return value

    name = need("name", str)
    if not name or len(name) > MAX_NAME_CHARS or not name.isprintable():
        raise DomainError(source, "name", f"expected 1 to {MAX_NAME_CHARS} printable characters")
    kind = need("kind", str)
    fmt = formats.get(kind)
    if fmt is None:
        raise DomainError(source, "kind", f"expected one of {', '.join(formats)}, got {_shown(kind)}" if reader is None
                          else f"{_shown(kind)}: {reader} needs {' or '.join(map(repr, formats))}")
    keys = COMMON_KEYS + fmt.keys
    for key in data:
        if key not in keys:
            name_shown = key if isinstance(key, str) and len(key) <= 40 and key.isprintable() else _shown(key)
            raise DomainError(source, name_shown, f"unknown key (a {kind} file has {', '.join(keys)})")
    if "description" in data and not isinstance(data["description"], str):
        raise DomainError(source, "description", "expected a string")
    features = need("features", list)
    if (not features or len(features) > MAX_FEATURES
            or not all(isinstance(f, str) and 0 < len(f) <= MAX_NAME_CHARS for f in features)
            or len(set(features)) != len(features)):
        raise DomainError(source, "features", f"expected a list of 1 to {MAX_FEATURES} distinct names")
    gamma = _number(data, "gamma", 0.95, source)
    if not 0.0 <= gamma < 1.0:
        raise DomainError(source, "gamma", f"must be in [0, 1), got {gamma}")
    if not fmt.cells:
        # A generated domain (the highway), not drawn: its own keys are checked by its row of the registry.
        actions = data.get("actions", [])
        if not isinstance(actions, list) or not all(isinstance(a, str) for a in actions):
            raise DomainError(source, "actions", "expected a list of action names")
        return DomainSpec(name, kind, 0, 0, tuple(features), (), (), "uniform", None, tuple(actions), fmt.failure,
                          gamma, None, source, sha256, data)
    rows, cols = need("rows", int), need("cols", int)
    if rows < 1 or cols < 1:
        raise DomainError(source, "rows" if rows < 1 else "cols", "must be a positive integer")
    _check_size(source, "rows", fmt.states(rows, cols), len(fmt.actions))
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
            if not (0 <= r < rows and 0 <= c < cols) or (len(entry) == 3 and not 0 <= entry[2] < N_HEADINGS):
                raise DomainError(source, "start", f"entry {i} {entry} is outside the {rows}x{cols} map")
            parsed.append(tuple(entry))
        start = tuple(parsed)
    elif goal and all(feat in goal for line in grid for feat in line):
        raise DomainError(source, "start", "every cell is a goal: no cell to start from (add a cell that is "
                                           "not a goal, or list start cells)")

    true_theta = None
    if "true_theta" in data:
        tt = data["true_theta"]
        if not isinstance(tt, dict):
            raise DomainError(source, "true_theta", "expected a mapping feature -> weight")
        for key, val in tt.items():
            if key not in features:
                raise DomainError(source, "true_theta", f"{key!r} is not a feature")
            if not _weight(val):
                raise DomainError(source, "true_theta", f"weight of {key!r} must be a finite number "
                                                        f"of at most {MAX_WEIGHT:g} in size")
        true_theta = tuple(float(tt.get(f, 0.0)) for f in features)

    actions = data.get("actions", list(fmt.actions))
    if not isinstance(actions, list) or not actions or not all(isinstance(a, str) for a in actions):
        raise DomainError(source, "actions", "expected a list of action names")
    if fmt.actions and tuple(actions) != fmt.actions:
        raise DomainError(source, "actions", f"a {kind} uses {list(fmt.actions)} (the numbering contract)")
    failure = _number(data, "failure", fmt.failure, source)
    if not 0.0 <= failure <= 1.0:
        raise DomainError(source, "failure", f"must be a probability, got {failure}")
    cell_size = None
    if fmt.cell_size:
        cell_size = _number(data, "cell_size", None, source)
        if cell_size is None or not 0 < cell_size <= MAX_CELL_SIZE:
            raise DomainError(source, "cell_size", f"an arena needs a positive cell size in metres "
                                                   f"(at most {MAX_CELL_SIZE:g})")
    return DomainSpec(name, kind, rows, cols, tuple(features), cell_features, tuple(goal), start, true_theta,
                      tuple(actions), failure, gamma, cell_size, source, sha256, data)


MAX_CELL_SIZE = 100.0                # metres


def _one_line(text):
    """Control characters (a newline in a key or a file name) escaped: an error is one line."""
    return "".join(c if c.isprintable() else repr(c)[1:-1] for c in text)


def _check_size(source, field_name, n_states, n_actions):
    """A domain whose π could never be sent is refused here, before anything is allocated."""
    try:
        check_policy_size(n_states, n_actions)
    except TooLarge as exc:
        raise DomainError(source, field_name, f"too large: {exc}") from None


def _weight(val):
    """A θ component from a file: a finite number of at most MAX_WEIGHT in size."""
    return finite_number(val) and abs(val) <= MAX_WEIGHT


def _number(data, key, default, source):
    if key not in data:
        return default
    val = data[key]
    if not finite_number(val):
        raise DomainError(source, key, f"expected a finite number, got {_shown(val)}")
    return float(val)


def _kind_name(kind):
    return {int: "an integer", str: "a string", list: "a list", dict: "a mapping"}.get(kind, kind.__name__)
