"""Shared fixtures. Tests import the packages from the colcon install (symlinked to src/)."""

import fcntl
import os
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
for pkg in ("irldc_core", "irldc_ros", "epuck_sim"):
    path = ROOT / "src" / pkg
    if path.is_dir() and str(path) not in sys.path:
        sys.path.append(str(path))

_LOCK_DIR = Path(os.environ.get("IRLDC_DOMAIN_LOCK_DIR", "/tmp/irldc-ros-domains"))


def _claim_domain_id():
    """A ROS_DOMAIN_ID (0–101) that no other process on this machine holds.

    Each id is an exclusive flock on a file; the lock is released when the test
    ends (or its process dies), so parallel test runs never share a DDS domain.
    """
    _LOCK_DIR.mkdir(parents=True, exist_ok=True)
    start = (os.getpid() * 7) % 102
    for i in range(102):
        domain = (start + i) % 102
        handle = open(_LOCK_DIR / f"{domain}.lock", "w")
        try:
            fcntl.flock(handle, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError:
            handle.close()
            continue
        return domain, handle
    raise RuntimeError("no free ROS_DOMAIN_ID in 0..101")


@pytest.fixture
def ros_domain(monkeypatch):
    """Isolated DDS for one test: a fresh ROS_DOMAIN_ID and localhost-only discovery.

    Sets the variables in this process (for rclpy.init here) and so in every child
    process the test starts. Yields the domain id.
    """
    domain, handle = _claim_domain_id()
    monkeypatch.setenv("ROS_DOMAIN_ID", str(domain))
    monkeypatch.setenv("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    monkeypatch.delenv("ROS_LOCALHOST_ONLY", raising=False)
    try:
        yield domain
    finally:
        handle.close()
