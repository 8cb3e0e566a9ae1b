"""Message layouts of the IRLDC topics: packing, and validation at the boundary.

One definition shared by the nodes, the teachers and the rosbag2 tools
(ARCHITECTURE.md, "Topics"). No node state lives here: plain functions over
``std_msgs`` messages and records.

Layouts (every multi-array carries ``layout.dim[0].label`` naming its fields):

    irldc/decision    Int32MultiArray    [step, state, action]
    irldc/critique    Int32MultiArray    [step, value]          step -1 = the latest decision
    irldc/critique_request  Int32MultiArray  [step, requested]  budget mode: 1 waits for a critique, 0 acts on
    irldc/experience  Int32MultiArray    [step, state, action, next_state, critique, source]
                                         a mode change, ordered with the records: [step, -1, mode, -1, 0, 2]
    irldc/reward      Float64MultiArray  θ, label = the feature names
    irldc/policy      Float64MultiArray  π_θ (n × k) row-major, dims "state" (n) and "action" (k)
    irldc/query       Float64MultiArray  the query table U (n × k) of active critiques, as irldc/policy
    irldc/mode        String             demonstrate | learn | pause | satisfied
    irldc/teacher_action  UInt8          action index
    irldc/state       Int32              the learner's current state

Every ``unpack_*`` returns a typed record or raises :class:`MessageError`,
whose ``reason`` is a short key for the diagnostics counters and whose text
says what was wrong. A message with an empty layout (typed by hand with
``ros2 topic pub``) is accepted; a layout that names other fields is not.
The same ranges hold for the records read back from files:
:func:`experience_from_json` (session log lines) and
:func:`validate_session_record` (the ``irldc/session`` JSON, in a bag or live).
"""

from __future__ import annotations

import json
from typing import NamedTuple, Sequence

import numpy as np
from std_msgs.msg import (Float64MultiArray, Int32, Int32MultiArray, MultiArrayDimension, String,
                          UInt8)

# The critique values, sources and modes are the core's (irldc_core.estimator), re-exported for the nodes.
from irldc_core.estimator import (BAD, BATCH_MODES, DEMONSTRATE, DEMONSTRATION, GOOD, LEARN, MODE_CHANGE, MODES,
                                  NO_CRITIQUE, OWN, PAUSE, SATISFIED, UPDATE_MODES)
from irldc_core.estimator import PARAMETERS as ESTIMATOR_PARAMETERS
from irldc_core.estimator import Experience, ModeChange
from irldc_core.experience_log import experience_from_json     # a log line's record: the log's rule, re-exported
from irldc_core.limits import INT32_MAX          # steps and states travel as int32
from irldc_core.limits import MAX_ELEMENTS      # larger arrays are refused before they are read
from irldc_core.limits import shown as _shown

DECISION_FIELDS = ("step", "state", "action")
CRITIQUE_FIELDS = ("step", "value")
EXPERIENCE_FIELDS = ("step", "state", "action", "next_state", "critique", "source")
LATEST = -1                 # critique step meaning "the latest decision"


class MessageError(ValueError):
    """A message breaks the contract; ``reason`` is its diagnostics key."""

    def __init__(self, reason, text):
        self.reason = reason
        super().__init__(text)


class Decision(NamedTuple):
    step: int
    state: int
    action: int


class Critique(NamedTuple):
    step: int       # LATEST (-1) or a decision's step
    value: int      # GOOD (+1) or BAD (-1)


# ---------------------------------------------------------------- packing
def _layout(msg, dims):
    for label, size, stride in dims:
        msg.layout.dim.append(MultiArrayDimension(label=label, size=size, stride=stride))
    msg.layout.data_offset = 0
    return msg


def _int_array(values, fields):
    msg = Int32MultiArray(data=[int(v) for v in values])
    return _layout(msg, [(",".join(fields), len(fields), len(fields))])


def pack_decision(d: Decision) -> Int32MultiArray:
    return _int_array(d, DECISION_FIELDS)


def pack_critique(c: Critique) -> Int32MultiArray:
    return _int_array(c, CRITIQUE_FIELDS)


def pack_experience(e: Experience) -> Int32MultiArray:
    return _int_array(e, EXPERIENCE_FIELDS)


