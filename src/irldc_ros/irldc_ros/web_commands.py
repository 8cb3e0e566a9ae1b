"""What the teaching page may send (teach_web's websocket): its key table and every command checked.

Plain logic, no ROS: :func:`parse_command` turns one websocket message into a :class:`Command` or a
:class:`irldc_ros.messages.MessageError` with its diagnostics key (a refusal the page shows in words
carries ``what`` and ``step``: :func:`irldc_core.teaching.refusal_words`).
"""

from __future__ import annotations

import json

from irldc_core import teaching
from irldc_core.domains import registry

from . import messages as m
from .teleop_key import CRITIQUE_KEYS, MODE_KEYS

WS_TOPIC = "websocket"             # the diagnostics key of what arrives from the page
CRITIQUE_WORDS = {word: value for value, word in CRITIQUE_KEYS.values()}      # "good" -> +1, "bad" -> -1


def key_map(kind):
    """``{key: {"type", value}}``: what each key does on the page (the kind's letters and arrows of
    :data:`irldc_core.domains.registry.KINDS`, the keyboard teacher's critique and mode keys)."""
    row = registry.kind(kind)
    keys = {k: {"type": "action", "action": a} for k, a in row.keys.items()}
    keys.update({k: {"type": "action", "action": a} for k, a in row.arrows.items()})
    keys.update({k: {"type": "critique", "value": word} for k, (_, word) in CRITIQUE_KEYS.items()})
    keys.update({k: {"type": "mode", "mode": mode} for k, mode in MODE_KEYS.items()})
    return keys


# ---------------------------------------------------------------- what the page may send
class Command(dict):
    """One validated command from the page: ``{"type": "critique"|"action"|"mode", ...}``."""


def parse_command(raw, n_actions, *, max_bytes, known_steps, requests=None):
    """A :class:`Command` from one websocket message, or :class:`messages.MessageError`.

    ``known_steps``: the decision steps the page may critique, oldest first (a
    critique without ``step`` means the latest decision, as ``teleop_key`` sends
    it). ``requests``: step → asks, filled by :func:`messages.remember_request`
    (budget mode); a critique of a decision that did not ask is refused, and so is one of a
    decision whose request has not arrived yet while requests are coming (request and decision
    travel on two topics, so the decision may come first).
    """
    if isinstance(raw, bytes):
        raise m.MessageError("binary", f"{WS_TOPIC}: a binary message ({len(raw)} bytes); the page sends JSON text")
    if len(raw) > max_bytes:
        raise m.MessageError("oversized", f"{WS_TOPIC}: {len(raw)} characters, more than {max_bytes}")
    try:
        obj = json.loads(raw)
    except (ValueError, RecursionError):       # RecursionError: "[[[[…" nested past the parser's depth
        shown = raw if len(raw) <= 40 else raw[:40] + "…"
        raise m.MessageError("not_json", f"{WS_TOPIC}: not JSON: {shown!r}") from None
    if not isinstance(obj, dict) or not isinstance(obj.get("type"), str):
        raise m.MessageError("bad_layout", f"{WS_TOPIC}: expected an object with a 'type'")
    what = obj["type"]
    if what == "critique":
        word = obj.get("value")
        if not isinstance(word, str) or word not in CRITIQUE_WORDS:
            raise m.MessageError("bad_value", f"{WS_TOPIC}: critique value {word!r}, expected 'good' or 'bad'")
        step = obj.get("step", m.LATEST)
        if isinstance(step, bool) or not isinstance(step, int):
            raise m.MessageError("bad_step", f"{WS_TOPIC}: critique step {step!r} is not an integer")
        if step != m.LATEST and step not in known_steps:
            raise _refusal("unknown_step", "critique", f"{WS_TOPIC}: critique of step {step}, which is not a recent "
                                                       f"decision", step)
        shown_ms = obj.get("shown_ms")
        if shown_ms is not None and (isinstance(shown_ms, bool) or not isinstance(shown_ms, (int, float))
                                     or not 0 <= shown_ms < 1e9):
            raise m.MessageError("bad_value", f"{WS_TOPIC}: shown_ms {shown_ms!r} is not a duration in ms")
        if step != m.LATEST and shown_ms is not None:
            # the person answers what they had read: the decision before, if this one had just appeared
            at = list(known_steps).index(step)
            step = teaching.meant_step(step, shown_ms / 1000.0, known_steps[at - 1] if at > 0 else None)
        target = known_steps[-1] if step == m.LATEST and known_steps else step
        asks = m.decision_asks(requests or {}, target)
        if asks is False:
            raise _refusal("not_requested", "critique", f"{WS_TOPIC}: critique of step {target}, which did not ask "
                                                        f"for one (budget mode: the learner acts on)", target)
        if asks is None:
            raise m.MessageError("request_pending", f"{WS_TOPIC}: critique of step {target}, whose critique "
                                                    f"request has not arrived yet (budget mode)")
        return Command(type="critique", step=step, value=CRITIQUE_WORDS[word])
    if what == "action":
        a = obj.get("action")
        if isinstance(a, bool) or not isinstance(a, int):
            raise m.MessageError("bad_value", f"{WS_TOPIC}: action {a!r} is not an integer")
        if not 0 <= a < n_actions:
            raise m.MessageError("out_of_range", f"{WS_TOPIC}: action {a} outside 0..{n_actions - 1}")
        return Command(type="action", action=a)
    if what == "mode":
        mode = obj.get("mode")
        if not isinstance(mode, str) or mode not in m.MODES:
            raise m.MessageError("bad_value", f"{WS_TOPIC}: mode {mode!r} is not one of {', '.join(m.MODES)}")
        return Command(type="mode", mode=mode)
    shown = what if len(what) <= 40 else what[:40] + "…"
    raise m.MessageError("unknown_type", f"{WS_TOPIC}: unknown message type {shown!r}")


def _refusal(reason, what, text, step=None):
    """A :class:`messages.MessageError` the page shows in words (:func:`irldc_core.teaching.refusal_words`)."""
    exc = m.MessageError(reason, text)
    exc.what, exc.step = what, step
    return exc
