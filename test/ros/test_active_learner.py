"""Active critiques through the node graph (issue 15), over real DDS between real processes.

1. The learner with ``exploration: active`` acts by the latest ``irldc/query`` table: at every
   state the action the table ranks first (here one the uniform policy would pick one time in
   five), and the next table as soon as it comes; a malformed table is rejected and counted.
2. The whole loop: the simulated teacher demonstrates and critiques, the reward estimator
   publishes the query table of :mod:`irldc_core.active` after its fits and again after every
   critique, and the learner's decisions follow it.
"""

import numpy as np
import pytest
from std_msgs.msg import Float64MultiArray

from irldc_core import GridWorld
from irldc_ros import messages as m
from irldc_ros_base import topics

pytestmark = pytest.mark.ros
N, K = 100, 5


def table(best):
    """A query table whose top action at state s is ``best(s)``."""
    U = np.full((N, K), 0.1)
    U[np.arange(N), [best(s) for s in range(N)]] = 1.0
    return U


def test_the_learner_acts_by_the_latest_query_table(nodes, probe):
    learner = nodes.start("learner", {"mode": "learn", "exploration": "active", "critique_window": 0.0,
                                      "step_period": 0.0, "seed": 5}, namespace="/al")
    diag = probe.listen_topic(topics.DIAGNOSTICS, "/al")
    decisions = probe.listen_topic(topics.DECISION, "/al")
    policy = probe.publisher(topics.POLICY, "/al")
    query = probe.publisher(topics.QUERY, "/al")
    status = probe.publisher(topics.ESTIMATOR_STATUS, "/al")
    for pub in (policy, query, status):
        probe.wait_matched(pub)
    probe.wait_for(lambda: probe.diag(diag, "/al/learner"), 30, "learner diagnostics")

    def decided_after(i, count):
        msgs = probe.wait_for(lambda: len(probe.messages(decisions)) >= i + count and probe.messages(decisions),
                              60, f"{count} decisions after the {i}th")
        return [m.unpack_decision(msg, N, K) for msg in msgs[i:i + count]]

    # A new fit's policy (stamped: through step 5; the estimator's status says it fitted there) while the query
    # held is an older fit's (step 2): the learner waits for the query of its policy's fit, by the stamps (no
    # timer), then follows it.
    query.publish(m.pack_query(table(lambda s: 0), np.zeros((N, K)), fitted_through=2))
    probe.wait_for(lambda: int((probe.diag(diag, "/al/learner") or {}).get("query tables received", 0)) == 1,
                   30, "the older fit's table received")
    counts = {"records": 6, "demonstrations": 6, "critiques": 0, "updates": 1, "next_step": 6, "records_missed": 0}
    status.publish(m.pack_estimator_status(session="s", counts=counts, mode="learn", fitted_through=5,
                                           theta=[0.0] * len(GridWorld().feature_names), log_likelihood=-3.0))
    policy.publish(m.pack_policy(np.full((N, K), 1.0 / K), fitted_through=5))
    probe.wait_for(lambda: int((probe.diag(diag, "/al/learner") or {}).get("waits for the estimator", 0)) == 1,
                   30, "the learner waiting for the query of the fit through step 5")
    assert not probe.messages(decisions)
    query.publish(m.pack_query(table(lambda s: (s + 2) % K), np.zeros((N, K)), fitted_through=5))
    first = decided_after(0, 20)
    assert all(d.action == (d.state + 2) % K for d in first), first

    # A malformed table (a negative value) is rejected and counted; the last good one stays in force.
    bad = Float64MultiArray(data=[-1.0] * (N * K))
    query.publish(bad)
    probe.wait_for(lambda: int((probe.diag(diag, "/al/learner") or {}).get("rejected irldc/query out_of_range", 0)) == 1,
                   30, "the rejection counted")
    # The next table (the estimator's refresh after a critique) takes over.
    query.publish(m.pack_query(table(lambda s: (3 * s + 1) % K), np.zeros((N, K)), fitted_through=5))
    probe.wait_for(lambda: int((probe.diag(diag, "/al/learner") or {}).get("query tables received", 0)) == 3,
                   30, "the second table received")
    start = len(probe.messages(decisions))
    later = decided_after(start + 2, 20)           # skip the decisions in flight when it arrived
    assert all(d.action == (3 * d.state + 1) % K for d in later), later
    assert learner.poll() is None


