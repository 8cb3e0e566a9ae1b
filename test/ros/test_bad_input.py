"""Bad input on every subscribed topic is rejected with a warning and a diagnostics count;
no node dies and nothing valid is lost (ARCHITECTURE.md, "Field meanings")."""

import math

import pytest
from std_msgs.msg import Float64MultiArray, Int32, Int32MultiArray, String, UInt8

from irldc_ros import messages as m
from irldc_ros_base import topics

pytestmark = pytest.mark.ros
N, K = 100, 5


def ints(values, label=None):
    msg = Int32MultiArray(data=list(values))
    if label is not None:
        msg.layout.dim.append(m.MultiArrayDimension(label=label, size=len(values), stride=len(values)))
    return msg


def rejected(probe, diag, node):
    values = probe.diag(diag, node)
    return int(values["rejected total"]) if values else 0


def uniform_policy():
    return m.pack_policy([[1.0 / K] * K] * N)


def test_the_learner_rejects_bad_input_and_keeps_working(nodes, probe):
    learner = nodes.start("learner", {"mode": "learn", "critique_window": 5.0, "step_period": 0.0, "seed": 1},
                           namespace="/a")
    diag = probe.listen_topic(topics.DIAGNOSTICS, "/a")
    decisions = probe.listen_topic(topics.DECISION, "/a")
    experience = probe.listen_topic(topics.EXPERIENCE, "/a")
    pub = {t.name: probe.publisher(t, "/a") for t in (topics.MODE, topics.TEACHER_ACTION, topics.POLICY,
                                                      topics.CRITIQUE)}
    for p in pub.values():
        probe.wait_matched(p)
    probe.wait_for(lambda: probe.diag(diag, "/a/learner"), 30, "learner diagnostics")

    # before any policy exists: nothing to act on, nothing to critique
    pub["irldc/critique"].publish(m.pack_critique(m.Critique(m.LATEST, m.GOOD)))
    bad_policies = [
        Float64MultiArray(data=[0.2] * (N * K - 1)),                              # wrong length
        Float64MultiArray(data=[math.nan] + [0.2] * (N * K - 1)),                 # NaN
        Float64MultiArray(data=[0.2] * 100_000),                                  # oversized
        Float64MultiArray(data=[-0.2, 0.6, 0.2, 0.2, 0.2] + [0.2] * (N * K - 5)),  # negative probability
        Float64MultiArray(data=[0.5] * (N * K)),                                  # rows do not sum to 1
    ]
    mislabelled = uniform_policy()
    mislabelled.layout.dim[0].label = "cell"
    bad_policies.append(mislabelled)
    probe.wait_for(lambda: rejected(probe, diag, "/a/learner") == 1, 30, "the early critique rejected")
    for i, msg in enumerate(bad_policies):
        # irldc/policy keeps only the latest sample (transient local, depth 1): one at a time
        pub["irldc/policy"].publish(msg)
        probe.wait_for(lambda: rejected(probe, diag, "/a/learner") == 2 + i, 30, f"bad policy {i} rejected")
    pub["irldc/teacher_action"].publish(UInt8(data=9))       # out of range
    pub["irldc/teacher_action"].publish(UInt8(data=2))       # valid, but not in demonstrate mode
    pub["irldc/mode"].publish(String(data="fly"))
    for msg in (ints([1, 2, 3]), ints([0, 0]), ints([0, 2]), ints([-5, 1]), ints([0, 1], label="value,step")):
        pub["irldc/critique"].publish(msg)
    expected = 1 + len(bad_policies) + 2 + 1 + 5
    probe.wait_for(lambda: rejected(probe, diag, "/a/learner") == expected, 30, f"{expected} rejections")
    assert probe.messages(decisions) == []
    values = probe.diag(diag, "/a/learner")
    assert int(values["rejected irldc/policy not_finite"]) == 1
    assert int(values["rejected irldc/policy oversized"]) == 1
    assert int(values["rejected irldc/critique bad_value"]) == 2

    # a valid policy: it acts, and a valid critique of its decision is not lost
    pub["irldc/policy"].publish(uniform_policy())
    first = m.unpack_decision(probe.wait_for(lambda: probe.messages(decisions), 30, "a decision")[0], N, K)
    pub["irldc/critique"].publish(m.pack_critique(m.Critique(first.step + 1000, m.GOOD)))   # unknown step
    pub["irldc/critique"].publish(m.pack_critique(m.Critique(first.step, m.BAD)))
    record = probe.wait_for(lambda: probe.messages(experience), 30, "its experience")[0]
    assert m.unpack_experience(record, N, K) == m.Experience(first.step, first.state, first.action,
                                                              m.unpack_experience(record, N, K).next_state,
                                                              m.BAD, m.OWN)
    probe.wait_for(lambda: rejected(probe, diag, "/a/learner") == expected + 1, 30, "the unknown step rejected")
    assert learner.poll() is None


