"""The session record: the ``irldc/session`` JSON a reward estimator publishes and the header of its log.

One validator for every reader (the estimator resuming its log, the learner, ``irldc-replay`` reading
a bag): :func:`validate_session_record` checks each field's type and range and raises
:class:`MessageError` naming it; :func:`recorded_parameters` is what an older estimator's record
meant by leaving a parameter out. Plain logic, no ROS (irldc_ros.messages re-exports it).
"""

from __future__ import annotations

from ..estimator import PARAMETERS as ESTIMATOR_PARAMETERS
from ..limits import INT32_MAX
from ..limits import shown as _shown


class MessageError(ValueError):
    """A message breaks the contract; ``reason`` is its diagnostics key."""

    def __init__(self, reason, text):
        self.reason = reason
        super().__init__(text)



SESSION_TOPIC = "irldc/session"
HEX64 = frozenset("0123456789abcdef")
# The estimator's parameters a session record carries, with the ranges its node declares:
# name -> (kind, lowest, highest); replay uses every one of them.
# The estimator's numeric parameters with their ranges (irldc_core.estimator.PARAMETERS), and `settle`
# of the estimators before the ordered mode changes (their bags still replay: irldc_ros.replay).
SESSION_PARAMETERS = dict({p.name: (type(p.default), p.lo, p.hi) for p in ESTIMATOR_PARAMETERS if p.lo is not None},
                          settle=(float, 0.0, 60.0))
MAX_TEXT = 4096                     # a path or name in a session record
# What a session record of an older estimator leaves out meant this: no `restarts` was the plain
# warm-started fit, no `screen_iter` every restart fitted to the end, no `restart` the restarts at every
# fit; no `settle` an update at once on a mode change (legacy mode-topic bags only); no `demo_weight` the
# paper's weighting, a demonstration pair as much as a critiqued step. irldc-replay and a resumed
# session both read a record so.
LEGACY_DEFAULTS = {"restarts": 0, "screen_iter": 0, "restart": "always", "settle": 0.0, "demo_weight": 1.0,
                   "epsilon_mode": "known"}         # before issue 28 the estimator took ε as given


def recorded_parameters(header) -> dict:
    """The parameters a session record's estimator fitted with: its ``parameters``, with
    :data:`LEGACY_DEFAULTS` for those an older estimator did not record."""
    recorded = header.get("parameters") if isinstance(header.get("parameters"), dict) else {}
    return {**LEGACY_DEFAULTS, **recorded}


def validate_session_record(header) -> dict:
    """The ``irldc/session`` JSON object checked field by field (types and ranges of everything replay and the
    estimator use); returns a copy with numbers as floats/ints. :class:`MessageError` ``bad_session`` naming
    the field otherwise. Absent fields stay absent (their defaults are the reader's)."""
    def bad(field, problem):
        return MessageError("bad_session", f"{SESSION_TOPIC}: {field}: {problem}")

    if not isinstance(header, dict):
        raise MessageError("bad_session", f"{SESSION_TOPIC}: expected a JSON object, got {type(header).__name__}")
    out = dict(header)
    sid = header.get("id")
    if sid is not None and not (isinstance(sid, str) and len(sid) <= MAX_TEXT
                                or type(sid) is int and 0 <= sid <= 2 ** 63):
        raise bad("id", f"expected a string or a non-negative integer, got {_shown(sid)}")
    for key in ("domain", "domain_file", "started", "node"):
        value = header.get(key)
        if value is not None and not (isinstance(value, str) and len(value) <= MAX_TEXT and "\0" not in value):
            raise bad(key, f"expected a string, got {_shown(value)}")
    for key in ("domain_sha256", "transition_model_sha256"):
        value = header.get(key)
        if value is not None and not (isinstance(value, str) and len(value) == 64 and set(value) <= HEX64):
            raise bad(key, f"expected 64 hexadecimal digits, got {_shown(value)}")
    for key in ("next_step", "first_step"):
        step = header.get(key)
        if step is not None and not (type(step) is int and 0 <= step <= INT32_MAX):
            raise bad(key, f"expected an integer in 0..{INT32_MAX}, got {_shown(step)}")
    params = header.get("parameters")
    if params is None:
        return out
    if not isinstance(params, dict):
        raise bad("parameters", f"expected a JSON object, got {type(params).__name__}")
    checked = dict(params)
    for key, (kind, lo, hi) in SESSION_PARAMETERS.items():
        if key not in params:
            continue
        value = params[key]
        number = (type(value) is int if kind is int else type(value) in (int, float))
        if not number or not lo <= value <= hi:         # NaN and ±inf fail the comparison
            raise bad(f"parameters.{key}", f"expected {'an integer' if kind is int else 'a number'} "
                                           f"in {lo:g}..{hi:g}, got {_shown(value)}")
        checked[key] = kind(value)
    for spec in ESTIMATOR_PARAMETERS:          # the choices (batch_mode, restart), said once in the core
        if spec.choices and spec.name in params and params[spec.name] not in spec.choices:
            raise bad(f"parameters.{spec.name}", f"expected one of {', '.join(spec.choices)}, "
                                                 f"got {_shown(params[spec.name])}")
    for key in ("transition_model", "domain_file"):
        value = params.get(key)
        if value is not None and not (isinstance(value, str) and len(value) <= MAX_TEXT):
            raise bad(f"parameters.{key}", f"expected a string, got {_shown(value)}")
    out["parameters"] = checked
    return out


