"""Helpers for the DDS tests: start the installed executables, spin a probe node until a condition."""

import os
import signal
import subprocess
import time
from pathlib import Path

import rclpy
from rcl_interfaces.srv import SetParameters
from rclpy.parameter import Parameter

ROOT = Path(__file__).resolve().parents[2]


def executable(package, name):
    path = ROOT / "install" / package / "lib" / package / name
    if not path.is_file():
        raise FileNotFoundError(f"{path} is missing: run ./project setup")
    return str(path)


class Processes:
    """Child processes of one test; all stopped (SIGINT, then SIGKILL) at the end."""

    def __init__(self):
        self.procs = []

    def start(self, package, name, *params, remap=(), **kwargs):
        args = [executable(package, name), "--ros-args"]
        for p in params:
            args += ["-p", p]
        for r in remap:                     # e.g. "__ns:=/robot1"
            args += ["-r", r]
        proc = subprocess.Popen(args, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
                                env=dict(os.environ), **kwargs)
        self.procs.append(proc)
        return proc

    def stop(self):
        for proc in self.procs:
            if proc.poll() is None:
                proc.send_signal(signal.SIGINT)
        for proc in self.procs:
            try:
                proc.wait(timeout=10)
            except subprocess.TimeoutExpired:
                proc.kill()
                proc.wait()


def spin_until(node, condition, timeout, what):
    """Spin ``node`` until ``condition()`` holds; AssertionError naming ``what`` after ``timeout`` wall s."""
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        rclpy.spin_once(node, timeout_sec=0.02)
        if condition():
            return
    raise AssertionError(f"timed out after {timeout} s waiting for {what}")


def set_parameter(node, target, name, value, timeout=20.0):
    client = node.create_client(SetParameters, f"/{target}/set_parameters")
    spin_until(node, lambda: client.service_is_ready(), timeout, f"/{target}/set_parameters")
    request = SetParameters.Request(parameters=[Parameter(name, value=value).to_parameter_msg()])
    future = client.call_async(request)
    spin_until(node, future.done, timeout, f"setting {name} on {target}")
    result = future.result().results[0]
    assert result.successful, result.reason
    node.destroy_client(client)
