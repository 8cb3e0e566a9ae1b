"""Fixtures for the node-graph tests (helpers in graph_helpers.py): ``nodes`` and ``probe``."""

import pytest

from graph_helpers import Nodes, Probe


@pytest.fixture
def nodes(ros_domain, tmp_path):
    n = Nodes(tmp_path)
    yield n
    n.stop_all()


@pytest.fixture
def probe(ros_domain):
    p = Probe()
    yield p
    p.close()
