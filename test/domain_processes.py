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
