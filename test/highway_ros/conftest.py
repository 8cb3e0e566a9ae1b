"""Fixtures for the highway-over-ROS tests: the ``probe`` of the node-graph tests (test/ros/graph_helpers.py)."""

import sys
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "ros"))

from graph_helpers import Nodes, Probe  # noqa: E402


@pytest.fixture
def probe(ros_domain):
    p = Probe()
    yield p
    p.close()


@pytest.fixture
def nodes(ros_domain, tmp_path):
    n = Nodes(tmp_path)
    yield n
    n.stop_all()
