"""teleop_key through a real pseudo-terminal: keys become the right messages, the terminal is restored."""

import os
import subprocess
import termios
import time

import pytest
from std_msgs.msg import Int32MultiArray

from graph_helpers import exe, ros_args
from pty_terminal import Terminal
from irldc_ros import messages as m
from irldc_ros_base import topics

pytestmark = pytest.mark.ros


def test_keys_become_messages_and_the_terminal_is_restored(probe, tmp_path):
    term = Terminal()
    before = termios.tcgetattr(term.slave)
    mode = probe.listen_topic(topics.MODE)
    action = probe.listen_topic(topics.TEACHER_ACTION)
    critique = probe.listen_topic(topics.CRITIQUE)
    cmd_vel = probe.listen_topic(topics.CMD_VEL)
    decisions = probe.publisher(topics.DECISION)
    proc = subprocess.Popen([exe("teleop_key")] + ros_args(), stdin=term.slave, stdout=term.slave,
                            stderr=term.slave, close_fds=True)
    try:
        term.wait_for_text("critique the robot's last decision")      # the key table
        assert "i" in term.output and "demonstrate" in term.output
        probe.wait_matched(decisions)
        probe.wait_heard_from("/teleop_key")     # the teleop's publishers match the probe's subscriptions

        term.press("g")                  # paused (no mode yet): a critique is not sent, and it says why
        term.wait_for_text("not sent: pause mode: paused; press 2 (learn) to critique")
        term.press("1")
        probe.wait_for(lambda: [x.data for x in probe.messages(mode)] == ["demonstrate"], 30, "mode demonstrate")
        term.wait_for_text("mode: demonstrate")
        term.press("i,jlk")
        probe.wait_for(lambda: len(probe.messages(action)) == 5, 30, "five demonstrations")
        assert [x.data for x in probe.messages(action)] == [0, 1, 2, 3, 4]    # up, down, left, right, stay
        term.press("g")
        term.wait_for_text("not sent: demonstrate mode: the robot is not deciding; press 2 (learn)")

        term.press("2")
        probe.wait_for(lambda: probe.messages(mode)[-1].data == "learn", 30, "mode learn")
        term.wait_for_text("mode: learn")
        term.press("i")                  # a move in learn mode: not sent, in words
        term.wait_for_text("not sent: learn mode: the robot is deciding; press 1 (demonstrate)")
        term.press("g")
        term.wait_for_text("not sent: no decision to critique yet")
        decisions.publish(m.pack_decision(m.Decision(7, 23, 3)))   # state 23 = row 2, col 3
        term.wait_for_text("step 7: cell (2, 3) on ground: right")    # row 2 of the map: ".xx.g.xx.p"
        term.press("g")
        term.press("b")                  # a second answer for step 7: not sent
        term.wait_for_text("not sent: step 7 already has your answer")
        probe.wait_for(lambda: len(probe.messages(critique)) == 1, 30, "one critique")
        assert [m.unpack_critique(x) for x in probe.messages(critique)] == [m.Critique(7, m.GOOD)]
        assert len(probe.messages(action)) == 5, "a move key in learn mode was sent"

        # a key pressed just after the next decision appeared answers the one the person read
        decisions.publish(m.pack_decision(m.Decision(8, 23, 1)))
        term.wait_for_text("step 8: cell (2, 3) on ground: down")
        time.sleep(0.6)
        decisions.publish(m.pack_decision(m.Decision(9, 23, 2)))
        term.wait_for_text("step 9: cell (2, 3) on ground: left")
        term.press("b")                  # well within a reaction time of step 9's words
        probe.wait_for(lambda: len(probe.messages(critique)) == 2, 30, "the critique meant for step 8")
        assert m.unpack_critique(probe.messages(critique)[-1]) == m.Critique(8, m.BAD)

        # the learner's verdicts, an episode's end and a slip are said in words
        events = probe.publisher(topics.LEARNER_EVENTS)
        probe.wait_matched(events)
        events.publish(m.pack_learner_event("verdict", input="critique", step=8, value=-1, reason="late",
                                            words="too late for step 8: its window had closed"))
        term.wait_for_text("refused: too late for step 8")
        events.publish(m.pack_learner_event("episode", step=9, why="goal", steps=12))
        term.wait_for_text("episode over (reached the goal): the robot starts again")
        events.publish(m.pack_learner_event("window", step=9, window=3.0, grace=1.0))
        term.wait_for_text("step 9: time is up, no answer recorded", timeout=10)

        # budget mode: a decision says whether it asks (its request first, or after its words)
        requests = probe.publisher(topics.CRITIQUE_REQUEST)
        probe.wait_matched(requests)
        requests.publish(m.pack_critique_request(m.CritiqueRequest(10, True)))
        decisions.publish(m.pack_decision(m.Decision(10, 23, 3)))
        term.wait_for_text("asking: g good / b bad")     # with the words, or just after them
        assert "step 10: cell (2, 3) on ground: right" in term.plain
        decisions.publish(m.pack_decision(m.Decision(11, 23, 4)))
        term.wait_for_text("step 11: cell (2, 3) on ground")
        requests.publish(m.pack_critique_request(m.CritiqueRequest(11, False)))
        term.wait_for_text("step 11: not asking, acting on")

        # a malformed decision is refused and counted; the teleop keeps going
        diag = probe.listen_topic(topics.DIAGNOSTICS)
        decisions.publish(Int32MultiArray(data=[12, 23]))
        decisions.publish(m.pack_decision(m.Decision(12, 100, 0)))        # state out of range
        probe.wait_for(lambda: (probe.diag(diag, "/teleop_key") or {}).get("rejected total") == "2", 30,
                       "two rejections in the teleop's diagnostics")
        assert "step 12" not in term.read(0.2) and "step 12" not in term.plain

        # an answer ends its countdown at once: no "s left to answer" for a step already answered
        requests.publish(m.pack_critique_request(m.CritiqueRequest(13, True)))
        decisions.publish(m.pack_decision(m.Decision(13, 23, 3)))
        term.wait_for_text("step 13: cell (2, 3) on ground: right")
        events.publish(m.pack_learner_event("window", step=13, window=8.0, grace=1.0))
        term.wait_for_text("step 13: 8 s left to answer", timeout=10)
        time.sleep(0.6)                  # past a reaction time: the key answers step 13, not the one before
        term.press("g")
        term.wait_for_text("critique: step 13 good")
        term.read(0.8)
        after = term.plain.rsplit("critique: step 13 good", 1)[1]
        assert "s left to answer" not in after, after

        term.press("s")
        probe.wait_for(lambda: probe.messages(mode)[-1].data == "satisfied", 30, "mode satisfied")
        term.press("q")
        code = proc.wait(timeout=30)
        assert code == 0, term.read(0.5)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    # on exit: the robot is paused and stopped, and the terminal is as it was
    probe.wait_for(lambda: probe.messages(mode)[-1].data == "pause", 30, "mode pause on exit")
    probe.wait_for(lambda: probe.messages(cmd_vel), 30, "a zero cmd_vel on exit")
    twist = probe.messages(cmd_vel)[-1]
    assert (twist.linear.x, twist.linear.y, twist.angular.z) == (0.0, 0.0, 0.0)
    assert termios.tcgetattr(term.slave) == before
    os.close(term.master)
    os.close(term.slave)


