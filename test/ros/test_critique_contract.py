"""Where a critique lands (learner.on_critique, ARCHITECTURE.md "Field meanings").

Over real DDS to the learner process: a critique counts for the decision awaiting one
(by its step, or ``-1`` for the latest); one for a step still to come is an unknown step,
a second one for the same decision a duplicate, one for an earlier decision late. Each of
those is rejected with its reason counted in diagnostics, and the record of every decision
carries exactly the critique that was accepted for it.
"""

import time

import pytest

from irldc_ros import messages as m
from irldc_ros_base import topics

pytestmark = pytest.mark.ros
N, K = 100, 5
WINDOW = 8.0          # seconds a decision waits for its critique (no advance: the window runs out); room for load


def counts(values, *keys):
    return {key: int(values.get(key, 0)) for key in keys}


def test_late_duplicate_and_unknown_step_critiques_are_rejected_and_counted(nodes, probe):
    learner = nodes.start("learner", {"mode": "learn", "critique_window": WINDOW, "advance_on_critique": False,
                                      "step_period": 0.0, "seed": 3}, namespace="/cc")
    diag = probe.listen_topic(topics.DIAGNOSTICS, "/cc")
    decisions = probe.listen_topic(topics.DECISION, "/cc")
    experience = probe.listen_topic(topics.EXPERIENCE, "/cc")
    critique = probe.publisher(topics.CRITIQUE, "/cc")
    policy = probe.publisher(topics.POLICY, "/cc")
    probe.wait_matched(critique)
    probe.wait_matched(policy)
    probe.wait_for(lambda: probe.diag(diag, "/cc/learner"), 30, "learner diagnostics")

    def send(step, value):
        critique.publish(m.pack_critique(m.Critique(step, value)))

    def decision(i):
        msgs = probe.wait_for(lambda: len(probe.messages(decisions)) > i and probe.messages(decisions), 30,
                              f"decision {i}")
        return m.unpack_decision(msgs[i], N, K)

    def record(step):
        def find():
            for msg in probe.messages(experience):
                e = m.unpack_experience(msg, N, K)
                if e.step == step:
                    return e
            return None
        return probe.wait_for(find, 30 + WINDOW, f"the record of step {step}")

    keys = ("rejected irldc/critique unknown_step", "rejected irldc/critique duplicate",
            "rejected irldc/critique late", "critiques good", "critiques bad")

    def wait_counts(*values):
        want = dict(zip(keys, values))
        try:
            probe.wait_for(lambda: counts(probe.diag(diag, "/cc/learner") or {}, *keys) == want, 30, "the counts")
        except AssertionError:
            raise AssertionError(f"diagnostics count {counts(probe.diag(diag, '/cc/learner') or {}, *keys)}, "
                                 f"expected {want}") from None

    policy.publish(m.pack_policy([[1.0 / K] * K] * N))
    first = decision(0)
    decided_at = time.monotonic()
    send(first.step + 1, m.BAD)          # a step not decided yet: unknown
    send(first.step, m.GOOD)             # the decision awaiting a critique: accepted
    wait_counts(1, 0, 0, 1, 0)
    # advance_on_critique false: the window stays open, so a second critique of this step is a duplicate
    send(first.step, m.BAD)              # the same step again: a duplicate, the first one stands
    send(m.LATEST, m.BAD)                # "the latest decision" again: a duplicate too
    wait_counts(1, 2, 0, 1, 0)
    e0 = record(first.step)
    assert time.monotonic() - decided_at >= WINDOW - 1.0, \
        "the window closed on the critique, though advance_on_critique is false"
    assert (e0.state, e0.action, e0.critique, e0.source) == (first.state, first.action, m.GOOD, m.OWN)

    second = decision(1)
    assert second.step > first.step
    send(first.step, m.GOOD)             # the previous decision's window is over: late
    send(m.LATEST, m.BAD)                # lands on the decision now awaiting one
    # One good (the first decision's) and one bad (the second's): the late "good" was not taken.
    wait_counts(1, 2, 1, 1, 1)
    assert learner.poll() is None
