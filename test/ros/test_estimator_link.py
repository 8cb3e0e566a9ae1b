"""The learner's records reach the estimator, not merely some reader (real DDS, separate processes).

A CI run under load lost a whole session's demonstrations: the simulated teacher reads irldc/experience
too, was matched a second before the estimator, and the learner sent the 100 demonstration records to it
alone (a volatile topic keeps nothing for a late reader). Now the learner keeps its records, and refuses
demonstrations, until the estimator — the node publishing irldc/policy — reads irldc/experience; and an
estimator that does receive a record after a gap in the numbering says so and counts it.
"""

import pytest

from irldc_ros import messages as m
from irldc_ros_base import topics

from graph_helpers import start_learner

pytestmark = pytest.mark.ros

RIGHT = 3


def experience_steps(probe, name):
    return [m.unpack_experience(msg, 100, 5, mode_changes=True).step for msg in probe.messages(name)]


def test_the_learner_keeps_its_records_until_the_estimator_reads_them(nodes, probe, tmp_path):
    diag, experience, action = start_learner(nodes, probe, {"mode": "pause", "seed": 1})   # the probe: a
    mode = probe.publisher(topics.MODE)                                                     # reader, not the estimator
    probe.wait_matched(mode, timeout=60)
    mode.publish(m.pack_mode(m.DEMONSTRATE))
    probe.wait_for(lambda: (probe.diag(diag, "/learner") or {}).get("mode") == m.DEMONSTRATE, 30, "demonstrate mode")
    action.publish(m.pack_action(RIGHT))
    probe.wait_for(lambda: (probe.diag(diag, "/learner") or {}).get("rejected irldc/teacher_action no_estimator") == "1",
                   30, "the demonstration refused for want of an estimator")
    held = probe.wait_for(lambda: int((probe.diag(diag, "/learner") or {}).get("records kept for a reader", 0)), 30,
                          "the mode change kept")
    assert held == 1 and probe.messages(experience) == []          # matched reader or not: nothing sent

    nodes.start("reward_estimator", {"log_dir": tmp_path / "logs", "resume": False, "batch": 1000})
    probe.wait_for(lambda: experience_steps(probe, experience) == [0], 60, "the kept record, once the estimator reads")
    probe.wait_for(lambda: (probe.diag(diag, "/learner") or {}).get("records kept for a reader") == "0", 30,
                   "nothing kept")
    action.publish(m.pack_action(RIGHT))                          # now taken
    probe.wait_for(lambda: experience_steps(probe, experience) == [0, 1], 60, "the demonstration's record")
    est = probe.wait_for(lambda: (v := probe.diag(diag, "/reward_estimator")) and v.get("records") == "1" and v, 60,
                         "the estimator holding the demonstration")
    assert est.get("learner mode") == m.DEMONSTRATE                 # it read the mode change, step 0, too
    assert "records missed" not in est


def test_an_estimator_that_missed_records_says_so(nodes, probe, tmp_path):
    # wait_for_estimator: false is the learner sending to any reader (no estimator in the graph)
    diag, experience, action = start_learner(nodes, probe, {"mode": "demonstrate", "seed": 1,
                                                            "wait_for_estimator": False})
    action.publish(m.pack_action(RIGHT))
    probe.wait_for(lambda: experience_steps(probe, experience) == [0], 60, "the record sent to the probe alone")

    proc = nodes.start("reward_estimator", {"log_dir": tmp_path / "logs", "resume": False, "batch": 1000})
    probe.wait_for(lambda: probe.diag(diag, "/reward_estimator"), 60, "the estimator's diagnostics")
    probe.wait_for(lambda: any(i.node_name == "reward_estimator" for i in
                               probe.node.get_subscriptions_info_by_topic("/" + topics.EXPERIENCE.name)), 60,
                   "the estimator's reader")

    def sent_and_counted():
        action.publish(m.pack_action(RIGHT))
        values = probe.diag(diag, "/reward_estimator") or {}
        return int(values.get("records", 0)) >= 1 and values

    # the learner may still be matching the new reader: demonstrate until one record reaches the estimator
    est = probe.wait_for(sent_and_counted, 60, "a record the estimator received")
    steps = experience_steps(probe, experience)
    assert int(est["records missed"]) >= 1 and int(est["records missed"]) <= len(steps) - 1
    assert "never received" in nodes.log(proc)
