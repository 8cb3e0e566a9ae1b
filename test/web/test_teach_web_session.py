"""``irldc-session --teacher web``: the session prints the page's URL, the page teaches, "satisfied" ends it."""

import json
import signal
import socket
import subprocess

import pytest

from graph_helpers import exe

from web_helpers import open_page

pytestmark = [pytest.mark.ros, pytest.mark.slow]


def free_port():
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def test_a_session_taught_from_the_page_ends_when_the_person_is_satisfied(ros_domain, browser_page, tmp_path):
    port = free_port()
    out = tmp_path / "session"
    session = subprocess.Popen([exe("irldc-session"), "--teacher", "web", "--domain", "grid_10x10",
                                "--web-port", str(port), "--critique-window", "1", "--step-period", "0.2",
                                "--out", str(out)], stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    try:
        url = None
        for line in session.stdout:
            if "teach at http://" in line:
                url = line.split("teach at ")[1].split()[0]
                break
        assert url == f"http://127.0.0.1:{port}/"
        page = browser_page
        open_page(page, url)
        page.wait_for_function("teach.state !== null", timeout=30_000)
        page.keyboard.press("1")
        page.wait_for_function("teach.mode === 'demonstrate'", timeout=30_000)
        page.click("#action-3")                                                   # right
        page.keyboard.press("2")
        page.wait_for_function("teach.decision !== null", timeout=30_000)
        page.click("#mode-satisfied")
        rest = session.communicate(timeout=60)[0]
        assert session.returncode == 0, rest
    finally:
        if session.poll() is None:
            session.send_signal(signal.SIGINT)          # as Ctrl-C: the session stops its children
            try:
                session.communicate(timeout=30)
            except subprocess.TimeoutExpired:
                session.kill()
                session.communicate()
    assert "final normalised score" in rest
    run = json.loads((out / "run.json").read_text())
    assert run["final"]["records"] >= 1 and run["final"]["updates"] >= 1
    assert (out / "teach_web.log").is_file()


def test_with_the_keyboard_teacher_the_session_runs_teleop_key_in_its_own_terminal(ros_domain, tmp_path):
    from pty_terminal import Terminal
    term = Terminal()
    out = tmp_path / "session"
    session = subprocess.Popen([exe("irldc-session"), "--teacher", "keyboard", "--critique-window", "1",
                                "--step-period", "0.2", "--out", str(out)],
                               stdin=term.slave, stdout=term.slave, stderr=term.slave, close_fds=True)
    try:
        term.wait_for_text("critique the robot's last decision", 60)          # teleop_key's key table
        term.press("1")
        term.wait_for_text("mode: demonstrate", 30)
        for _ in range(10):             # as a person would: press again until the robot has moved
            term.press("l")                                                   # right
            try:
                term.wait_for_text("robot at cell", 3)                        # the learner's new state
                break
            except AssertionError:
                pass
        term.press("2")
        term.wait_for_text("step ", 30)
        term.press("s")
        assert session.wait(timeout=60) == 0, term.read(0.5)
    finally:
        if session.poll() is None:
            session.send_signal(signal.SIGINT)
            session.wait(timeout=30)
        term.read(0.5)
        term.close()
    assert "final normalised score" in term.plain
    assert json.loads((out / "run.json").read_text())["final"]["records"] >= 1
