"""Shared fixtures. Tests import the packages from the colcon install (symlinked to src/)."""

import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
for pkg in ("irldc_core", "irldc_ros", "epuck_sim"):
    path = ROOT / "src" / pkg
    if path.is_dir() and str(path) not in sys.path:
        sys.path.append(str(path))

@pytest.fixture
def ros_domain(monkeypatch):
    """Isolated DDS for one test: a fresh ROS_DOMAIN_ID and localhost-only discovery.

    Sets the variables in this process (for rclpy.init here) and so in every child
    process the test starts. Yields the domain id.
    """
    from irldc_ros.domain_ids import claim_domain_id

    domain, handle = claim_domain_id()
    monkeypatch.setenv("ROS_DOMAIN_ID", str(domain))
    monkeypatch.setenv("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    monkeypatch.delenv("ROS_LOCALHOST_ONLY", raising=False)
    try:
        yield domain
    finally:
        handle.close()