@pytest.mark.parametrize("epsilon", [0.0, 0.1])
def test_the_estimator_serves_query_tables_and_the_learner_follows_them(nodes, probe, tmp_path, epsilon):
    """ε = 0.1: a teacher that errs, and an estimator that assumes it (its query tables weigh the
    doubts of step 6, :func:`irldc_core.active.doubts`)."""
    ns = "/aq" if epsilon == 0 else "/aqe"
    diag = probe.listen_topic(topics.DIAGNOSTICS, ns)
    stream = []             # ("query" | "decision", message) in the order the probe received them
    for kind, topic in (("query", topics.QUERY), ("decision", topics.DECISION)):
        probe._subs.append(probe.node.create_subscription(
            topic.type, f"{ns}/{topic.name}", lambda msg, kind=kind: stream.append((kind, msg)), topic.qos))
    nodes.start("reward_estimator", {"log_dir": tmp_path / "logs", "resume": False, "batch": 5, "seed": 2,
                                     "epsilon": epsilon}, namespace=ns)
    nodes.start("learner", {"exploration": "active", "critique_window": 2.0, "step_period": 0.0, "seed": 4},
                namespace=ns)
    nodes.start("simulated_teacher", {"demo_steps": 30, "demo_optimality": 0.6, "critique_budget": 15,
                                      "satisfied_score": 2.0, "seed": 6, "start_delay": 3.0, "epsilon": epsilon},
                namespace=ns)

    def values(node):
        return probe.diag(diag, f"{ns}/{node}") or {}

    def critiques():
        v = values("learner")
        return int(v.get("critiques good", 0)) + int(v.get("critiques bad", 0))

    probe.wait_for(lambda: critiques() >= 15, 180, "15 critiques")
    est = probe.wait_for(lambda: int(values("reward_estimator").get("critiques", 0)) >= 15 and values("reward_estimator"),
                         30, "the estimator counting them")
    published, updates = int(est.get("query tables published", 0)), int(est["updates"])
    # A table after every fit, and a reweighted one after every critique between fits (every
    # critique after the first fit publishes one: at least the 10 after the first batch of 5).
    assert updates >= 3 and published >= 10, est
    assert "doubted states" in est, est          # step 6's count of the last table (0 unless ε > 0 doubts)
    assert int(values("learner").get("query tables received", 0)) >= updates

    # Each decision follows one of the last two tables the probe had seen before it (the learner may
    # act just before or after the refresh a critique triggers); ties allow any of the tied actions.
    tables, followed, decided = [], 0, 0
    for kind, msg in list(stream):
        if kind == "query":
            q = m.unpack_query_tables(msg, N, K)     # U, and the estimator's I_w beside it, stamped with its fit
            assert q.info is not None and q.fitted_through is not None and q.fitted_through >= 0
            t = q.table
            assert np.all(np.isfinite(t)) and np.all(t >= 0) and np.all(q.info <= t + 1e-9)
            tables.append(t)
            continue
        d = m.unpack_decision(msg, N, K)
        if not tables:
            continue
        decided += 1
        followed += any(d.action in np.flatnonzero(t[d.state] >= t[d.state].max() - 1e-12) for t in tables[-2:])
    assert decided >= 12 and followed >= 0.9 * decided, (followed, decided)


def test_query_tables_travel_in_the_policy_layout_and_bad_ones_are_refused():
    U = np.abs(np.random.default_rng(0).normal(size=(N, K)))
    msg = m.pack_query(U)
    assert [(d.label, d.size) for d in msg.layout.dim] == [("state", N), ("action", K)]
    np.testing.assert_array_equal(m.unpack_query(msg, N, K), U)
    for bad, reason in ((Float64MultiArray(data=[0.0] * (N * K - 1)), "wrong_length"),
                        (Float64MultiArray(data=[float("nan")] * (N * K)), "not_finite"),
                        (Float64MultiArray(data=[-0.5] * (N * K)), "out_of_range"),
                        (m.pack_query(np.zeros((K, N))), "bad_layout")):
        with pytest.raises(m.MessageError) as info:
            m.unpack_query(bad, N, K)
        assert info.value.reason == reason


