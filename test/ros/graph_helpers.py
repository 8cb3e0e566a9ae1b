"""Helpers for the node-graph tests: real executables, real DDS, one fresh domain per test.

``probe`` is an rclpy node in the test process (its own context, spun in a
background thread) that records what arrives on the topics a test listens to;
``nodes`` starts the built executables (``install/irldc_ros/lib/irldc_ros/<exe>``)
and stops them at the end of the test, SIGINT first, SIGKILL if need be.
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import threading
import time
from collections import defaultdict
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
EXE_DIR = ROOT / "install" / "irldc_ros" / "lib" / "irldc_ros"
CONFIG = ROOT / "src" / "irldc_ros" / "config"

rclpy = pytest.importorskip("rclpy")


def exe(name, package="irldc_ros"):
    path = ROOT / "install" / package / "lib" / package / name
    if not os.access(path, os.X_OK):
        pytest.fail(f"{path} is missing: run ./project setup")
    return str(path)


def ros_args(params=None, namespace=None, params_files=()):
    argv = ["--ros-args"]
    for f in params_files:
        argv += ["--params-file", str(f)]
    if namespace:
        argv += ["-r", f"__ns:={namespace}"]
    for key, value in (params or {}).items():
        value = ("true" if value else "false") if isinstance(value, bool) else value
        argv += ["-p", f"{key}:={value}"]
    return argv


class Nodes:
    def __init__(self, log_dir):
        self.log_dir = Path(log_dir)
        self.procs = []

    def start(self, name, params=None, namespace=None, params_files=(), tag=None, package="irldc_ros"):
        log = open(self.log_dir / f"{tag or name}.log", "w")
        proc = subprocess.Popen([exe(name, package)] + ros_args(params, namespace, params_files), stdout=log,
                                stderr=subprocess.STDOUT, stdin=subprocess.DEVNULL)
        proc.log_path = log.name
        self.procs.append((proc, log))
        return proc

    def log(self, proc):
        return Path(proc.log_path).read_text(errors="replace")

    def stop_all(self):
        for proc, _ in self.procs:
            if proc.poll() is None:
                proc.send_signal(signal.SIGINT)
        for proc, log in self.procs:
            try:
                proc.wait(timeout=10)
            except subprocess.TimeoutExpired:
                proc.send_signal(signal.SIGUSR1)        # its threads' stacks into its log (node_main)
                time.sleep(1.0)
                proc.kill()
                proc.wait()
            log.close()


class Probe:
    """A test node: records messages per topic, waits for conditions."""

    def __init__(self):
        from rclpy.context import Context
        from rclpy.executors import SingleThreadedExecutor
        from rclpy.node import Node

        self.context = Context()
        rclpy.init(context=self.context)
        self.node = Node("probe", context=self.context)
        self.executor = SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.node)
        self.lock = threading.Lock()
        self.received = defaultdict(list)
        self._subs = []
        from irldc_ros_base.node_main import BackgroundSpin
        self._spin = BackgroundSpin(self.executor).start()

    def listen(self, topic_name, msg_type, qos):
        def cb(msg, name=topic_name):
            with self.lock:
                self.received[name].append(msg)

        self._subs.append(self.node.create_subscription(msg_type, topic_name, cb, qos))

    def listen_topic(self, topic, namespace=""):
        name = f"{namespace}/{topic.name}" if namespace else topic.name
        self.listen(name, topic.type, topic.qos)
        return name

    def messages(self, name):
        with self.lock:
            return list(self.received[name])

    def publisher(self, topic, namespace=""):
        name = f"{namespace}/{topic.name}" if namespace else topic.name
        return self.node.create_publisher(topic.type, name, topic.qos)

    def wait_for(self, predicate, timeout=30.0, what="condition"):
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            value = predicate()
            if value:
                return value
            time.sleep(0.05)
        raise AssertionError(f"timed out after {timeout:.0f} s waiting for {what}")

    def wait_matched(self, pub, count=1, timeout=30.0):
        self.wait_for(lambda: pub.get_subscription_count() >= count, timeout, f"a subscriber on {pub.topic_name}")

    def wait_heard_from(self, node_suffix, timeout=30.0):
        """Wait until ``node_suffix``'s diagnostics (every node publishes them each second) reach a
        subscription made now. The node's participant announces and learns endpoints in order, so it
        has then matched every subscription this probe made before: its messages on them arrive.
        The condition to wait on before a remote node publishes to the probe, instead of a sleep."""
        from diagnostic_msgs.msg import DiagnosticArray
        from irldc_ros_base import topics
        from irldc_ros_base.diagnostics import status_values
        heard = []
        sub = self.node.create_subscription(
            DiagnosticArray, topics.DIAGNOSTICS.name,
            lambda msg: heard.append(status_values(msg, node_suffix) is not None), topics.DIAGNOSTICS.qos)
        try:
            self.wait_for(lambda: any(heard), timeout, f"diagnostics of {node_suffix}")
        finally:
            self.node.destroy_subscription(sub)

    def diag(self, name, node_suffix):
        """Latest diagnostics values of the node whose name ends with ``node_suffix``."""
        from irldc_ros_base.diagnostics import status_values
        for msg in reversed(self.messages(name)):
            values = status_values(msg, node_suffix)
            if values is not None:
                return values
        return None

    def call_trigger(self, service, timeout=60.0):
        from std_srvs.srv import Trigger
        client = self.node.create_client(Trigger, service)
        assert client.wait_for_service(timeout_sec=timeout), f"service {service} did not appear"
        future = client.call_async(Trigger.Request())
        self.wait_for(future.done, timeout, f"a reply from {service}")
        self.node.destroy_client(client)
        reply = future.result()
        assert reply.success, reply.message
        return json.loads(reply.message)

    def close(self):
        self._spin.stop()
        self.node.destroy_node()
        rclpy.try_shutdown(context=self.context)


def start_learner(nodes, probe, params, timeout=60):
    """A learner process and the probe's view of it: ``(diagnostics, experience)`` listened to and an
    ``irldc/teacher_action`` publisher matched, once the learner's diagnostics have come."""
    from irldc_ros_base import topics

    nodes.start("learner", params)
    diag = probe.listen_topic(topics.DIAGNOSTICS)
    experience = probe.listen_topic(topics.EXPERIENCE)
    action = probe.publisher(topics.TEACHER_ACTION)
    probe.wait_matched(action, timeout=timeout)
    probe.wait_for(lambda: probe.diag(diag, "learner"), 30, "the learner's diagnostics")
    return diag, experience, action
