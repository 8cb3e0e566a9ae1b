"""A record forged on ``irldc/experience`` by another process never displaces the learner's own (issue 29).

DDS has no authentication; the estimator reads the stream from the publisher it took first
(:mod:`irldc_ros.publisher_tie`, by DDS publication sequence numbers and the graph) and refuses, with a
warning and a diagnostics count, what another publisher sends while that one is on the graph.
"""

import pytest

from graph_helpers import start_learner
from irldc_core import experience_log as xlog
from irldc_ros import messages as m
from irldc_ros.publisher_tie import PublisherTie
from irldc_ros_base import topics

RIGHT = 3
LEARNER, FORGER, AGAIN = ((1,), "/learner"), ((2,), "/forger"), ((3,), "/learner")


def test_the_stream_is_taken_from_its_first_publisher_and_another_is_refused_while_it_is_there():
    tie = PublisherTie()
    both = [LEARNER, FORGER]
    assert tie.take(7, lambda: [LEARNER])             # the first message ties the stream (its numbering: 7, 8, …)
    assert tie.take(8, lambda: both)
    assert not tie.take(1, lambda: both)              # another writer's numbering
    assert not tie.take(9 + 5, lambda: both)
    assert tie.take(9, lambda: both)                  # the learner goes on
    assert tie.retied == 0 and tie.name == "/learner"


def test_the_stream_moves_to_a_new_publisher_once_its_own_has_left_or_started_again():
    tie = PublisherTie()
    assert tie.take(1, lambda: [LEARNER])
    assert not tie.take(1, lambda: [LEARNER, FORGER])
    assert tie.take(1, lambda: [FORGER])              # the learner left the graph: the next one is taken
    assert tie.retied == 1
    tie = PublisherTie()
    assert tie.take(40, lambda: [LEARNER])
    assert tie.take(1, lambda: [LEARNER, AGAIN])      # killed, still on the graph (its lease): a new /learner
    assert tie.take(2, lambda: [LEARNER, AGAIN]) and not tie.take(41, lambda: [LEARNER, AGAIN])


def test_without_sequence_numbers_every_message_is_taken():
    tie = PublisherTie()
    assert tie.take(None, lambda: [LEARNER, FORGER]) and tie.take(None, lambda: [])


@pytest.mark.ros
def test_a_record_forged_at_the_learners_next_step_is_refused_and_the_learners_own_is_logged(nodes, probe,
                                                                                              tmp_path):
    nodes.start("reward_estimator", {"log_dir": tmp_path / "logs", "resume": False, "batch": 1000})
    diag, experience, action = start_learner(nodes, probe, {"mode": "demonstrate", "seed": 1})
    forger = probe.publisher(topics.EXPERIENCE)
    probe.wait_matched(forger, count=2)                # the estimator (and the probe's own reader)

    def estimator(key, default="0"):
        return (probe.diag(diag, "/reward_estimator") or {}).get(key, default)

    def records_reach(n):
        def sent():
            if int(estimator("records")) < n:
                action.publish(m.pack_action(RIGHT))
            return int(estimator("records")) >= n
        probe.wait_for(sent, 60, f"{n} records at the estimator")

    records_reach(3)
    step = int(estimator("next step"))
    forged = m.Experience(step, 99, 4, 98, m.NO_CRITIQUE, m.DEMONSTRATION)
    forger.publish(m.pack_experience(forged))
    probe.wait_for(lambda: estimator("rejected irldc/experience other_publisher") == "1", 30, "the forgery refused")
    records_reach(int(estimator("records")) + 2)
    assert int(estimator("rejected total")) == 1
    loaded = xlog.load(next((tmp_path / "logs").glob("session-*.jsonl")), n_states=100, n_actions=5)
    logged = {e.step: e for e in loaded.experience}
    heard = [m.unpack_experience(msg, 100, 5, mode_changes=True) for msg in probe.messages(experience)]
    own = [e for e in heard if not isinstance(e, m.ModeChange) and e.step == step and e != forged]
    assert own and logged[step] == own[0] != forged
    assert "rejected (other_publisher): irldc/experience: a message from a publisher other than the one this " \
        "session's records come from" in nodes.log(nodes.procs[0][0])