def pack_experience_fields(values) -> Int32MultiArray:
    """An ``irldc/experience`` message from its six fields as kept (a record or a mode change)."""
    return _int_array(values, EXPERIENCE_FIELDS)


def pack_mode_change(c: ModeChange) -> Int32MultiArray:
    """A mode change as an ``irldc/experience`` record (source 2, docs/CONTRACT.md, "Additions to the contract"):
    ``[step, -1, mode index in MODES, -1, 0, 2]``, ordered with the records around it."""
    return _int_array((c.step, -1, MODES.index(c.mode), -1, NO_CRITIQUE, MODE_CHANGE), EXPERIENCE_FIELDS)


def pack_reward(theta, feature_names: Sequence[str]) -> Float64MultiArray:
    theta = np.asarray(theta, dtype=float)
    msg = Float64MultiArray(data=theta.tolist())
    return _layout(msg, [(",".join(feature_names), len(theta), len(theta))])


def pack_policy(pi) -> Float64MultiArray:
    pi = np.asarray(pi, dtype=float)
    n, k = pi.shape
    msg = Float64MultiArray(data=pi.ravel().tolist())
    return _layout(msg, [("state", n, n * k), ("action", k, k)])


def pack_query(table) -> Float64MultiArray:
    """The query table ``U (n, k)`` of :class:`irldc_core.active.QueryTable`, laid out as irldc/policy."""
    return pack_policy(table)


def pack_mode(mode: str) -> String:
    if mode not in MODES:
        raise ValueError(f"mode: expected one of {', '.join(MODES)}, got {mode!r}")
    return String(data=mode)


def pack_action(action: int) -> UInt8:
    return UInt8(data=int(action))


def pack_state(state: int) -> Int32:
    return Int32(data=int(state))


# ---------------------------------------------------------------- validation
def _fields(msg, fields, topic):
    values = msg.data
    if len(values) > MAX_ELEMENTS:
        raise MessageError("oversized", f"{topic}: {len(values)} elements, far more than the {len(fields)} expected")
    if len(values) != len(fields):
        reason = "oversized" if len(values) > len(fields) else "wrong_length"
        raise MessageError(reason, f"{topic}: expected {len(fields)} values [{', '.join(fields)}], got {len(values)}")
    dims = msg.layout.dim
    if dims and dims[0].label and dims[0].label != ",".join(fields):
        raise MessageError("bad_layout", f"{topic}: layout label {dims[0].label!r}, expected {','.join(fields)!r}")
    return [int(v) for v in values]


def _in_range(topic, what, value, limit):
    if not 0 <= value < limit:
        raise MessageError("out_of_range", f"{topic}: {what} {value} outside 0..{limit - 1}")


def unpack_decision(msg, n_states, n_actions, topic="irldc/decision") -> Decision:
    step, state, action = _fields(msg, DECISION_FIELDS, topic)
    if step < 0:
        raise MessageError("bad_step", f"{topic}: step {step} is negative")
    _in_range(topic, "state", state, n_states)
    _in_range(topic, "action", action, n_actions)
    return Decision(step, state, action)


def unpack_critique(msg, topic="irldc/critique") -> Critique:
    step, value = _fields(msg, CRITIQUE_FIELDS, topic)
    if step < LATEST:
        raise MessageError("bad_step", f"{topic}: step {step}; expected a decision step or -1 (the latest)")
    if value not in (GOOD, BAD):
        raise MessageError("bad_value", f"{topic}: value {value}, expected +1 (good) or -1 (bad)")
    return Critique(step, value)