def test_sigterm_also_restores_the_terminal_and_pauses(probe):
    term = Terminal()
    before = termios.tcgetattr(term.slave)
    mode = probe.listen_topic(topics.MODE)
    proc = subprocess.Popen([exe("teleop_key")] + ros_args(), stdin=term.slave, stdout=term.slave,
                            stderr=term.slave, close_fds=True)
    try:
        term.wait_for_text("quit")
        assert termios.tcgetattr(term.slave) != before        # raw (cbreak) while it runs
        probe.wait_heard_from("/teleop_key")     # its mode publisher matches the probe: the pause arrives
        term.press("1")                          # nobody reads irldc/teacher_action: a move is not sent, in words
        term.wait_for_text("mode: demonstrate")
        term.press("i")
        term.wait_for_text("not sent: no learner is listening: nothing was sent")
        assert "[WARN]" not in term.plain and "[INFO]" not in term.plain     # no raw ROS log lines here
        proc.terminate()
        assert proc.wait(timeout=30) == 0
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    probe.wait_for(lambda: probe.messages(mode) and probe.messages(mode)[-1].data == "pause", 30, "mode pause")
    assert termios.tcgetattr(term.slave) == before
    os.close(term.master)
    os.close(term.slave)


def test_without_a_terminal_it_says_so_and_exits(ros_domain):
    result = subprocess.run([exe("teleop_key")] + ros_args(), stdin=subprocess.DEVNULL, capture_output=True,
                            text=True, timeout=60)
    assert result.returncode == 2 and "needs an interactive terminal" in result.stderr
