"""The learner's records reach the estimator, not merely some reader (real DDS, separate processes).

A CI run under load lost a whole session's demonstrations: the simulated teacher reads irldc/experience
too, was matched a second before the estimator, and the learner sent the 100 demonstration records to it
alone (a volatile topic keeps nothing for a late reader). Now the learner keeps its records, and refuses
demonstrations, until the estimator — the node publishing irldc/policy — reads irldc/experience; and an
estimator that does receive a record after a gap in the numbering says so and counts it.
"""

import json
import time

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


def test_an_estimator_started_late_gets_the_records_sent_before_it_read(nodes, probe, tmp_path):
    # wait_for_estimator: false is the learner sending to any reader (no estimator in the graph); the
    # estimator that comes later says where its session ends and the learner sends the rest again
    diag, experience, action = start_learner(nodes, probe, {"mode": "demonstrate", "seed": 1,
                                                            "wait_for_estimator": False})
    action.publish(m.pack_action(RIGHT))
    probe.wait_for(lambda: experience_steps(probe, experience) == [0], 60, "the record sent to the probe alone")

    nodes.start("reward_estimator", {"log_dir": tmp_path / "logs", "resume": False, "batch": 1000,
                                     "gap_wait": 10.0})       # the learner's reader matched under load too

    def sent_and_counted():
        action.publish(m.pack_action(RIGHT))
        values = probe.diag(diag, "/reward_estimator") or {}
        return int(values.get("records", 0)) >= 2 and values

    est = probe.wait_for(sent_and_counted, 60, "the estimator holding the first record and a later one")
    assert "records missed" not in est
    probe.wait_for(lambda: int((probe.diag(diag, "/learner") or {}).get("records sent again", 0)) >= 1, 30,
                   "the learner's count of records sent again")


def test_an_estimator_asks_for_missing_records_and_counts_those_that_never_come(nodes, probe, tmp_path):
    session = probe.listen_topic(topics.SESSION)
    diag = probe.listen_topic(topics.DIAGNOSTICS)
    proc = nodes.start("reward_estimator", {"log_dir": tmp_path / "logs", "resume": False, "batch": 1000,
                                            "gap_wait": 1.0})
    pub = probe.publisher(topics.EXPERIENCE)
    probe.wait_matched(pub, timeout=60)
    probe.wait_for(lambda: probe.messages(session), 60, "the session")
    record = m.Experience(0, 0, RIGHT, 1, m.NO_CRITIQUE, m.DEMONSTRATION)
    pub.publish(m.pack_experience(record))
    probe.wait_for(lambda: (probe.diag(diag, "/reward_estimator") or {}).get("records") == "1", 60, "step 0")
    pub.publish(m.pack_experience(record._replace(step=5)))          # steps 1..4 never sent
    asked = probe.wait_for(lambda: [json.loads(x.data)["next_step"] for x in probe.messages(session)][1:], 30,
                           "the missing records asked for")
    assert asked[0] == 1
    est = probe.wait_for(lambda: (v := probe.diag(diag, "/reward_estimator") or {}).get("records") == "2" and v,
                         60, "step 5 taken after gap_wait")
    assert est["records missed"] == "4" and est.get("records held") == "0"
    assert "never received" in nodes.log(proc) and "asking for the 4 missing record(s) again" in nodes.log(proc)