def test_active_exploration_on_the_highway(nodes, probe, tmp_path):
    """Learner (``domain_mode: highway``) and estimator on the highway; the probe is the teacher
    (learn mode, then a critique for every decision: "bad" for a lane change, else "good")."""
    from irldc_core.domains.highway import HighwayWorld
    n, k = HighwayWorld().n_states, 5
    ns = "/ah"
    diag = probe.listen_topic(topics.DIAGNOSTICS, ns)
    stream = []
    for kind, topic in (("query", topics.QUERY), ("decision", topics.DECISION)):
        probe._subs.append(probe.node.create_subscription(
            topic.type, f"{ns}/{topic.name}", lambda msg, kind=kind: stream.append((kind, msg)), topic.qos))
    mode = probe.publisher(topics.MODE, ns)
    critique = probe.publisher(topics.CRITIQUE, ns)
    nodes.start("reward_estimator", {"domain_file": "highway", "log_dir": tmp_path / "logs", "resume": False,
                                     "batch": 3, "seed": 1}, namespace=ns)
    nodes.start("learner", {"domain_file": "highway", "domain_mode": "highway", "exploration": "active",
                            "critique_window": 10.0, "step_period": 0.0, "seed": 2}, namespace=ns)
    probe.wait_matched(mode, 2)
    probe.wait_matched(critique)
    probe.wait_for(lambda: probe.diag(diag, f"{ns}/reward_estimator") and probe.diag(diag, f"{ns}/learner"), 30,
                   "both nodes' diagnostics")
    mode.publish(m.pack_mode("learn"))
    answered = 0
    while answered < 9:
        decisions = probe.wait_for(lambda: [msg for kind, msg in list(stream) if kind == "decision"][answered:], 60,
                                   f"decision {answered}")
        d = m.unpack_decision(decisions[0], n, k)
        critique.publish(m.pack_critique(m.Critique(d.step, m.BAD if d.action in (0, 1) else m.GOOD)))
        answered += 1
    est = probe.wait_for(lambda: int((probe.diag(diag, f"{ns}/reward_estimator") or {}).get("critiques", 0)) >= 9
                         and probe.diag(diag, f"{ns}/reward_estimator"), 60, "the estimator counting 9 critiques")
    # A table at every fit and after every critique between fits: one per critique after the first batch.
    assert int(est["updates"]) >= 3 and int(est.get("query tables published", 0)) >= 9 - 3, est
    tables, followed, decided = [], 0, 0
    for kind, msg in list(stream):
        if kind == "query":
            tables.append(m.unpack_query(msg, n, k))
        elif tables:
            d = m.unpack_decision(msg, n, k)
            decided += 1
            followed += any(d.action in np.flatnonzero(t[d.state] >= t[d.state].max() - 1e-12) for t in tables[-2:])
    assert decided >= 9 - 3 - 1 and followed >= 0.9 * decided, (followed, decided)


def test_in_budget_mode_the_learner_asks_only_where_a_critique_is_worth_the_threshold(nodes, probe):
    """``ask_threshold`` > 0: before each decision the learner says on irldc/critique_request whether it
    asks — exactly where the rule (irldc_core.active.worth_asking) on the estimator's information I_w,
    sent beside U on irldc/query, says so (here drawn apart from U: nothing is recovered from U); a
    requested step waits for its critique (the probe answers "good"), the others are recorded at once
    with none, far inside the 30 s window."""
    import time
    rng = np.random.default_rng(3)
    U, info = rng.uniform(0.0, 1.0, (N, K)), rng.uniform(0.0, 1.0, (N, K))
    threshold = float(np.median(info[np.arange(N), U.argmax(axis=1)]))    # about half the states ask
    ns = "/ab"
    diag = probe.listen_topic(topics.DIAGNOSTICS, ns)
    stream = []             # (time, kind, message) as the probe received them
    for kind, topic in (("request", topics.CRITIQUE_REQUEST), ("decision", topics.DECISION),
                        ("experience", topics.EXPERIENCE)):
        probe._subs.append(probe.node.create_subscription(
            topic.type, f"{ns}/{topic.name}", lambda msg, kind=kind: stream.append((time.monotonic(), kind, msg)),
            topic.qos))
    learner = nodes.start("learner", {"mode": "learn", "exploration": "active", "ask_threshold": threshold,
                                      "critique_window": 30.0, "step_period": 0.0, "seed": 5}, namespace=ns)
    policy, query = probe.publisher(topics.POLICY, ns), probe.publisher(topics.QUERY, ns)
    critique = probe.publisher(topics.CRITIQUE, ns)
    for pub in (policy, query, critique):
        probe.wait_matched(pub)
    probe.wait_for(lambda: probe.diag(diag, f"{ns}/learner"), 30, "learner diagnostics")
    policy.publish(m.pack_policy(np.full((N, K), 1.0 / K), fitted_through=-1))
    query.publish(m.pack_query(U, info, fitted_through=-1))

    def of(kind):
        return [(t, msg) for t, k, msg in list(stream) if k == kind]

    answered = set()
    deadline = time.monotonic() + 120
    while len(of("experience")) < 24 and time.monotonic() < deadline:
        for _, msg in of("request"):
            r = m.unpack_critique_request(msg)
            if r.requested and r.step not in answered:
                critique.publish(m.pack_critique(m.Critique(r.step, m.GOOD)))
                answered.add(r.step)
        time.sleep(0.02)
    requests = {m.unpack_critique_request(msg).step: (t, m.unpack_critique_request(msg).requested)
                for t, msg in of("request")}
    decisions = [m.unpack_decision(msg, N, K) for _, msg in of("decision")]
    records = {e.step: (t, e) for t, e in ((t, m.unpack_experience(msg, N, K)) for t, msg in of("experience"))}
    assert len(records) >= 24, f"{len(records)} records in 120 s"
    asked = [d for d in decisions if d.step in records and requests[d.step][1]]
    acted_on = [d for d in decisions if d.step in records and not requests[d.step][1]]
    assert len(asked) >= 3 and len(acted_on) >= 3, (len(asked), len(acted_on))
    for d in decisions:
        if d.step in records:
            assert requests[d.step][1] == bool(info[d.state, d.action] >= threshold), (d, info[d.state, d.action])
    assert all(records[d.step][1].critique == m.GOOD for d in asked)
    assert all(records[d.step][1].critique == m.NO_CRITIQUE for d in acted_on)
    assert all(records[d.step][0] - requests[d.step][0] < 10.0 for d in acted_on)       # no 30 s window
    values = probe.wait_for(lambda: (v := probe.diag(diag, f"{ns}/learner")) and int(v["decisions"]) >= 24 and v,
                            30, "the learner's diagnostics")
    assert 0 < int(values["critiques requested"]) < int(values["decisions"]), values
    assert learner.poll() is None