def unpack_experience(msg, n_states, n_actions, topic="irldc/experience", *, mode_changes=False):
    """An :class:`Experience` (source 0 or 1); with ``mode_changes`` a :class:`ModeChange` (source 2,
    ``[step, -1, mode index, -1, 0, 2]``) is accepted too and returned as such."""
    step, state, action, next_state, critique, source = _fields(msg, EXPERIENCE_FIELDS, topic)
    if step < 0:
        raise MessageError("bad_step", f"{topic}: step {step} is negative")
    if source == MODE_CHANGE and mode_changes:
        if (state, next_state, critique) != (-1, -1, NO_CRITIQUE) or not 0 <= action < len(MODES):
            raise MessageError("bad_value", f"{topic}: a mode change (source 2) is [step, -1, mode 0..{len(MODES) - 1}, "
                                            f"-1, 0, 2], got [{step}, {state}, {action}, {next_state}, {critique}, 2]")
        return ModeChange(step, MODES[action])
    _in_range(topic, "state", state, n_states)
    _in_range(topic, "action", action, n_actions)
    _in_range(topic, "next_state", next_state, n_states)
    if critique not in (GOOD, BAD, NO_CRITIQUE):
        raise MessageError("bad_value", f"{topic}: critique {critique}, expected +1, -1 or 0")
    if source not in (DEMONSTRATION, OWN):
        expected = "0 (demonstration), 1 (own) or 2 (mode change)" if mode_changes else "0 (demonstration) or 1 (own)"
        raise MessageError("bad_value", f"{topic}: source {source}, expected {expected}")
    return Experience(step, state, action, next_state, critique, source)


# ---------------------------------------------------------------- the session record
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


def _floats(msg, expected, topic):
    values = msg.data
    if len(values) > MAX_ELEMENTS:
        raise MessageError("oversized", f"{topic}: {len(values)} elements, expected {expected}")
    if len(values) != expected:
        reason = "oversized" if len(values) > expected else "wrong_length"
        raise MessageError(reason, f"{topic}: expected {expected} values, got {len(values)}")
    arr = np.asarray(values, dtype=float)
    if not np.all(np.isfinite(arr)):
        raise MessageError("not_finite", f"{topic}: contains NaN or infinity")
    return arr


def _state_action_table(msg, n_states, n_actions, topic, what):
    """A finite, non-negative ``(n, k)`` table in the irldc/policy layout."""
    arr = _floats(msg, n_states * n_actions, topic)
    dims = msg.layout.dim
    if dims and (len(dims) != 2 or (dims[0].label, dims[0].size, dims[1].label, dims[1].size)
                 != ("state", n_states, "action", n_actions)):
        raise MessageError("bad_layout", f"{topic}: layout is not state ({n_states}) × action ({n_actions})")
    table = arr.reshape(n_states, n_actions)
    if np.any(table < 0):
        raise MessageError("out_of_range", f"{topic}: negative {what}")
    return table


def unpack_policy(msg, n_states, n_actions, topic="irldc/policy", atol=1e-6):
    """``π (n, k)``: finite, non-negative, rows summing to 1."""
    pi = _state_action_table(msg, n_states, n_actions, topic, "probability")
    bad = np.flatnonzero(np.abs(pi.sum(axis=1) - 1.0) > atol)
    if bad.size:
        raise MessageError("out_of_range", f"{topic}: row of state {bad[0]} sums to {pi[bad[0]].sum():.6g}, not 1")
    return pi


def unpack_query(msg, n_states, n_actions, topic="irldc/query"):
    """``U (n, k)``: the query table of active critiques, finite and non-negative (bits)."""
    return _state_action_table(msg, n_states, n_actions, topic, "value")


def unpack_reward(msg, feature_names: Sequence[str], topic="irldc/reward"):
    """``θ (m,)``, finite, labelled with the domain's feature names."""
    theta = _floats(msg, len(feature_names), topic)
    dims = msg.layout.dim
    if dims and dims[0].label and dims[0].label != ",".join(feature_names):
        raise MessageError("bad_layout", f"{topic}: features {dims[0].label!r}, expected {','.join(feature_names)!r}")
    return theta


def unpack_mode(msg, topic="irldc/mode") -> str:
    mode = msg.data.strip()
    if mode not in MODES:
        shown = mode if len(mode) <= 40 else mode[:40] + "…"
        raise MessageError("bad_value", f"{topic}: {shown!r} is not one of {', '.join(MODES)}")
    return mode


def unpack_action(msg, n_actions, topic="irldc/teacher_action") -> int:
    action = int(msg.data)
    _in_range(topic, "action", action, n_actions)
    return action


def unpack_state(msg, n_states, topic="irldc/state") -> int:
    state = int(msg.data)
    _in_range(topic, "state", state, n_states)
    return state


# ---------------------------------------------------------------- critique requests (budget mode)
CRITIQUE_REQUEST_FIELDS = ("step", "requested")


class CritiqueRequest(NamedTuple):
    """Whether decision ``step`` asks for a critique (docs/CONTRACT.md, "Additions to the contract")."""
    step: int
    requested: bool