def test_an_estimator_restarted_mid_session_gets_every_record_it_was_sent_while_down(nodes, probe, tmp_path):
    """SIGKILL while the learner acts (its reader stays on the graph until the DDS lease runs out, and
    records keep coming while the new estimator loads), then a clean stop while the learner is paused:
    the session's log ends with every step the learner sent, once each, in order."""
    import os
    import signal
    import time

    from irldc_core import experience_log as xlog

    logs = tmp_path / "logs"
    diag, experience, action = start_learner(nodes, probe, {"mode": "demonstrate", "seed": 1,
                                                            "critique_window": 0.05})
    mode = probe.publisher(topics.MODE)
    probe.wait_matched(mode, timeout=60)

    def learner():
        return probe.diag(diag, "/learner") or {}

    def estimator():
        return probe.diag(diag, "/reward_estimator") or {}

    def sent():
        return sorted(set(experience_steps(probe, experience)))

    def readers():
        return {bytes(i.endpoint_gid) for i in probe.node.get_subscriptions_info_by_topic("/" + topics.EXPERIENCE.name)
                if i.node_name == "reward_estimator"}

    def start_estimator(tag):
        old = readers()
        proc = nodes.start("reward_estimator", {"log_dir": logs, "resume": True, "batch": 1000}, tag=tag)
        probe.wait_for(lambda: readers() - old, 60, f"{tag}'s reader of irldc/experience")
        return proc

    def holds_all():
        steps = sent()
        return steps and estimator().get("next step") == str(steps[-1] + 1) and steps

    def switch(to):
        mode.publish(m.pack_mode(to))
        probe.wait_for(lambda: learner().get("mode") == to, 30, f"the learner in {to}")

    first = start_estimator("est-0")
    last = [0.0]

    def three_demonstrations():
        if time.monotonic() - last[0] > 0.3:      # the learner refuses one while one runs
            action.publish(m.pack_action(RIGHT))
            last[0] = time.monotonic()
        return len(sent()) >= 3
    probe.wait_for(three_demonstrations, 60, "three demonstrations")

    def three_demonstrations_more(since):
        return lambda: three_demonstrations() and len(sent()) >= since + 3
    switch(m.LEARN)
    probe.wait_for(lambda: len(sent()) >= 10, 60, "the learner acting on est-0's policy")

    os.kill(first.pid, signal.SIGKILL)
    assert first.wait(timeout=30) == -signal.SIGKILL
    killed_at = len(sent())
    probe.wait_for(lambda: len(sent()) >= killed_at + 5, 30, "records sent while no estimator reads")
    second = start_estimator("est-1")                # the learner keeps acting while it loads
    probe.wait_for(lambda: int(estimator().get("records", 0)) > killed_at, 60, "est-1 taking live records")
    switch(m.PAUSE)
    probe.wait_for(holds_all, 60, "est-1 holding every step, those sent while it was down too")
    assert int(learner().get("records sent again", 0)) >= 5

    second.send_signal(signal.SIGINT)
    assert second.wait(timeout=30) == 0
    probe.wait_for(lambda: not readers(), 60, "est-1 gone from the graph")
    # The mode change and what follows reach no estimator: demonstrations (in learn mode the learner would wait
    # for the estimator's fit of the change, and say so: test/core/test_acting.py).
    switch(m.DEMONSTRATE)
    stopped_at = len(sent())
    probe.wait_for(three_demonstrations_more(stopped_at), 30, "records sent while no estimator runs")
    switch(m.PAUSE)                                   # and then nothing: only est-2's ask at its start helps
    third = start_estimator("est-2")
    probe.wait_for(lambda: holds_all() and estimator().get("learner mode") == m.PAUSE, 60,
                   "est-2 holding every step and the last mode change, asked for when it resumed")

    loaded = xlog.load(xlog.latest_session(logs))
    steps = [e.step for e in loaded.experience] + [step for step, _ in loaded.modes]
    assert sorted(steps) == list(range(len(steps))) == sent()      # each step once, none missing
    assert [ev[1].step if ev[0] == "experience" else ev[1] for ev in loaded.events] == sorted(steps)   # in order
    assert "never received" not in nodes.log(second) + nodes.log(third)


def test_a_learner_started_again_continues_after_the_session_instead_of_having_its_records_refused(
        nodes, probe, tmp_path):
    """The estimator keeps its latched irldc/session current (``refresh``), so a learner killed and started
    again mid-session numbers on from the session's next step: every demonstration after it is kept."""
    session = probe.listen_topic(topics.SESSION)
    est = nodes.start("reward_estimator", {"log_dir": tmp_path / "logs", "resume": False, "batch": 1000})
    diag, experience, action = start_learner(nodes, probe, {"mode": "demonstrate", "seed": 1})

    def steps():
        return [m.unpack_experience(x, 100, 5).step for x in probe.messages(experience)]

    def demonstrate(n):
        """``n`` demonstrations, one at a time: each pressed again until its record is out (a key lost before
        the match), never a flood of presses whose records are still in flight at the kill."""
        for _ in range(n):
            before, pressed = len(steps()), [0.0]

            def out():
                if time.monotonic() - pressed[0] > 5.0:
                    action.publish(m.pack_action(RIGHT))
                    pressed[0] = time.monotonic()
                return len(steps()) > before
            probe.wait_for(out, 60, "a demonstration's record")

    def latched_next_step():
        latest = probe.messages(session)[-1:]
        return json.loads(latest[0].data)["next_step"] if latest else -1

    demonstrate(3)
    first = [proc for proc, _ in nodes.procs if proc is not est][0]
    first.kill()
    first.wait()
    sent = steps()
    probe.wait_for(lambda: latched_next_step() > max(sent), 30, "the latched irldc/session past every record sent")
    nodes.start("learner", {"mode": "demonstrate", "seed": 2})
    demonstrate(3)
    later = steps()[len(sent):]
    assert len(later) >= 3 and min(later) > max(sent), (sent, later)      # numbered on, past the first learner's

    probe.wait_for(lambda: int((probe.diag(diag, "/reward_estimator") or {}).get("records", 0)) >= len(steps()),
                   30, "every record the learners sent at the estimator")
    assert int(probe.diag(diag, "/reward_estimator").get("rejected total", 0)) == 0, probe.diag(diag, "/reward_estimator")
    assert est.poll() is None


def test_a_learner_whose_step_numbers_run_out_refuses_more_and_keeps_running(nodes, probe):
    """Steps are int32 (ARCHITECTURE.md): past the last one nothing is numbered; never an overflow and exit."""
    diag, experience, action = start_learner(nodes, probe, {"mode": "demonstrate", "seed": 1,
                                                            "first_step": 2**31 - 2, "wait_for_estimator": False})
    learner = nodes.procs[-1][0]

    def refused():
        action.publish(m.pack_action(RIGHT))
        return (probe.diag(diag, "/learner") or {}).get("rejected irldc/teacher_action no_steps")
    probe.wait_for(refused, 60, "a demonstration refused once the steps ran out")
    assert experience_steps(probe, experience) == [2**31 - 2, 2**31 - 1]
    assert learner.poll() is None
