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
    irldc/policy      Float64MultiArray  π_θ (n × k) row-major, dims "state" (n) and "action" (k); data_offset 1:
                                         data[0] the last step its fit covers (the fit's stamp)
    irldc/query       Float64MultiArray  U then I_w (2 × n × k) of active critiques, dims "query,information" (2),
                                         state, action, after the stamp as irldc/policy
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

from typing import NamedTuple, Optional, Sequence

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
# The session record's rules and the error every check raises live in the core (irldc_core.teaching.session_record).
from irldc_core.teaching.session_record import (LEGACY_DEFAULTS, SESSION_PARAMETERS, SESSION_TOPIC,  # noqa: F401
                                                MessageError, recorded_parameters, validate_session_record)

DECISION_FIELDS = ("step", "state", "action")
CRITIQUE_FIELDS = ("step", "value")
EXPERIENCE_FIELDS = ("step", "state", "action", "next_state", "critique", "source")
LATEST = -1                 # critique step meaning "the latest decision"
QUERY_TABLES = "query,information"   # irldc/query's leading dim: U, then I_w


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


def _stamped(tables, dims, fitted_through):
    """``tables`` row-major after the stamp: ``layout.data_offset`` 1 and ``data[0]`` the last step the fit covers
    (docs/CONTRACT.md, "Additions to the contract"); ``None``, no stamp (offset 0, the layout before)."""
    data = np.concatenate([np.asarray(t, dtype=float).ravel() for t in tables])
    if fitted_through is not None:
        data = np.concatenate([[float(int(fitted_through))], data])
    msg = _layout(Float64MultiArray(data=data.tolist()), dims)
    msg.layout.data_offset = 0 if fitted_through is None else 1
    return msg


def pack_policy(pi, fitted_through=None) -> Float64MultiArray:
    """π_θ ``(n, k)``, stamped with the last step its fit covers (``None``: unstamped, as a tool sends it)."""
    n, k = np.shape(pi)
    return _stamped([pi], [("state", n, n * k), ("action", k, k)], fitted_through)


def pack_query(table, info=None, fitted_through=None) -> Float64MultiArray:
    """The query table ``U (n, k)`` of :class:`irldc_core.active.QueryTable`, laid out as irldc/policy; with
    ``info``, ``I_w (n, k)`` beside it (dims ``query,information`` 2, state, action)."""
    n, k = np.shape(table)
    if info is None:
        return _stamped([table], [("state", n, n * k), ("action", k, k)], fitted_through)
    return _stamped([table, info], [(QUERY_TABLES, 2, 2 * n * k), ("state", n, n * k), ("action", k, k)],
                    fitted_through)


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


def _state_action_tables(msg, n_states, n_actions, topic, what, names=None):
    """``(tables (t, n, k), fitted_through or None)``: finite, non-negative ``(n, k)`` tables in the irldc/policy
    layout, after the fit's stamp when ``layout.data_offset`` is 1; ``names``: a leading dim of the tables
    (``query,information``) is accepted too."""
    dims, offset = msg.layout.dim, msg.layout.data_offset
    if offset not in (0, 1):
        raise MessageError("bad_layout", f"{topic}: data_offset {offset}, expected 0 or 1 (the fit's stamp)")
    lead = names is not None and len(dims) == 3 and (dims[0].label, dims[0].size) == (names, 2)
    if dims and (len(dims) != 2 + lead or (dims[lead].label, dims[lead].size, dims[lead + 1].label,
                                           dims[lead + 1].size) != ("state", n_states, "action", n_actions)):
        raise MessageError("bad_layout", f"{topic}: layout is not " + (f"{names} (2) × " if names else "")
                           + f"state ({n_states}) × action ({n_actions})")
    t = 2 if lead else 1
    arr = _floats(msg, offset + t * n_states * n_actions, topic)
    through = None
    if offset:
        through = arr[0]
        if not (through == int(through) and -1 <= through <= INT32_MAX):
            raise MessageError("bad_value", f"{topic}: fit stamp {through:g} is not a step (-1..{INT32_MAX})")
        through = int(through)
    tables = arr[offset:].reshape(t, n_states, n_actions)
    if np.any(tables < 0):
        raise MessageError("out_of_range", f"{topic}: negative {what}")
    return tables, through


def unpack_stamped_policy(msg, n_states, n_actions, topic="irldc/policy", atol=1e-6):
    """``(π (n, k), fitted_through or None)``: π finite, non-negative, rows summing to 1; the stamp the last step its
    fit covers (None: an unstamped policy, a tool's or an older estimator's)."""
    (pi,), through = _state_action_tables(msg, n_states, n_actions, topic, "probability")
    bad = np.flatnonzero(np.abs(pi.sum(axis=1) - 1.0) > atol)
    if bad.size:
        raise MessageError("out_of_range", f"{topic}: row of state {bad[0]} sums to {pi[bad[0]].sum():.6g}, not 1")
    return pi, through


def unpack_policy(msg, n_states, n_actions, topic="irldc/policy", atol=1e-6):
    """``π (n, k)`` of :func:`unpack_stamped_policy`."""
    return unpack_stamped_policy(msg, n_states, n_actions, topic, atol)[0]


class QueryTables(NamedTuple):
    table: np.ndarray               # U (n, k), what the learner acts by
    info: Optional[np.ndarray]      # I_w (n, k), whether a critique is worth asking; None from an older estimator
    fitted_through: Optional[int]   # the last step the fit it derives from covers; None unstamped


def unpack_query_tables(msg, n_states, n_actions, topic="irldc/query") -> QueryTables:
    """The query of active critiques: ``U`` and, beside it, ``I_w`` (bits), finite and non-negative, and its stamp."""
    tables, through = _state_action_tables(msg, n_states, n_actions, topic, "value", names=QUERY_TABLES)
    return QueryTables(tables[0], tables[1] if len(tables) == 2 else None, through)


def unpack_query(msg, n_states, n_actions, topic="irldc/query"):
    """``U (n, k)`` of :func:`unpack_query_tables`."""
    return unpack_query_tables(msg, n_states, n_actions, topic).table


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


# irldc/learner_events and irldc/estimator_status: JSON objects on std_msgs/String, in their own module.
from .json_messages import (LEARNER_EVENTS, STATUS_COUNTS, pack_estimator_status, pack_learner_event,  # noqa: E402,F401
                            take_estimator_status, take_learner_event, unpack_estimator_status,
                            unpack_learner_event)