def test_critique_requests_travel_as_step_and_flag_and_bad_ones_are_refused():
    from std_msgs.msg import Int32MultiArray
    msg = m.pack_critique_request(m.CritiqueRequest(7, False))
    assert list(msg.data) == [7, 0] and msg.layout.dim[0].label == "step,requested"
    assert m.unpack_critique_request(msg) == m.CritiqueRequest(7, False)
    assert m.unpack_critique_request(Int32MultiArray(data=[8, 1])) == m.CritiqueRequest(8, True)
    for data, reason in (([7, 2], "bad_value"), ([-1, 1], "bad_step"), ([7], "wrong_length"),
                         ([7, 1, 23], "oversized")):
        with pytest.raises(m.MessageError) as info:
            m.unpack_critique_request(Int32MultiArray(data=data))
        assert info.value.reason == reason
    # what a teacher keeps: the latest requests by step, the oldest forgotten
    kept = {}
    for step in range(m.REQUESTS_KEPT + 5):
        m.remember_request(kept, m.pack_critique_request(m.CritiqueRequest(step, step % 2 == 0)))
    assert len(kept) == m.REQUESTS_KEPT and min(kept) == 5 and kept[6] is True and kept[7] is False
    assert kept.get(2) is None          # forgotten, as a step no request named: it asks
    # a learner restarted from step 0: the old numbering is forgotten, the new request kept
    m.remember_request(kept, m.pack_critique_request(m.CritiqueRequest(3, False)))
    assert kept == {3: False}
    # whether a decision takes a critique: every one without budget mode; in budget mode as its
    # request said, and not yet known before its request arrives (two topics: it may come second)
    assert m.decision_asks({}, 3) is True
    assert (m.decision_asks(kept, 3), m.decision_asks(kept, 4)) == (False, None)
    m.remember_request(kept, m.pack_critique_request(m.CritiqueRequest(4, True)))
    assert m.decision_asks(kept, 4) is True
    # decisions that start over forget the old numbering's requests, not a new one that came first
    assert not m.new_numbering(kept, 5, 4) and kept == {3: False, 4: True}
    kept[9] = True
    assert m.new_numbering(kept, 4, 9) and kept == {3: False, 4: True}
    assert m.new_numbering(kept, 0, 4) and kept == {} and m.decision_asks(kept, 0) is True


def test_the_whole_loop_in_budget_mode_critiques_only_the_requested_decisions(nodes, probe, tmp_path):
    """Estimator, learner (``ask_threshold`` 0.3 bit) and simulated teacher, after 60 optimal
    demonstration steps: the learner asks at some decisions and acts on at others, and the teacher
    answers only those that ask, so none of its critiques is refused."""
    ns = "/aw"
    diag = probe.listen_topic(topics.DIAGNOSTICS, ns)
    nodes.start("reward_estimator", {"log_dir": tmp_path / "logs", "resume": False, "batch": 5, "seed": 2},
                namespace=ns)
    nodes.start("learner", {"exploration": "active", "ask_threshold": 0.3, "critique_window": 5.0,
                            "step_period": 0.0, "seed": 4}, namespace=ns)
    nodes.start("simulated_teacher", {"demo_steps": 60, "demo_optimality": 1.0, "critique_budget": 50,
                                      "satisfied_score": 2.0, "seed": 6, "start_delay": 3.0}, namespace=ns)

    def asked_and_not():
        v = probe.diag(diag, f"{ns}/learner") or {}
        requested = int(v.get("critiques requested", 0))
        return requested >= 3 and int(v.get("decisions", 0)) - requested >= 3 and v

    v = probe.wait_for(asked_and_not, 240, "3 decisions asking and 3 not")
    critiqued = int(v.get("critiques good", 0)) + int(v.get("critiques bad", 0))
    assert 0 < critiqued <= int(v["critiques requested"]), v
    assert not any(key.startswith("rejected irldc/critique") for key in v), v
