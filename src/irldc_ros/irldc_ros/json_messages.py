"""The JSON messages on ``std_msgs/String``: ``irldc/learner_events`` and ``irldc/estimator_status``.

Packing and the field-by-field check of each (re-exported by :mod:`irldc_ros.messages`); a malformed
one raises :class:`MessageError` with its diagnostics key.
"""

from __future__ import annotations

import json

import numpy as np
from std_msgs.msg import String

from irldc_core.estimator import MODES
from irldc_core.limits import INT32_MAX
from irldc_core.limits import shown as _shown
from irldc_core.teaching.session_record import MAX_TEXT, MessageError


# ---- irldc/learner_events (docs/GUIDE.md, "A person's timing")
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


def take_estimator_status(msg, n_features, diag, topic="irldc/estimator_status"):
    """A reader's :func:`unpack_estimator_status`: the status, or ``None`` after a malformed one was rejected."""
    try:
        return unpack_estimator_status(msg, n_features, topic)
    except MessageError as exc:
        diag.reject(topic, exc)
        return None
