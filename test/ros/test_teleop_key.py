"""teleop_key through a real pseudo-terminal: keys become the right messages, the terminal is restored."""

import os
import subprocess
import termios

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

        term.press("1")
        probe.wait_for(lambda: [x.data for x in probe.messages(mode)] == ["demonstrate"], 30, "mode demonstrate")
        term.press("i,jlk")
        probe.wait_for(lambda: len(probe.messages(action)) == 5, 30, "five demonstrations")
        assert [x.data for x in probe.messages(action)] == [0, 1, 2, 3, 4]    # up, down, left, right, stay

        term.press("2")
        probe.wait_for(lambda: probe.messages(mode)[-1].data == "learn", 30, "mode learn")
        decisions.publish(m.pack_decision(m.Decision(7, 23, 3)))   # state 23 = row 2, col 3
        term.wait_for_text("step 7: cell (2, 3) on ground: right")    # row 2 of the map: ".xx.g.xx.p"
        term.press("g")
        term.press("b")
        probe.wait_for(lambda: len(probe.messages(critique)) == 2, 30, "two critiques")
        got = [m.unpack_critique(x) for x in probe.messages(critique)]
        assert got == [m.Critique(7, m.GOOD), m.Critique(7, m.BAD)]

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
        decisions.publish(Int32MultiArray(data=[8, 23]))
        decisions.publish(m.pack_decision(m.Decision(9, 100, 0)))         # state out of range
        probe.wait_for(lambda: (probe.diag(diag, "/teleop_key") or {}).get("rejected total") == "2", 30,
                       "two rejections in the teleop's diagnostics")
        assert "step 8" not in term.read(0.2) and "step 9" not in term.output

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
