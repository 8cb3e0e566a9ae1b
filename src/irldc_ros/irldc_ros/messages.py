"""Message layouts of the IRLDC topics: packing, and validation at the boundary.

One definition shared by the nodes, the teachers and the rosbag2 tools
(ARCHITECTURE.md, "Topics"). No node state lives here: plain functions over
``std_msgs`` messages and records.

Layouts (every multi-array carries ``layout.dim[0].label`` naming its fields):

    irldc/decision    Int32MultiArray    [step, state, action]
    irldc/critique    Int32MultiArray    [step, value]          step -1 = the latest decision
    irldc/experience  Int32MultiArray    [step, state, action, next_state, critique, source]
    irldc/reward      Float64MultiArray  θ, label = the feature names
    irldc/policy      Float64MultiArray  π_θ (n × k) row-major, dims "state" (n) and "action" (k)
    irldc/mode        String             demonstrate | learn | pause | satisfied
    irldc/teacher_action  UInt8          action index
    irldc/state       Int32              the learner's current state

Every ``unpack_*`` returns a typed record or raises :class:`MessageError`,
whose ``reason`` is a short key for the diagnostics counters and whose text
says what was wrong. A message with an empty layout (typed by hand with
``ros2 topic pub``) is accepted; a layout that names other fields is not.
"""

from __future__ import annotations

from typing import NamedTuple, Sequence

import numpy as np
from std_msgs.msg import (Float64MultiArray, Int32, Int32MultiArray, MultiArrayDimension, String,
                          UInt8)

MODES = ("demonstrate", "learn", "pause", "satisfied")
DECISION_FIELDS = ("step", "state", "action")
CRITIQUE_FIELDS = ("step", "value")
EXPERIENCE_FIELDS = ("step", "state", "action", "next_state", "critique", "source")
LATEST = -1                 # critique step meaning "the latest decision"
GOOD, BAD, NONE = 1, -1, 0
DEMONSTRATION, OWN = 0, 1   # experience source
MAX_ELEMENTS = 1_000_000    # larger arrays are refused before they are read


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


class Experience(NamedTuple):
    step: int
    state: int
    action: int
    next_state: int
    critique: int   # +1, -1, or 0 (none received)
    source: int     # 0 demonstration, 1 the learner's own action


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


def pack_reward(theta, feature_names: Sequence[str]) -> Float64MultiArray:
    theta = np.asarray(theta, dtype=float)
    msg = Float64MultiArray(data=theta.tolist())
    return _layout(msg, [(",".join(feature_names), len(theta), len(theta))])


def pack_policy(pi) -> Float64MultiArray:
    pi = np.asarray(pi, dtype=float)
    n, k = pi.shape
    msg = Float64MultiArray(data=pi.ravel().tolist())
    return _layout(msg, [("state", n, n * k), ("action", k, k)])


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


def unpack_experience(msg, n_states, n_actions, topic="irldc/experience") -> Experience:
    step, state, action, next_state, critique, source = _fields(msg, EXPERIENCE_FIELDS, topic)
    if step < 0:
        raise MessageError("bad_step", f"{topic}: step {step} is negative")
    _in_range(topic, "state", state, n_states)
    _in_range(topic, "action", action, n_actions)
    _in_range(topic, "next_state", next_state, n_states)
    if critique not in (GOOD, BAD, NONE):
        raise MessageError("bad_value", f"{topic}: critique {critique}, expected +1, -1 or 0")
    if source not in (DEMONSTRATION, OWN):
        raise MessageError("bad_value", f"{topic}: source {source}, expected 0 (demonstration) or 1 (own)")
    return Experience(step, state, action, next_state, critique, source)


def experience_from_json(obj) -> Experience:
    """An :class:`Experience` from a mapping (a log line); ValueError when a field is missing or not an integer."""
    values = []
    for name in EXPERIENCE_FIELDS:
        v = obj.get(name) if isinstance(obj, dict) else None
        if isinstance(v, bool) or not isinstance(v, int):
            raise ValueError(f"field {name!r}: expected an integer, got {v!r}")
        values.append(v)
    return Experience(*values)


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


def unpack_policy(msg, n_states, n_actions, topic="irldc/policy", atol=1e-6):
    """``π (n, k)``: finite, non-negative, rows summing to 1."""
    arr = _floats(msg, n_states * n_actions, topic)
    dims = msg.layout.dim
    if dims and (len(dims) != 2 or (dims[0].label, dims[0].size, dims[1].label, dims[1].size)
                 != ("state", n_states, "action", n_actions)):
        raise MessageError("bad_layout", f"{topic}: layout is not state ({n_states}) × action ({n_actions})")
    pi = arr.reshape(n_states, n_actions)
    if np.any(pi < 0):
        raise MessageError("out_of_range", f"{topic}: negative probability")
    bad = np.flatnonzero(np.abs(pi.sum(axis=1) - 1.0) > atol)
    if bad.size:
        raise MessageError("out_of_range", f"{topic}: row of state {bad[0]} sums to {pi[bad[0]].sum():.6g}, not 1")
    return pi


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
