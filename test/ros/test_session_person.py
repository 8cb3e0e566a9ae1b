"""``irldc-session`` for a person (issue 28): the simulated person's answers, the session's bag, who taught,
a person ending the session by quitting, and the checks made before anything starts."""

import json
import signal
import socket
import subprocess
import sys
import time

import numpy as np
import pytest

from graph_helpers import exe

pytestmark = [pytest.mark.ros]


def session(out, *args, timeout=60, **kwargs):
    return subprocess.run([exe("irldc-session"), "--out", str(out), "--no-progress", *args],
                          capture_output=True, text=True, timeout=timeout, **kwargs)


def bag_messages(bag, topic):
    """``(t_ns, data)`` of every message on ``topic`` in the bag."""
    from irldc_ros.bagio import deserialize, open_bag
    contents = open_bag(bag)
    return [(msg.t_ns, list(deserialize(contents.path, msg).data)) for msg in contents.messages if msg.topic == topic]


def start_keyboard_session(term, out, *args):
    """``irldc-session --teacher keyboard`` started in the pseudo-terminal ``term`` (a person's pace, shortened)."""
    return subprocess.Popen([exe("irldc-session"), "--teacher", "keyboard", "--critique-window", "1",
                             "--step-period", "0.2", "--out", str(out), *args],
                            stdin=term.slave, stdout=term.slave, stderr=term.slave, close_fds=True)


def demonstrate_one_move(term):
    """Once teleop_key shows its key table: demonstrate mode, then ``l`` (right) until it is sent and the robot
    has moved (its record is made)."""
    term.wait_for_text("critique the robot's last decision", 60)           # teleop_key's key table
    term.press("1")
    term.wait_for_text("mode: demonstrate", 30)
    for _ in range(10):              # as a person would: press again until the move is sent
        term.press("l")
        try:
            term.wait_for_text("demonstrate: right", 3)
            break
        except AssertionError:       # "not sent: no learner is listening" while the learner starts
            pass
    deadline = time.monotonic() + 30
    while term.plain.rfind("robot at cell") < term.plain.rfind("demonstrate: right") and time.monotonic() < deadline:
        term.read(0.1)


@pytest.mark.slow
@pytest.mark.timeout(200)
def test_a_slow_slipping_person_is_recorded_and_the_bag_replays_to_the_live_theta(ros_domain, tmp_path, capsys):
    from irldc_ros import replay

    out = tmp_path / "run #3"           # a folder name that a "-p name:=value" would cut at the '#'
    result = session(out, "--budget", "15", "--demo-steps", "10", "--reaction-time", "0.1", "--slip", "0.3",
                     timeout=150)
    assert result.returncode == 0, result.stdout[-3000:] + result.stderr[-3000:]
    run = json.loads((out / "run.json").read_text())
    assert (run["teacher"], run["reaction_time"], run["slip"], run["demonstrations"]) == ("simulated", 0.1, 0.3, 10)
    assert run["bag"] == str(out / "bag") and run["bag_experience_messages"] > run["final"]["records"]  # + modes
    assert f"the session's bag is {out / 'bag'}" in result.stdout

    assert replay.main([str(out / "bag"), "--json", str(tmp_path / "replay.json"), "--no-progress"]) == 0
    replayed = json.loads((tmp_path / "replay.json").read_text())
    assert replayed["missing_steps"] == 0 and replayed["records"] == run["final"]["records"]
    assert replayed["theta"] == run["final"]["theta"]                     # bit for bit

    decided = {data[0]: t for t, data in bag_messages(out / "bag", "/irldc/decision")}
    critiques = bag_messages(out / "bag", "/irldc/critique")
    assert len(critiques) == 15 and all(data[0] in decided for _, data in critiques)     # each names its step
    delays = [(t - decided[data[0]]) * 1e-9 for t, data in critiques]
    assert np.median(delays) >= 0.05, delays                  # answered as a person, not at once (median 0.1 s)
    capsys.readouterr()


