"""Fixtures for the rosbag tests; the helpers live in bag_helpers (a unique module name,
so test files never import ``conftest``, which other test folders also define)."""

from bag_helpers import node, processes, replayed  # noqa: F401  (fixtures)
