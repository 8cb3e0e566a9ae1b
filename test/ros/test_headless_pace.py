"""A simulated teacher's pace, over real DDS (docs/GUIDE.md, "A scripted teacher outpaces the fits").

1. ``sync_batch``: the learner acts each batch on the fit of the batches before it (ALGORITHM.md §6):
   after a critiqued batch it waits for the estimator's next ``irldc/policy``; a batch nobody critiqued
   changes no data, so it does not wait (the rule itself: test/core/test_acting.py).
2. ``publish_warm``: an update whose restarts run publishes the warm optimum first (a person sees the
   robot answer at once), or — ``false``, for a simulated teacher that judges every estimate — only its
   final θ.
"""

import time

import numpy as np
import pytest

from irldc_ros import messages as m
from irldc_ros_base import topics

pytestmark = pytest.mark.ros
N, K = 100, 5
BATCH = 4


def test_after_a_critiqued_batch_the_learner_waits_for_the_next_policy(nodes, probe):
    nodes.start("learner", {"mode": "learn", "sync_batch": BATCH, "critique_window": 1.5, "step_period": 0.0,
                            "seed": 3, "policy_timeout": 60.0}, namespace="/bs")
    diag = probe.listen_topic(topics.DIAGNOSTICS, "/bs")
    decisions = probe.listen_topic(topics.DECISION, "/bs")
    policy = probe.publisher(topics.POLICY, "/bs")
    critique = probe.publisher(topics.CRITIQUE, "/bs")
    probe.wait_matched(policy)
    probe.wait_matched(critique)
    probe.wait_for(lambda: probe.diag(diag, "/bs/learner"), 30, "learner diagnostics")
    uniform = m.pack_policy(np.full((N, K), 1.0 / K))
    policy.publish(uniform)

    def decision(i):
        msgs = probe.wait_for(lambda: len(probe.messages(decisions)) > i and probe.messages(decisions), 60,
                              f"decision {i + 1}")
        return m.unpack_decision(msgs[i], N, K)

    for i in range(BATCH):                      # a critiqued batch ...
        critique.publish(m.pack_critique(m.Critique(decision(i).step, m.GOOD)))
    time.sleep(3.0)                             # ... and no decision until the estimator's next policy
    assert len(probe.messages(decisions)) == BATCH
    assert int(probe.diag(diag, "/bs/learner").get("batch waits", 0)) == 1
    policy.publish(uniform)
    for i in range(BATCH, 2 * BATCH):          # the next batch goes uncritiqued: nothing to fit, no wait
        decision(i)
    decision(2 * BATCH)
    assert int(probe.diag(diag, "/bs/learner").get("batch waits", 0)) == 1


@pytest.mark.parametrize("publish_warm", [True, False])
def test_an_update_that_restarts_publishes_its_warm_optimum_first_unless_told_not_to(nodes, probe, tmp_path,
                                                                                     publish_warm):
    ns = f"/pw{int(publish_warm)}"
    nodes.start("reward_estimator", {"publish_warm": publish_warm, "batch": 6, "log_dir": str(tmp_path / "logs"),
                                     "resume": False}, namespace=ns)
    diag = probe.listen_topic(topics.DIAGNOSTICS, ns)
    policies = probe.listen_topic(topics.POLICY, ns)
    experience = probe.publisher(topics.EXPERIENCE, ns)
    probe.wait_matched(experience)
    probe.wait_for(lambda: probe.diag(diag, f"{ns}/reward_estimator"), 30, "estimator diagnostics")
    start = len(probe.messages(policies))       # the session's θ = 0, published on start
    # A teacher who says "good" and "bad" to the same action in turn: whatever θ, its optimal actions
    # contradict half of the critiques, above ε + RESTART_MARGIN, so the restarts run.
    for step in range(1, 7):
        experience.publish(m.pack_experience(m.Experience(step, 0, 3, 1, m.GOOD if step % 2 else m.BAD, m.OWN)))
    values = probe.wait_for(lambda: (d := probe.diag(diag, f"{ns}/reward_estimator"))
                            and int(d.get("updates", 0)) == 1 and d, 60, "the update")
    time.sleep(1.0)                              # anything still on its way
    warm = int(values.get("warm estimates published", 0))
    received = len(probe.messages(policies)) - start
    if publish_warm:
        assert warm == 1 and received in (1, 2)  # the warm optimum, and a restart's better one if found
    else:
        assert warm == 0 and received == 1       # the update's final θ only