def pack_critique_request(r: CritiqueRequest) -> Int32MultiArray:
    return _int_array((r.step, int(bool(r.requested))), CRITIQUE_REQUEST_FIELDS)


def unpack_critique_request(msg, topic="irldc/critique_request") -> CritiqueRequest:
    step, requested = _fields(msg, CRITIQUE_REQUEST_FIELDS, topic)
    if step < 0:
        raise MessageError("bad_step", f"{topic}: step {step} is negative")
    if requested not in (0, 1):
        raise MessageError("bad_value", f"{topic}: requested {requested}, expected 1 (asks) or 0 (acts on)")
    return CritiqueRequest(step, bool(requested))


REQUESTS_KEPT = 100         # a teacher remembers whether the latest this many decisions ask


def decision_asks(requests: dict, step):
    """Whether the decision ``step`` takes a critique, from the ``requests`` that
    :func:`remember_request` keeps: ``True`` it asks, ``False`` it does not (budget mode: the learner
    acts on and refuses a critique as ``not_requested``), ``None`` not known yet — requests are
    coming (budget mode) but this decision's has not arrived (request and decision travel on two
    topics). Without budget mode no request comes and every decision asks."""
    asks = requests.get(step)
    if asks is None:
        return None if requests else True
    return asks


def new_numbering(requests: dict, step, last_step) -> bool:
    """On a decision or request ``step`` after ``last_step`` (None: the first): whether the steps
    started over (a learner restarted); then the old numbering's requests are forgotten, and a
    request of the new one, which comes before its decision, is kept."""
    if last_step is None or step >= last_step:
        return False
    for old in [s for s in requests if s > step]:
        del requests[old]
    return True


def remember_request(requests: dict, msg, topic="irldc/critique_request") -> CritiqueRequest:
    """Unpack a critique request into ``requests`` (step → asks), the oldest forgotten beyond
    ``REQUESTS_KEPT``; ``requests.get(step)`` is then None for a decision no request named
    (without budget mode: it asks). A step below the last one remembered starts a new numbering
    (a learner restarted from step 0): the requests of the old one are forgotten. "Oldest" is by
    arrival, not by step. Raises :class:`MessageError` as :func:`unpack_critique_request`."""
    r = unpack_critique_request(msg, topic)
    new_numbering(requests, r.step, next(reversed(requests)) if requests else None)
    requests.pop(r.step, None)              # re-inserted last: dicts keep arrival order
    requests[r.step] = r.requested
    while len(requests) > REQUESTS_KEPT:
        del requests[next(iter(requests))]
    return r


def take_request(requests: dict, msg, diag, topic="irldc/critique_request"):
    """A subscriber's :func:`remember_request`: the request, or ``None`` after a malformed one was
    rejected (a warning and the diagnostics counters of ``diag``; the node keeps running)."""
    try:
        return remember_request(requests, msg, topic)
    except MessageError as exc:
        diag.reject(topic, exc)
        return None


# ---------------------------------------------------------------- irldc/learner_events (docs/GUIDE.md, "A person's timing")
# event -> its required fields and their types; a verdict names its step and value (a critique) or its action
LEARNER_EVENTS = {
    "window": {"step": int, "window": float, "grace": float},
    "verdict": {"input": str, "reason": str, "words": str},
    "closed": {"step": int, "critique": int},
    "episode": {"step": int, "why": str, "steps": int},
    "slip": {"step": int, "action": int, "state": int, "next_state": int, "words": str},
    "waiting": {"words": str},
}
VERDICT_FIELDS = {"critique": {"step": int, "value": int}, "action": {"action": int}}
MAX_EVENT_TEXT = 500


def pack_learner_event(event: str, **fields) -> String:
    return String(data=json.dumps(dict(event=event, **fields)))


