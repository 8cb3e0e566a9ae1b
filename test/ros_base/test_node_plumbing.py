"""The node plumbing every node shares (irldc_ros_base): rejection counts, parameters, the node main's error rule."""

import time

import pytest
import rclpy
from diagnostic_msgs.msg import DiagnosticStatus
from rclpy.parameter import Parameter

from irldc_core import DomainError
from irldc_core.failures import ConfigError
from irldc_ros_base import topics
from irldc_ros_base.diagnostics import REJECTED_TOTAL, Diagnostics, rejection_keys, status_values
from irldc_ros_base.node_main import build_node
from irldc_ros_base.params import ParameterError, declare


def test_a_rejection_counts_under_the_total_its_topic_and_its_topic_and_reason():
    assert rejection_keys("cmd_vel", "not_finite") == (
        "rejected total", "rejected cmd_vel", "rejected cmd_vel not_finite")
    assert REJECTED_TOTAL == rejection_keys("irldc/critique", "late")[0]


class _Problem(ValueError):
    reason = "bad_value"


@pytest.fixture
def node(ros_domain):
    context = rclpy.Context()
    rclpy.init(context=context)
    node = rclpy.create_node("plumbing_probe", context=context,
                             parameter_overrides=[Parameter("mode", value="bogus"), Parameter("rate", value=7.5)])
    try:
        yield node
    finally:
        node.destroy_node()
        rclpy.shutdown(context=context)


class _Listener:
    """This node's own ``diagnostics``, heard through DDS."""

    def __init__(self, node):
        self.heard = []
        self.sub = topics.subscription(node, topics.DIAGNOSTICS, self.heard.append)
        self.executor = rclpy.executors.SingleThreadedExecutor(context=node.context)
        self.executor.add_node(node)

    def after(self, action):
        """``action()`` (which publishes), then (level, message, values) of what arrives."""
        for _ in range(200):
            if self.sub.get_publisher_count() > 0:
                break
            self.executor.spin_once(timeout_sec=0.05)
        for _ in range(5):                      # what was published before: taken, then forgotten
            self.executor.spin_once(timeout_sec=0.05)
        self.heard.clear()
        action()
        for _ in range(100):
            self.executor.spin_once(timeout_sec=0.05)
            if self.heard:
                status = self.heard[-1].status[0]
                return status.level, status.message, status_values(self.heard[-1], "plumbing_probe")
        raise AssertionError("no diagnostics received")


def test_every_rejection_is_counted_three_ways_and_the_status_warns_while_they_come(node):
    diag = Diagnostics(node, period=3600.0)
    listen = _Listener(node)
    diag.reject("irldc/critique", _Problem("irldc/critique: value 3 is not +1 or -1"))
    diag.reject("cmd_vel", "cmd_vel: non-finite twist (nan, 0.0)", "not_finite")
    diag.reject("cmd_vel", "cmd_vel: something else")
    assert {k: v for k, v in diag.values.items() if k.startswith("rejected")} == {
        "rejected total": 3,
        "rejected irldc/critique": 1, "rejected irldc/critique bad_value": 1,
        "rejected cmd_vel": 2, "rejected cmd_vel not_finite": 1, "rejected cmd_vel invalid": 1}
    # A rejection is published at once, WARN; the next publication without one is the node's own status.
    level, message, values = listen.after(lambda: diag.reject("cmd_vel", "cmd_vel: one more", "not_finite"))
    assert (level, message) == (DiagnosticStatus.WARN, "1 malformed messages rejected")
    assert values["rejected cmd_vel"] == "3" and values["rejected total"] == "4"
    assert listen.after(diag.publish)[:2] == (DiagnosticStatus.OK, "running")
    diag.status(DiagnosticStatus.WARN, "robot not found")
    assert listen.after(diag.publish)[:2] == (DiagnosticStatus.WARN, "robot not found")


def test_a_parameter_outside_its_choices_or_range_is_a_configuration_error(node):
    with pytest.raises(ParameterError, match="parameter mode: 'bogus' is not one of learn, pause") as caught:
        declare(node, "mode", "learn", "what to do", choices=("learn", "pause"))
    assert isinstance(caught.value, ConfigError)
    with pytest.raises(ParameterError, match=r"parameter rate: .*7\.5.* out of range"):
        declare(node, "rate", 1.0, "per second", lo=0.0, hi=5.0)
    with pytest.raises(TypeError):
        declare(node, "name", "x", "a string has no range", lo=0, hi=1)


class _BadDomain:
    def __init__(self):
        raise DomainError("arena.yaml", "rows", "must be a positive integer")


class _Bug:
    def __init__(self):
        raise ValueError("a bug, not a configuration")


def test_the_node_main_says_a_configuration_error_in_one_line_and_lets_a_bug_through(capsys):
    assert build_node(_BadDomain, "sim") is None
    assert capsys.readouterr().err == "sim: arena.yaml: rows: must be a positive integer\n"
    with pytest.raises(ValueError, match="a bug"):
        build_node(_Bug, "sim")


# A node that, in its first timer callback, is interrupted the way rclpy's C++ turns a SIGINT arriving
# inside a take into an error: the signal's KeyboardInterrupt comes out as a RuntimeError.
_INTERRUPTED_NODE = """
import os, signal, sys
from rclpy.node import Node
from irldc_ros_base.node_main import run_node

class Interrupted(Node):
    def __init__(self):
        super().__init__("interrupted")
        self.create_timer(0.05, self.tick)

    def tick(self):
        if sys.argv[1] == "signal":
            try:
                os.kill(os.getpid(), signal.SIGINT)
                signal.pause()                   # the handler runs here
            except KeyboardInterrupt:
                raise RuntimeError("Unable to convert call argument '0' to Python object") from None
        raise RuntimeError("a bug in a callback")

sys.exit(run_node(Interrupted))
"""


@pytest.mark.parametrize("case, status", [("signal", 0), ("bug", 1)])
def test_a_stop_signal_that_surfaces_as_another_error_is_still_a_clean_stop(ros_domain, tmp_path, case, status):
    import subprocess
    import sys

    script = tmp_path / "interrupted.py"
    script.write_text(_INTERRUPTED_NODE)
    run = subprocess.run([sys.executable, str(script), case], capture_output=True, text=True, timeout=60)
    assert run.returncode == status, run.stderr
    assert ("a bug in a callback" in run.stderr) == (case == "bug")
    assert "Traceback" not in run.stderr


def test_a_flood_of_rejections_is_counted_whole_but_warned_about_once_a_second(node, capfd):
    diag = Diagnostics(node, period=3600.0)
    for i in range(1000):
        diag.reject("irldc/critique", _Problem(f"irldc/critique: value {i} is not +1 or -1"))
    diag.reject("cmd_vel", "cmd_vel: NaN", "not_finite")        # another topic and reason: its own warning
    assert diag.values["rejected total"] == 1001 and diag.values["rejected irldc/critique bad_value"] == 1000
    err = capfd.readouterr().err
    assert err.count("rejected (bad_value)") == 1 and err.count("rejected (not_finite)") == 1, err[-500:]
    time.sleep(1.05)
    diag.reject("irldc/critique", _Problem("irldc/critique: value 5 is not +1 or -1"))
    assert "(999 more like it in the last 1 s)" in capfd.readouterr().err