@pytest.mark.slow
@pytest.mark.timeout(200)
def test_q_in_teleop_key_ends_the_session_with_the_table_and_what_the_person_demonstrated(ros_domain, tmp_path,
                                                                                       capsys):
    from pty_terminal import Terminal

    from irldc_ros import replay
    term = Terminal()
    out = tmp_path / "session"
    proc = start_keyboard_session(term, out)
    try:
        demonstrate_one_move(term)
        term.press("g")                      # a critique in demonstrate mode: said in words, nothing sent
        term.wait_for_text("not sent: demonstrate mode")
        term.press("q")
        assert proc.wait(timeout=90) == 0, term.read(0.5)
    finally:
        if proc.poll() is None:
            proc.send_signal(signal.SIGINT)
            proc.wait(timeout=30)
        term.read(0.5)
        term.close()
    assert "teleop_key has exited: the person ended the session" in term.plain
    assert "taught by a person (teleop_key), the teacher's ε estimated" in term.plain   # no simulated teacher's ε
    assert "[WARN]" not in term.plain and "[INFO]" not in term.plain       # no ROS log lines in the person's terminal
    assert "final normalised score" in term.plain and f"wrote {out / 'run.json'}" in term.plain
    run = json.loads((out / "run.json").read_text())
    assert run["teacher"] == "keyboard" and run["demonstrations"] >= 1
    assert (run["point"], run["demo_steps"], run["demo_optimality"], run["budget"], run["reaction_time"]) == \
        (None, None, None, None, None)
    assert replay.main([run["bag"], "--json", str(tmp_path / "replay.json"), "--no-progress"]) == 0
    assert json.loads((tmp_path / "replay.json").read_text())["theta"] == run["final"]["theta"]   # its live θ
    capsys.readouterr()


def test_a_web_port_in_use_is_refused_in_one_line_before_any_url(tmp_path, capsys):
    from irldc_ros import session
    with socket.socket() as held:
        held.bind(("127.0.0.1", 0))
        held.listen()
        port = held.getsockname()[1]
        status = session.main(["--out", str(tmp_path / "s"), "--teacher", "web", "--web-port", str(port)])
    printed = capsys.readouterr()
    assert status == 2, printed
    assert printed.err.strip().splitlines() == [
        f"irldc-session: --web-port {port}: cannot serve the page on 127.0.0.1:{port}: in use (another program "
        "serves there); choose another --web-port"]
    assert "http" not in printed.out and not (tmp_path / "s").exists()


def child(children, tmp_path, name, status, **kwargs):
    proc = children.start(name, [sys.executable, "-c", f"raise SystemExit({status})"], tmp_path / f"{name}.log",
                          **kwargs)
    proc.wait(timeout=30)


def test_a_persons_teacher_exiting_with_status_0_ends_the_session_and_is_no_failure(tmp_path):
    from irldc_ros.supervisor import Children
    children = Children(logs=tmp_path)
    child(children, tmp_path, "teleop_key", 0, terminal=True, may_end=True)
    children.check("teaching")                       # no SessionFailed
    assert children.ended == ["teleop_key"]


@pytest.mark.parametrize("name, kwargs, where", [
    ("teleop_key", {"terminal": True, "may_end": True}, "it wrote to the terminal"),
    ("teach_web", {"may_end": True}, "its log is TMP/teach_web.log"),
    ("learner", {}, "its log is TMP/learner.log"),
])
def test_a_teacher_that_crashes_and_any_node_exiting_unasked_are_failures(tmp_path, name, kwargs, where):
    from irldc_ros.supervisor import Children, SessionFailed
    children = Children(logs=tmp_path)
    child(children, tmp_path, name, 0 if name == "learner" else 1, **kwargs)
    with pytest.raises(SessionFailed) as err:
        children.check("teaching")
    first = str(err.value).splitlines()[0]
    assert first.startswith(f"{name} exited with status") and first.endswith(where.replace("TMP", str(tmp_path)))
    assert children.ended == []


def test_a_nodes_parameters_reach_it_through_a_file_whatever_the_characters(ros_domain, tmp_path):
    """rcl's own parser reads the file the session writes: a results folder 'run #3: a "b"' arrives whole."""
    from irldc_ros.supervisor import node_argv
    folder = str(tmp_path / "run #3: a 'b' \"c\" {d}")
    argv = node_argv("teach_web", [], {"results_dir": folder, "port": 8080, "token": "8080", "flag": True},
                     tmp_path / "params" / "teach_web.yaml")
    script = ("import sys, rclpy\nfrom rclpy.node import Node\nrclpy.init(args=sys.argv)\nn = Node('teach_web')\n"
              "print(repr([n.declare_parameter(k, v).value for k, v in "
              "(('results_dir', ''), ('port', 0), ('token', ''), ('flag', False))]))\n"
              "n.destroy_node()\nrclpy.shutdown()\n")
    result = subprocess.run([sys.executable, "-c", script, *argv[1:]], capture_output=True, text=True, timeout=60)
    assert result.returncode == 0, result.stderr
    assert result.stdout.strip() == repr([folder, 8080, "8080", True])
