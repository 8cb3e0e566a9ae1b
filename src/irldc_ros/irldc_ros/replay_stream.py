"""The bag's records as the Estimator's input for ``irldc-replay``: every ``irldc/experience`` message validated
with the estimator's own unpacking, the learner's mode changes in order (or, for a bag from before they were
ordered, where that estimator acted), and the steps the bag lacks named."""

from __future__ import annotations

from irldc_core.estimator import UPDATE_MODES, ModeChange
from irldc_ros_base import topics

from . import bagio
from . import messages as m

def read_events(bag, names, world, *, skip_invalid=False):
    """The experience stream — records and the learner's mode changes (:class:`irldc_core.estimator.ModeChange`),
    validated as the estimator validates them — and the teacher's ``irldc/mode`` messages, in bag order:
    ``(kind, t_ns, value)`` with kind ``"experience"``, ``"mode_change"`` or ``"mode"``; the problems of the
    records skipped (``skip_invalid``) and the step numbers those records carry (they are in the bag)."""
    topic = names.get(topics.EXPERIENCE.name)
    if topic is None:
        raise bagio.BagError(bag.path, f"no {topics.EXPERIENCE.name} topic: not a teaching-session recording")
    _check_type(bag, topic, topics.EXPERIENCE.name)
    mode_topic = names.get(topics.MODE.name)
    if mode_topic is not None:
        _check_type(bag, mode_topic, topics.MODE.name)
    store = bagio.typestore()
    events, rejected, rejected_steps = [], [], []
    last_step = -1
    index = 0
    for msg in bag.messages:
        if msg.topic == mode_topic:
            mode = bagio.deserialize(bag.path, msg, store).data.strip()
            events.append(("mode", msg.t_ns, mode))
            continue
        if msg.topic != topic:
            continue
        index += 1
        record = bagio.deserialize(bag.path, msg, store)
        try:
            e = m.unpack_experience(record, world.n_states, world.n_actions, topic=topic, mode_changes=True)
            if e.step <= last_step:
                raise m.MessageError("unknown_step", f"{topic}: step {e.step} is not after the last recorded "
                                                     f"step {last_step} (steps strictly increase within a session)")
        except m.MessageError as exc:
            problem = f"experience record {index} (t={msg.t_ns} ns) breaks the contract: {exc}"
            if not skip_invalid:
                raise bagio.BagError(bag.path, problem) from None
            rejected.append(problem)
            if len(record.data):
                rejected_steps.append(int(record.data[0]))
            continue
        last_step = e.step
        events.append(("mode_change" if isinstance(e, ModeChange) else "experience", msg.t_ns, e))
    if index == 0:
        raise bagio.BagError(bag.path, f"no experience: {topic} holds no messages")
    return events, rejected, rejected_steps


def missing_steps(events, first=None, also_present=()):
    """``[first, last]`` ranges of the step numbers the experience stream lacks: from ``first`` (the
    session's first step; default: the first one recorded) to the last one recorded. ``also_present``: steps
    of records in the bag that were skipped. Nothing can be said of steps after the last recorded one."""
    steps = [value.step for kind, _, value in events if kind != "mode"]
    if not steps:
        return []
    last = steps[-1]                                            # steps strictly increase in the stream
    present = sorted(set(steps).union(s for s in also_present if 0 <= s <= last))
    expected = present[0] if first is None else min(first, present[0])
    gaps = []
    for step in present:
        if step > expected:
            gaps.append([expected, step - 1])
        expected = step + 1
    return gaps


def _steps(lo, hi):
    return f"step {lo}" if lo == hi else f"steps {lo}–{hi}"


def missing_note(result):
    """The note for the steps the bag lacks (``result["missing_ranges"]``), as lines; none if it lacks none."""
    gaps = list(result["missing_ranges"])
    lines = []
    if gaps and gaps[0][1] + 1 == result["first_recorded_step"]:    # before the first record: not recorded yet
        lo, hi = gaps.pop(0)
        why = (f"the session was resumed at step {hi + 1}; the earlier ones are in its session log"
               if result["session_next_step"] == hi + 1 else "recorder started late?")
        lines.append(f"  note: {_steps(lo, hi)} {'is' if lo == hi else 'are'} not in the bag ({why}): "
                     "θ is fitted without them")
    if gaps:
        count = sum(hi - lo + 1 for lo, hi in gaps)
        lines.append(f"  note: {count} step{'s' if count > 1 else ''} in {len(gaps)} gap{'s' if len(gaps) > 1 else ''} "
                     f"{'are' if count > 1 else 'is'} not in the bag (first: {_steps(*gaps[0])}; recorder lost "
                     "messages?): θ is fitted without them")
    return lines


def _check_type(bag, topic, relative):
    want = bagio.CONTRACT[relative].msgtype
    got = bag.topics[topic]
    if got != want:
        raise bagio.BagError(bag.path, f"{topic} has type {got}; the contract says {want}")


def legacy_stream(events, settle):
    """The ordered stream of a bag from an estimator before the ordered mode changes: a
    :class:`ModeChange` where that estimator's settle timer fired — at the first record at least
    ``settle`` s (bag time) after a ``learn``/``satisfied`` on ``irldc/mode`` — or at the end."""
    settle_ns = int(round(float(settle) * 1e9))
    out, pending, last_arrival = [], None, None
    for kind, t_ns, value in events:
        if kind == "experience":
            if pending is not None and last_arrival is not None and t_ns - last_arrival >= settle_ns:
                out.append(ModeChange(None, pending))
                pending = None
            out.append(value)
            last_arrival = t_ns
        elif kind == "mode" and value in UPDATE_MODES:
            pending = value
    if pending is not None:
        out.append(ModeChange(None, pending))
    return out


def stream(events, settle):
    """The Estimator's input: the bag's own ordered stream, or the legacy one (:func:`legacy_stream`)."""
    if any(kind == "mode_change" for kind, _, _ in events):
        return [value for kind, _, value in events if kind != "mode"]
    return legacy_stream(events, settle)
