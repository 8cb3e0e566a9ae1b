"""Helpers for the rosbag tests: the fixture bags and the built executables."""

import json
import os
import signal
import subprocess
import time
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
BAGS = ROOT / "test" / "bags"
EXE = ROOT / "install" / "irldc_ros" / "lib" / "irldc_ros"


def executable(name):
    path = EXE / name
    if not os.access(path, os.X_OK):
        pytest.fail(f"{path} is not built: run ./project setup")
    return str(path)


def run_tool(name, *args, timeout=120, cwd=None):
    """Run a built executable to completion; CompletedProcess with text output."""
    return subprocess.run([executable(name), *map(str, args)], capture_output=True, text=True, timeout=timeout,
                          cwd=cwd)


def replay_json(bag, tmp_path, *args):
    out = tmp_path / f"{Path(bag).name}.json"
    proc = run_tool("irldc-replay", bag, "--json", out, "--no-progress", *args)
    assert proc.returncode == 0, proc.stderr
    return json.loads(out.read_text())


@pytest.fixture(scope="session")
def replayed():
    """``replayed(bag, *args)``: the irldc-replay result for a bag, computed in this process once."""
    from irldc_ros import replay
    cache = {}

    def get(bag, *args):
        key = (str(bag),) + args
        if key not in cache:
            cache[key] = replay.run(replay.parser().parse_args([str(bag), "--no-progress", *args]))
        return cache[key]

    return get


class Process:
    """A built executable running in the background; stopped (SIGINT, then SIGKILL) at the end."""

    def __init__(self, name, *args, log=None):
        self.log = open(log, "w") if log else subprocess.DEVNULL
        self.proc = subprocess.Popen([executable(name), *map(str, args)], stdout=self.log, stderr=subprocess.STDOUT)

    def stop(self, sig=signal.SIGINT, timeout=15):
        if self.proc.poll() is None:
            self.proc.send_signal(sig)
            try:
                self.proc.wait(timeout=timeout)
            except subprocess.TimeoutExpired:
                self.proc.kill()
                self.proc.wait()
        if self.log is not subprocess.DEVNULL:
            self.log.close()
        return self.proc.returncode


@pytest.fixture
def processes(ros_domain):
    """``processes(name, *args, log=)``: built executables on the test's ROS_DOMAIN_ID, stopped
    (SIGINT, then SIGKILL) before the domain is released."""
    started = []

    def start(name, *args, log=None):
        p = Process(name, *args, log=log)
        started.append(p)
        return p

    yield start
    for p in reversed(started):
        p.stop(timeout=5)


@pytest.fixture
def node(ros_domain):
    """An rclpy node of the test process on the test's private domain (its own context)."""
    import rclpy
    from rclpy.node import Node
    context = rclpy.Context()
    rclpy.init(context=context)
    n = Node("rosbag_test", context=context)
    yield n
    n.destroy_node()
    rclpy.shutdown(context=context)


def spin_until(node, predicate, timeout=20.0):
    """Spin ``node`` until ``predicate()`` holds or ``timeout`` s pass; the last value of ``predicate()``."""
    import rclpy
    from rclpy.executors import SingleThreadedExecutor
    executor = SingleThreadedExecutor(context=node.context)
    executor.add_node(node)
    deadline = time.monotonic() + timeout
    try:
        while time.monotonic() < deadline:
            if predicate():
                return True
            executor.spin_once(timeout_sec=0.05)
        return predicate()
    finally:
        executor.remove_node(node)


def wait_recorded(node, total, timeout=30.0):
    """Spin ``node`` until the recorder's diagnostics count ``total`` messages in its bag (it
    sets the count at each flush, every ``flush_period``); False if they never do."""
    from diagnostic_msgs.msg import DiagnosticArray
    from irldc_ros_base.diagnostics import status_values
    counts = []

    def on_diag(msg):
        values = status_values(msg, "recorder")
        if values and "messages" in values:
            counts.append(int(values["messages"]))

    sub = node.create_subscription(DiagnosticArray, "/diagnostics", on_diag, 10)
    try:
        return spin_until(node, lambda: bool(counts) and counts[-1] >= total, timeout)
    finally:
        node.destroy_subscription(sub)
