"""Which processes run on a ROS_DOMAIN_ID: for tests that check a graph leaves nothing behind."""

import os
from pathlib import Path


def processes_on_domain(domain, under=None):
    """``(pid, command line)`` of the processes other than this one whose environment holds
    ``ROS_DOMAIN_ID=domain`` (and, with ``under``, whose command line contains that path)."""
    marker = f"ROS_DOMAIN_ID={domain}".encode()
    found = []
    for pid in os.listdir("/proc"):
        if not pid.isdigit() or int(pid) == os.getpid():
            continue
        try:
            environ = Path(f"/proc/{pid}/environ").read_bytes().split(b"\0")
            cmdline = Path(f"/proc/{pid}/cmdline").read_bytes().replace(b"\0", b" ").decode(errors="replace")
        except OSError:
            continue
        if marker in environ and (under is None or str(under) in cmdline):
            found.append((int(pid), cmdline))
    return found


def assert_node_log(log_path, node, others=()):
    """``log_path`` is the log of ``node`` run as its own process: it holds that node's own log lines
    (rclpy's ``[node]:`` prefix), at least one of them INFO or above, and none of the ``others``."""
    text = Path(log_path).read_text(errors="replace")
    own = [line for line in text.splitlines() if f"[{node}]:" in line]
    assert own, f"{log_path}: no log line of node {node!r}:\n{text[-1500:]}"
    assert any(line.startswith(("[INFO]", "[WARN]")) for line in own), f"{log_path}: no INFO line of {node}"
    strays = [o for o in others if o != node and f"[{o}]:" in text]
    assert not strays, f"{log_path}: holds log lines of {strays}: they did not run as their own processes"
