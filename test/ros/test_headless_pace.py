"""A simulated teacher's pace, over real DDS (docs/GUIDE.md, "A scripted teacher outpaces the fits").

1. ``follow_fits``: the learner acts each batch on the fit of the batches before it (ALGORITHM.md §6):
   after every record it waits for the estimator's status to say it took it and, if it fitted there, for
   the ``irldc/policy`` stamped with that fit (the rule itself: test/core/test_acting.py).
2. ``publish_warm``: an update whose restarts run publishes the warm optimum first (a person sees the
   robot answer at once), or — ``false``, for a simulated teacher that judges every estimate — only its
   final θ.
"""

import time

import numpy as np
import pytest

from irldc_core import GridWorld
from irldc_ros import messages as m
from irldc_ros_base import topics

pytestmark = pytest.mark.ros
N, K = 100, 5


def test_following_the_fits_the_learner_waits_for_the_estimators_word_and_its_stamped_policy(nodes, probe):
    """The probe stands in for the estimator: it reads the records and says, on irldc/estimator_status, what
    it took and fitted; its policies carry the fit's stamp. No timer: the learner waits as long as it is told."""
    ns = "/bs"
    nodes.start("learner", {"mode": "learn", "follow_fits": True, "critique_window": 1.5, "step_period": 0.0,
                            "seed": 3}, namespace=ns)
    diag = probe.listen_topic(topics.DIAGNOSTICS, ns)
    decisions = probe.listen_topic(topics.DECISION, ns)
    experience = probe.listen_topic(topics.EXPERIENCE, ns)
    policy = probe.publisher(topics.POLICY, ns)
    status = probe.publisher(topics.ESTIMATOR_STATUS, ns)
    critique = probe.publisher(topics.CRITIQUE, ns)
    for pub in (policy, status, critique):
        probe.wait_matched(pub)
    probe.wait_for(lambda: probe.diag(diag, f"{ns}/learner"), 30, "learner diagnostics")
    uniform = np.full((N, K), 1.0 / K)
    features = len(GridWorld().feature_names)

    def say(next_step, fitted_through):
        counts = {"records": next_step, "demonstrations": 0, "critiques": next_step, "updates": 0,
                  "next_step": next_step, "records_missed": 0}
        status.publish(m.pack_estimator_status(session="s", counts=counts, mode=None, fitted_through=fitted_through,
                                               theta=[0.0] * features, log_likelihood=None))

    def decision(i):
        msgs = probe.wait_for(lambda: len(probe.messages(decisions)) > i and probe.messages(decisions), 60,
                              f"decision {i + 1}")
        return m.unpack_decision(msgs[i], N, K)

    def answered(i):
        """Critique decision i; once its record is out, no next decision until the estimator speaks."""
        critique.publish(m.pack_critique(m.Critique(decision(i).step, m.GOOD)))
        probe.wait_for(lambda: len(probe.messages(experience)) > i, 30, f"record {i}")
        time.sleep(1.0)                         # 100 of the learner's ticks
        assert len(probe.messages(decisions)) == i + 1
        return decision(i).step

    say(0, -1)
    policy.publish(m.pack_policy(uniform, fitted_through=-1))
    first = answered(0)
    say(first + 1, -1)                          # taken, not fitted: the next decision comes at once
    second = answered(1)
    say(second + 1, second)                     # taken and fitted: its policy is due ...
    time.sleep(1.0)
    assert len(probe.messages(decisions)) == 2
    values = probe.diag(diag, f"{ns}/learner")
    # its first policy, records 0 and 1 taken, the fit through 1's policy
    assert int(values.get("waits for the estimator", 0)) == 4, values
    policy.publish(m.pack_policy(uniform, fitted_through=second))      # ... and ends the wait
    decision(2)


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