def unpack_learner_event(msg, topic="irldc/learner_events") -> dict:
    """The event as a dict, its fields checked against :data:`LEARNER_EVENTS`, or :class:`MessageError`."""
    if len(msg.data) > 8 * MAX_EVENT_TEXT:
        raise MessageError("oversized", f"{topic}: {len(msg.data)} characters")
    try:
        obj = json.loads(msg.data)
    except (ValueError, RecursionError):
        raise MessageError("not_json", f"{topic}: not JSON: {_shown(msg.data)}") from None
    if not isinstance(obj, dict) or obj.get("event") not in LEARNER_EVENTS:
        raise MessageError("bad_layout", f"{topic}: expected an object whose 'event' is one of "
                                         f"{', '.join(LEARNER_EVENTS)}")
    want = dict(LEARNER_EVENTS[obj["event"]])
    if obj["event"] == "verdict":
        want.update(VERDICT_FIELDS.get(obj.get("input"), {}))
        if obj.get("input") not in VERDICT_FIELDS:
            raise MessageError("bad_value", f"{topic}: verdict input {_shown(obj.get('input'))}")
    for key, kind in want.items():
        value = obj.get(key)
        ok = (isinstance(value, str) and len(value) <= MAX_EVENT_TEXT if kind is str else
              isinstance(value, (int, float)) and not isinstance(value, bool) and np.isfinite(value)
              if kind is float else isinstance(value, int) and not isinstance(value, bool))
        if not ok:
            raise MessageError("bad_value", f"{topic}: {obj['event']} field {key!r} is {_shown(value)}")
    return obj


def take_learner_event(msg, diag, topic="irldc/learner_events"):
    """A teacher's :func:`unpack_learner_event`: the event, or ``None`` after a malformed one was rejected
    (a warning and the diagnostics counters of ``diag``; the node keeps running)."""
    try:
        return unpack_learner_event(msg, topic)
    except MessageError as exc:
        diag.reject(topic, exc)
        return None


# ---- irldc/estimator_status (docs/CONTRACT.md, "Additions to the contract"): what the estimator holds and fitted
STATUS_COUNTS = ("records", "demonstrations", "critiques", "updates", "next_step", "records_missed")


def pack_estimator_status(*, session, counts: dict, mode, fitted_through: int, theta, log_likelihood) -> String:
    """The estimator's status: its session id, counts (:data:`STATUS_COUNTS`), the learner's last mode in the
    stream, the last step its latest fit covers (-1: none yet), θ of that fit and its log-likelihood."""
    return String(data=json.dumps(dict(
        {key: int(counts[key]) for key in STATUS_COUNTS}, session=session, mode=mode,
        fitted_through=int(fitted_through), theta=[float(v) for v in theta],
        log_likelihood=None if log_likelihood is None else float(log_likelihood))))


def unpack_estimator_status(msg, n_features, topic="irldc/estimator_status") -> dict:
    """The status as a dict, every field checked, or :class:`MessageError` (a reader's data, never diagnostics)."""
    if len(msg.data) > MAX_TEXT + 64 * (n_features + len(STATUS_COUNTS)):
        raise MessageError("oversized", f"{topic}: {len(msg.data)} characters")
    try:
        obj = json.loads(msg.data)
    except (ValueError, RecursionError):
        raise MessageError("not_json", f"{topic}: not JSON: {_shown(msg.data)}") from None
    if not isinstance(obj, dict):
        raise MessageError("bad_layout", f"{topic}: expected an object")

    def whole(value, lo):
        return isinstance(value, int) and not isinstance(value, bool) and lo <= value <= INT32_MAX + 1

    for key in STATUS_COUNTS:
        if not whole(obj.get(key), 0):
            raise MessageError("bad_value", f"{topic}: {key} is {_shown(obj.get(key))}")
    if not whole(obj.get("fitted_through"), -1):
        raise MessageError("bad_value", f"{topic}: fitted_through is {_shown(obj.get('fitted_through'))}")
    theta = obj.get("theta")
    if not (isinstance(theta, list) and len(theta) == n_features and all(
            isinstance(v, (int, float)) and not isinstance(v, bool) and np.isfinite(v) for v in theta)):
        raise MessageError("bad_value", f"{topic}: theta is {_shown(theta)}, expected {n_features} finite numbers")
    ll = obj.get("log_likelihood")
    if ll is not None and not (isinstance(ll, (int, float)) and not isinstance(ll, bool) and np.isfinite(ll)):
        raise MessageError("bad_value", f"{topic}: log_likelihood is {_shown(ll)}")
    if obj.get("mode") is not None and obj.get("mode") not in MODES:
        raise MessageError("bad_value", f"{topic}: mode is {_shown(obj.get('mode'))}")
    return obj