def test_the_estimator_rejects_bad_experience_and_records_every_valid_one(nodes, probe, tmp_path):
    estimator = nodes.start("reward_estimator", {"log_dir": tmp_path / "logs", "batch": 1000}, namespace="/b")
    diag = probe.listen_topic(topics.DIAGNOSTICS, "/b")
    pub = probe.publisher(topics.EXPERIENCE, "/b")
    mode = probe.publisher(topics.MODE, "/b")
    probe.wait_matched(pub)
    probe.wait_matched(mode)
    probe.wait_for(lambda: probe.diag(diag, "/b/reward_estimator"), 30, "estimator diagnostics")

    def valid(step):
        return m.pack_experience(m.Experience(step, step, step % K, step + 1, (1, -1, 0)[step % 3], 1))

    bad = [
        ints([0, 1, 2, 3, 1]),                      # wrong length
        ints([20, N, 0, 1, 1, 1]),                  # state out of range
        ints([21, 1, K, 1, 1, 1]),                  # action out of range
        ints([22, 1, 0, -1, 1, 1]),                 # next_state out of range
        ints([23, 1, 0, 1, 2, 1]),                  # critique not in {+1, -1, 0}
        ints([24, 1, 0, 1, 1, 3]),                  # unknown source
        ints([25, 1, 0, 1, 1, 1], label="a,b,c,d,e,f"),   # fields not of the contract
        ints(list(range(10_000))),                  # oversized
        ints([-3, 1, 0, 1, 1, 1]),                  # negative step
    ]
    sent_bad = 0
    for step in range(10):
        pub.publish(valid(step))
        if step < len(bad):
            pub.publish(bad[step])
            sent_bad += 1
        if step in (3, 6):
            pub.publish(valid(step))                # a repeated step: unknown, not recorded twice
            pub.publish(valid(step - 2))            # an earlier step
            sent_bad += 2
    mode.publish(String(data="teach!"))
    sent_bad += 1
    probe.wait_for(lambda: rejected(probe, diag, "/b/reward_estimator") == sent_bad, 30, f"{sent_bad} rejections")
    reply = probe.call_trigger("/b/" + topics.UPDATE_REWARD)
    assert reply["records"] == 10
    assert reply["critiques"] == sum((1, -1, 0)[s % 3] != 0 for s in range(10))
    values = probe.diag(diag, "/b/reward_estimator")
    assert int(values["rejected irldc/experience unknown_step"]) == 4
    assert int(values["rejected irldc/experience out_of_range"]) == 3
    assert estimator.poll() is None


def test_the_estimator_rejects_bad_records_sent_again_and_takes_none_it_did_not_ask_for(nodes, probe, tmp_path):
    estimator = nodes.start("reward_estimator", {"log_dir": tmp_path / "logs", "batch": 1000, "resume": False},
                            namespace="/b")
    diag = probe.listen_topic(topics.DIAGNOSTICS, "/b")
    again = probe.publisher(topics.EXPERIENCE_AGAIN, "/b")
    probe.wait_matched(again)
    probe.wait_for(lambda: probe.diag(diag, "/b/reward_estimator"), 30, "estimator diagnostics")
    bad = [ints([0, 1, 2, 3, 1]), ints([1, N, 0, 1, 1, 1]), ints([2, 1, 0, 1, 1, 3]), ints(list(range(10_000)))]
    for msg in bad:
        again.publish(msg)
    again.publish(m.pack_experience(m.Experience(0, 1, 0, 2, m.GOOD, m.OWN)))    # valid, but never asked for
    values = probe.wait_for(lambda: (v := probe.diag(diag, "/b/reward_estimator") or {}).get("records repeated")
                            == "1" and rejected(probe, diag, "/b/reward_estimator") == len(bad) and v, 30,
                            "the bad ones rejected, the unasked one dropped")
    assert int(values["rejected irldc/experience_again out_of_range"]) == 1
    assert values["records"] == "0" and estimator.poll() is None


def test_the_simulated_teacher_rejects_bad_input(nodes, probe):
    teacher = nodes.start("simulated_teacher", {"start_delay": 600.0}, namespace="/c")
    diag = probe.listen_topic(topics.DIAGNOSTICS, "/c")
    state = probe.publisher(topics.STATE, "/c")
    decision = probe.publisher(topics.DECISION, "/c")
    reward = probe.publisher(topics.REWARD, "/c")
    for p in (state, decision, reward):
        probe.wait_matched(p)
    probe.wait_for(lambda: probe.diag(diag, "/c/simulated_teacher"), 30, "teacher diagnostics")
    sends = [(state, Int32(data=1000)), (decision, ints([0, 1])), (decision, ints([0, 1, 7])),
             (reward, Float64MultiArray(data=[math.nan] * 5)), (reward, Float64MultiArray(data=[1.0] * 6))]
    for i, (pub, msg) in enumerate(sends, start=1):
        pub.publish(msg)          # one at a time: state and reward keep only their latest sample
        probe.wait_for(lambda: rejected(probe, diag, "/c/simulated_teacher") == i, 30, f"rejection {i}")
    assert teacher.poll() is None
